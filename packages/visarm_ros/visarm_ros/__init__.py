"""visarm_ros — what every visarm node shares: topic names, QoS, message
conversions, the lockstep protocol and the common ``main()``.

The math lives in :mod:`visarm_core`; this package only touches ROS.
"""
