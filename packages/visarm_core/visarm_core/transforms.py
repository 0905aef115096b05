"""Small rigid-transform helpers (4x4 homogeneous matrices, quaternions xyzw)."""

from __future__ import annotations

import warnings

import numpy as np
from scipy.spatial.transform import Rotation


def make_T(xyz, rpy=(0.0, 0.0, 0.0)) -> np.ndarray:
    """4x4 transform from a translation [m] and URDF roll-pitch-yaw [rad] (fixed-axis XYZ)."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
    T[:3, 3] = xyz
    return T


def T_from_pos_quat(pos, quat_xyzw) -> np.ndarray:
    """4x4 transform from a position [m] and a quaternion (x, y, z, w)."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat(quat_xyzw).as_matrix()
    T[:3, 3] = pos
    return T


def pos_quat_from_T(T) -> tuple[np.ndarray, np.ndarray]:
    """Position [m] and quaternion (x, y, z, w) of a 4x4 transform."""
    return np.asarray(T[:3, 3], float).copy(), Rotation.from_matrix(T[:3, :3]).as_quat()


def rpy_from_R(R) -> np.ndarray:
    """URDF roll-pitch-yaw [rad] of a rotation matrix (at pitch +-90 deg, where roll and yaw are
    one angle, the yaw is 0: still the same rotation)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # scipy's gimbal-lock notice
        return Rotation.from_matrix(R).as_euler("xyz")


def look_at(position, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Pose (4x4, world <- camera) of an optical camera frame looking at ``target``.

    Optical frame convention (ROS REP 103): z forward, x right, y down.
    """
    p, t, u = (np.asarray(v, float) for v in (position, target, up))
    z = t - p
    z /= np.linalg.norm(z)
    x = np.cross(z, u)
    if np.linalg.norm(x) < 1e-9:  # looking along up: pick any perpendicular
        x = np.cross(z, [1.0, 0, 0]) if abs(z[0]) < 0.9 else np.cross(z, [0, 1.0, 0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, p
    return T
