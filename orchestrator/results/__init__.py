"""What a run leaves: the recorder, the claims and the energy audit, the report and figures."""
