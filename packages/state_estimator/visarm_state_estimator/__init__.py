"""state_estimator node: joint angles from marker observations (see node.py)."""
