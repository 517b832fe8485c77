"""The offline optimum: dynamic programming over the quasi-static vehicle, and the study that puts
every EMS strategy beside it (``python -m orchestrator optimal-ems``)."""
