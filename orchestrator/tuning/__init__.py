"""Tuning: particle-swarm optimisation of the controllers by co-simulation, evaluated serially or
on a Dask cluster, and the training of the ANN EMS from the fuzzy one."""
