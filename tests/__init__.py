"""visarm tests: unit (ROS-free), integration (real processes over DDS)."""
