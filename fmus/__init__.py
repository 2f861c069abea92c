"""The arm-plant FMU and the co-simulation master (FMI 2.0 through fmpy)."""
