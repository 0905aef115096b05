"""arm_bridge node: the graph's commands to a ros2_control-style arm (see node.py)."""
