"""visarm_core — the ROS-free core of visarm.

Plain functions and small classes on numpy arrays: robot registry and
kinematics (Pinocchio), scenario schema, reference trajectories, marker
geometry and textures, the PyBullet world used by the simulator and the
camera renderer, metrics and MCAP bag I/O. Nothing here imports rclpy.

Units: lengths [m], angles [rad] unless a name ends in ``_deg``, time [s].
"""

__all__ = ["__version__"]
__version__ = "0.1.0"
