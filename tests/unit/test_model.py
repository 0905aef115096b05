"""Pinocchio model: Jacobian vs finite differences, and agreement with PyBullet."""

import numpy as np
import pytest

from visarm_core.model import RobotModel
from visarm_core.robots import get_robot
from visarm_core.scenario import validate_scenario
from visarm_core.sim_world import World


@pytest.mark.parametrize("robot", ["iiwa", "planar3"])
def test_jacobian_matches_finite_differences(robot):
    spec = get_robot(robot)
    m = RobotModel(spec)
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = rng.uniform(spec.lower * 0.8, spec.upper * 0.8)
        J = m.frame_jacobian(q, spec.ee_link)[:3]
        h = 1e-6
        Jfd = np.stack(
            [
                (m.ee_position(q + h * e) - m.ee_position(q - h * e)) / (2 * h)
                for e in np.eye(spec.n)
            ],
            1,
        )
        np.testing.assert_allclose(J, Jfd, atol=1e-6)


@pytest.mark.parametrize("robot", ["iiwa", "planar3"])
def test_pinocchio_and_pybullet_agree_on_link_poses(robot):
    s = validate_scenario({"name": "t", "robot": robot, "duration_s": 1.0})
    w = World(s)
    m = RobotModel(w.spec)
    rng = np.random.default_rng(2)
    try:
        for _ in range(5):
            q = rng.uniform(w.spec.lower * 0.8, w.spec.upper * 0.8)
            w.set_joint_positions(q)
            for link in w.spec.link_names:
                np.testing.assert_allclose(w.link_pose(link), m.frame_pose(q, link), atol=1e-6)
    finally:
        w.close()


def test_ik_reaches_target():
    spec = get_robot("iiwa")
    m = RobotModel(spec)
    q0 = np.radians(spec.home_deg)
    target = m.ee_position(q0) + [0.05, -0.05, 0.03]
    q = m.ik_position(target, q0)
    assert np.linalg.norm(m.ee_position(q) - target) < 1e-5
