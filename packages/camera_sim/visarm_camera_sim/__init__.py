"""camera_sim node: renders the arm and its markers (see node.py)."""
