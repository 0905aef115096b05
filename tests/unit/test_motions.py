"""Seeded random motions: deterministic, within limits, span and speed, clear of the floor."""

import numpy as np
import pytest

from visarm_core.model import RobotModel
from visarm_core.motions import (
    RandomMotion,
    peak_speed_frac,
    random_motion_scenario,
    random_waypoints,
)
from visarm_core.robots import deg_to_q, get_robot


@pytest.mark.parametrize("robot", ["iiwa", "panda"])
def test_random_motion_is_seeded_and_bounded(robot):
    spec = get_robot(robot)
    model = RobotModel(spec)
    q0 = deg_to_q(spec, spec.home_deg)
    m = RandomMotion(duration_s=20.0, speed_frac=0.6, span_deg=40.0)
    t, q = random_waypoints(spec, q0, 3, m, model)
    assert (t, q) == random_waypoints(spec, q0, 3, m, model)
    assert (t, q) != random_waypoints(spec, q0, 4, m, model)
    assert t[0] == 0.0 and t[-1] >= 20.0 and np.all(np.diff(t) > 0)
    Q = np.radians(q)
    assert np.allclose(Q[0], q0)
    assert np.all(Q >= spec.lower - 1e-9) and np.all(Q <= spec.upper + 1e-9)
    assert np.all(np.abs(Q - q0) <= np.radians(40.0) + 1e-6)
    assert 0.2 < peak_speed_frac(spec, t, q) <= 0.6 + 1e-6
    steps = np.abs(np.diff(Q, axis=0)) > 1e-9
    moving = steps.sum(1)
    assert (moving == 0).any() and (moving == 1).any() and (moving >= 3).any()  # dwells, mixes
    signs = np.sign(np.diff(Q, axis=0))
    assert ((signs[1:] * signs[:-1]) < 0).any()  # reversals
    for row in Q:
        for link in spec.link_names[2:]:
            assert model.frame_pose(row, link)[2, 3] >= m.min_height_m - 1e-9


def test_random_motion_scenario_keeps_the_cell_and_drops_contacts():
    d = {
        "name": "cell",
        "robot": "iiwa",
        "home_hold_s": 0.5,
        "cameras": [{"name": "c", "position": [1, 1, 1], "look_at": [0, 0, 0.5]}],
        "trajectory": {"type": "hold"},
        "exploration": {"on_contact": True},
        "environment": {"pushes": [{"time_s": 1, "link": "x", "force_n": [1, 0, 0]}]},
    }
    s = random_motion_scenario(d, 7, 10.0)
    assert s["cameras"] == d["cameras"] and "environment" not in s and "exploration" not in s
    tr = s["trajectory"]
    assert tr["type"] == "waypoints" and tr["times_s"][:2] == [0.0, 2.5]
    assert tr["joints_deg"][0] == tr["joints_deg"][1]  # the rest window at home
    assert s["duration_s"] >= 0.5 + 2.5 + 10.0
    with pytest.raises(ValueError, match="speed_frac"):
        random_waypoints(get_robot("iiwa"), np.zeros(7), 1, RandomMotion(speed_frac=1.5))


def test_a_calibration_motion_returns_home_to_start_again():
    spec = get_robot("iiwa")
    q0 = deg_to_q(spec, spec.home_deg)
    t, q = random_waypoints(spec, q0, 1, RandomMotion(duration_s=40.0, home_every=4))
    Q = np.radians(q)
    at_home = [i for i in range(1, len(Q)) if np.allclose(Q[i], q0, atol=1e-6)]
    assert len(at_home) >= 6  # arrivals and the rests after them
    rests = [i for i in at_home if i + 1 < len(Q) and np.allclose(Q[i + 1], q0, atol=1e-6)]
    assert rests and all(t[i + 1] - t[i] == pytest.approx(1.0, abs=1e-3) for i in rests)
