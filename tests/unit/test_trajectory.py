"""Trajectories: the reference generators against their definitions."""

import numpy as np
import pytest

from visarm_core.model import RobotModel
from visarm_core.robots import get_robot
from visarm_core.scenario import validate_scenario
from visarm_core.trajectory import Sinusoid, Waypoints, circle_points, make_trajectory


def _fd_velocity(traj, t, h=1e-5):
    return (traj.sample(t + h)[0] - traj.sample(t - h)[0]) / (2 * h)


@pytest.mark.parametrize(
    "traj",
    [
        Sinusoid(np.zeros(3), [0.3, 0.1, 0.0], [2.0, 3.0, 4.0]),
        Waypoints([0.0, 1.0, 2.5], [[0, 0, 0], [0.5, -0.2, 0.1], [0.1, 0.3, 0.0]]),
    ],
)
def test_velocity_matches_finite_difference(traj):
    rng = np.random.default_rng(0)
    for t in rng.uniform(0.05, 2.4, 20):
        np.testing.assert_allclose(traj.sample(t)[1], _fd_velocity(traj, t), atol=1e-5)


def test_waypoints_hold_ends():
    w = Waypoints([1.0, 2.0], [[0.0], [1.0]])
    assert w.sample(0.0)[0][0] == 0.0 and w.sample(5.0)[0][0] == 1.0
    assert w.sample(1.5)[0][0] == pytest.approx(0.5)


def test_circle_points_on_circle():
    pts = circle_points([1, 2, 3], 0.2, [0, 0, 1], 4.0, np.linspace(0, 4, 50))
    np.testing.assert_allclose(np.linalg.norm(pts - [1, 2, 3], axis=1), 0.2, atol=1e-12)
    np.testing.assert_allclose(pts[:, 2], 3.0)


def test_circle_trajectory_ik_follows_circle():
    s = validate_scenario(
        {
            "name": "c",
            "robot": "iiwa",
            "duration_s": 4.0,
            "home_deg": [0, 30, 0, -80, 0, 60, 0],
            "trajectory": {
                "type": "circle",
                "center": [0.55, 0.0, 0.55],
                "radius_m": 0.08,
                "normal": [0, 1, 0],
                "period_s": 3.0,
            },
        }
    )
    model = RobotModel(get_robot("iiwa"))
    traj = make_trajectory(s, model)
    for t in np.linspace(1.5, 3.9, 9):
        p = model.ee_position(traj.sample(t)[0])
        assert abs(np.linalg.norm(p - [0.55, 0.0, 0.55]) - 0.08) < 2e-3
        assert abs(p[1]) < 2e-3


def test_sinusoid_starts_at_home():
    s = validate_scenario(
        {
            "name": "s",
            "robot": "planar3",
            "duration_s": 1.0,
            "trajectory": {"type": "sinusoid", "amplitude_deg": [10, 0, 5], "period_s": 2.0},
        }
    )
    q, _ = make_trajectory(s).sample(0.0)
    np.testing.assert_allclose(q, np.radians(s.home_deg))


def test_task_references_derivatives_match_finite_differences():
    from visarm_core.trajectory import TaskCircle, TaskLine

    line = TaskLine([1.2, 0, -0.9], [2.0, 0, -0.9], 2.0)
    circ = TaskCircle([0.5, 0.1, 0.4], 0.1, [0, 0, 1], 4.0, start=[0.6, 0.1, 0.4])
    h = 1e-5
    for ref, T in ((line, 2.0), (circ, 4.0)):
        np.testing.assert_allclose(ref.sample(0.0)[1:], 0, atol=1e-12)  # rest to rest
        np.testing.assert_allclose(ref.sample(T)[1:], 0, atol=1e-9)
        for t in np.linspace(0.1, T - 0.1, 7):
            y0, v0, a0 = ref.sample(t)
            yp, vp, _ = ref.sample(t + h)
            ym, vm, _ = ref.sample(t - h)
            np.testing.assert_allclose(v0, (yp - ym) / (2 * h), atol=1e-6)
            np.testing.assert_allclose(a0, (vp - vm) / (2 * h), atol=1e-5)
    np.testing.assert_allclose(circ.sample(0.0)[0], [0.6, 0.1, 0.4], atol=1e-12)
    np.testing.assert_allclose(circ.sample(4.0)[0], [0.6, 0.1, 0.4], atol=1e-9)
    r = [np.linalg.norm(circ.sample(t)[0] - [0.5, 0.1, 0.4]) for t in np.linspace(0, 4, 9)]
    np.testing.assert_allclose(r, 0.1, atol=1e-12)
    np.testing.assert_allclose(line.sample(2.0)[0], [2.0, 0, -0.9], atol=1e-12)
