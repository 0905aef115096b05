"""marker_tracker node: ArUco markers -> poses and corners per camera (see node.py)."""
