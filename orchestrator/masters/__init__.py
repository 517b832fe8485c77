"""The masters that run the vehicle: ours (fmpy's ctypes functions), libcosim's, the in-process
reference without FMI, a single FMU alone, and the comparison of masters."""
