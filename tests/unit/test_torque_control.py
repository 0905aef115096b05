"""The torque controller's safety rules (ROS-free): stale or blind estimates mean a position
hold."""

import numpy as np

from visarm_core.model import RobotModel
from visarm_core.robots import get_robot
from visarm_core.scenario import validate_scenario
from visarm_core.torque_control import TorqueController
from visarm_core.trajectory import make_trajectory


def test_a_joint_no_camera_sees_means_position_hold_then_torque_again():
    s = validate_scenario(
        {
            "name": "t",
            "robot": "iiwa",
            "duration_s": 2.0,
            "controller": {"mode": "classical_id", "stale_timeout_s": 0.1},
        }
    )
    model = RobotModel(get_robot("iiwa"))
    q0 = np.radians(s.home_deg)
    tc = TorqueController(model, make_trajectory(s, model), s.controller, q0)
    seen, blind = np.ones(7), np.r_[np.ones(6), 0.0]
    tc.set_estimate(1.0, q0, np.zeros(7), seen)
    kind, u, _ = tc.command(1.01)
    assert kind == "effort" and np.all(np.isfinite(u))
    q_blind = q0 + 0.01
    tc.set_estimate(1.033, q_blind, np.zeros(7), blind)  # q7's marker lost
    kind, u, event = tc.command(1.04)
    assert (
        kind == "position" and np.array_equal(u, q0) and "a joint is not seen" in event
    )  # where all were seen
    tc.set_estimate(1.066, q0, np.zeros(7), seen)
    assert tc.command(1.07)[0] == "effort"
    kind, u, event = tc.command(1.3)  # no estimate for 0.23 s: stale
    assert kind == "position" and "stale" in event
