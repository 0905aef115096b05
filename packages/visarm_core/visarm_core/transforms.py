"""Small rigid-transform helpers (4x4 homogeneous matrices, quaternions xyzw).

Plain numpy (scipy's Rotation only where it is rarely needed): every node loads its robot
through these at start-up, and importing ``scipy.spatial`` alone costs each process 0.3 s.
"""

from __future__ import annotations

import math

import numpy as np


def R_from_rpy(rpy) -> np.ndarray:
    """Rotation matrix of URDF roll-pitch-yaw [rad] (fixed axes X, then Y, then Z)."""
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def make_T(xyz, rpy=(0.0, 0.0, 0.0)) -> np.ndarray:
    """4x4 transform from a translation [m] and URDF roll-pitch-yaw [rad] (fixed-axis XYZ)."""
    T = np.eye(4)
    T[:3, :3] = R_from_rpy(rpy)
    T[:3, 3] = xyz
    return T


def R_from_quat(quat_xyzw) -> np.ndarray:
    """Rotation matrix of a quaternion (x, y, z, w), normalised first."""
    x, y, z, w = np.asarray(quat_xyzw, float) / np.linalg.norm(quat_xyzw)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_from_R(R) -> np.ndarray:
    """Unit quaternion (x, y, z, w), w >= 0, of a rotation matrix (Shepperd's method: the
    largest of the four diagonal combinations, so no division by a small number). In Python
    floats: the recorder and the live view convert every link's rotation at 100 Hz."""
    m = np.asarray(R, float)[:3, :3].tolist()
    tr = m[0][0] + m[1][1] + m[2][2]
    cands = [tr, m[0][0], m[1][1], m[2][2]]
    i = cands.index(max(cands))
    if i == 0:
        w = math.sqrt(1.0 + tr) / 2
        q = [(m[2][1] - m[1][2]) / (4 * w), (m[0][2] - m[2][0]) / (4 * w)]
        q = [*q, (m[1][0] - m[0][1]) / (4 * w), w]
    else:
        a, b, c = [(0, 1, 2), (1, 2, 0), (2, 0, 1)][i - 1]
        s = math.sqrt(max(1.0 + m[a][a] - m[b][b] - m[c][c], 0.0)) * 2
        q = [0.0] * 4
        q[a] = s / 4
        q[b] = (m[b][a] + m[a][b]) / s
        q[c] = (m[c][a] + m[a][c]) / s
        q[3] = (m[c][b] - m[b][c]) / s
    n = math.sqrt(sum(x * x for x in q))
    sign = -1.0 if q[3] < 0 else 1.0
    return np.array([sign * x / n for x in q])


def T_from_pos_quat(pos, quat_xyzw) -> np.ndarray:
    """4x4 transform from a position [m] and a quaternion (x, y, z, w)."""
    T = np.eye(4)
    T[:3, :3] = R_from_quat(quat_xyzw)
    T[:3, 3] = pos
    return T


def pos_quat_from_T(T) -> tuple[np.ndarray, np.ndarray]:
    """Position [m] and quaternion (x, y, z, w) of a 4x4 transform."""
    return np.asarray(T[:3, 3], float).copy(), quat_from_R(np.asarray(T)[:3, :3])


def rpy_from_R(R) -> np.ndarray:
    """URDF roll-pitch-yaw [rad] of a rotation matrix, ``R = Rz(yaw) Ry(pitch) Rx(roll)`` (at
    pitch +-90 deg, where roll and yaw are one angle, the yaw is 0: still the same rotation;
    scipy's fixed-axis ``xyz`` the same way)."""
    R = np.asarray(R, float)
    c = math.hypot(R[0, 0], R[1, 0])  # |cos(pitch)|
    pitch = math.atan2(-R[2, 0], c)
    if c > 1e-9:
        return np.array([math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])])
    # Ry(+-90) Rx(roll): R[0, 1] = +-sin(roll), R[1, 1] = cos(roll)
    return np.array([math.atan2(math.copysign(1.0, pitch) * R[0, 1], R[1, 1]), pitch, 0.0])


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
