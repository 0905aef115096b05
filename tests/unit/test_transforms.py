"""The numpy rotation helpers agree with scipy's Rotation (seeded random rotations, and the
near-180-degree and identity cases Shepperd's method branches on)."""

import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from visarm_core.transforms import (
    R_from_quat,
    R_from_rpy,
    T_from_pos_quat,
    make_T,
    pos_quat_from_T,
    quat_from_R,
    rpy_from_R,
)


def _rotations(seed: int, n: int = 200) -> list[np.ndarray]:
    rs = list(Rotation.random(n, random_state=seed).as_matrix())
    for axis in np.eye(3):  # 180 deg about each axis, and next to it: the w ~ 0 branches
        for angle in (np.pi, np.pi - 1e-7, 1e-9, 0.0):
            rs.append(Rotation.from_rotvec(angle * axis).as_matrix())
    return rs


@pytest.mark.parametrize("seed", range(3))
def test_quaternions_round_trip_and_match_scipy(seed):
    for R in _rotations(seed):
        q = quat_from_R(R)
        ref = Rotation.from_matrix(R).as_quat()
        assert abs(np.linalg.norm(q) - 1) < 1e-12 and q[3] >= 0
        assert min(np.abs(q - ref).max(), np.abs(q + ref).max()) < 1e-9  # up to the sign
        assert np.allclose(R_from_quat(q), R, atol=1e-12)
        assert np.allclose(R_from_quat(ref), Rotation.from_quat(ref).as_matrix(), atol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_rpy_matches_scipy_fixed_axis_xyz(seed):
    rng = np.random.default_rng(seed)
    for rpy in rng.uniform(-np.pi, np.pi, size=(200, 3)):
        assert np.allclose(
            R_from_rpy(rpy), Rotation.from_euler("xyz", rpy).as_matrix(), atol=1e-12
        )


@pytest.mark.parametrize("seed", range(3))
def test_rpy_from_R_inverts_R_from_rpy_and_matches_scipy(seed):
    for R in _rotations(seed) + [R_from_rpy([0.3, p, -1.1]) for p in (np.pi / 2, -np.pi / 2)]:
        rpy = rpy_from_R(R)
        assert np.allclose(R_from_rpy(rpy), R, atol=1e-9)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # scipy's gimbal-lock notice
            ref = Rotation.from_matrix(R).as_euler("xyz")
        assert np.allclose(R_from_rpy(ref), R_from_rpy(rpy), atol=1e-9)
        if abs(abs(rpy[1]) - np.pi / 2) > 1e-6:  # away from gimbal lock the angles are unique
            assert np.abs(np.angle(np.exp(1j * (rpy - ref)))).max() < 1e-9


def test_transform_helpers_invert_each_other():
    T = make_T([0.1, -0.2, 0.3], [0.4, -1.2, 2.9])
    pos, q = pos_quat_from_T(T)
    assert np.allclose(T_from_pos_quat(pos, q), T, atol=1e-12)
    assert np.allclose(R_from_quat(2.5 * q), T[:3, :3])  # normalised first
