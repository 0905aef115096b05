"""sim_hardware node: the simulated encoderless arm (see node.py)."""
