"""The thesis's three FCEV topologies (Sec. 4.4.4): sized from the datasheets (Tables IV-5, IV-6)
and driven by co-simulation (``compare-topologies``)."""
