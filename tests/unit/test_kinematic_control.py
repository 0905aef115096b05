"""The kinematic controller (ROS-free): its correction compares the estimate with the reference
at the estimate's own image time, so an old estimate of a perfectly tracked motion asks for
no correction."""

import numpy as np
import pytest

from visarm_core.kinematic_control import KinematicController
from visarm_core.model import RobotModel
from visarm_core.robots import deg_to_q, get_robot
from visarm_core.scenario import validate_scenario
from visarm_core.trajectory import make_trajectory


def _controller(space: str, robot: str = "iiwa") -> KinematicController:
    s = validate_scenario(
        {
            "name": "t",
            "robot": robot,
            "duration_s": 10.0,
            "trajectory": {"type": "sinusoid", "amplitude_deg": [20.0] * 7, "period_s": 3.0},
            "controller": {"mode": "kinematic", "space": space, "stale_timeout_s": 0.5},
        }
    )
    model = RobotModel(get_robot(robot))
    home = deg_to_q(model.spec, s.home_deg)
    return KinematicController(model, make_trajectory(s, model), s.controller, home)


@pytest.mark.parametrize("space", ["joint", "cartesian"])
@pytest.mark.parametrize("age_s", [0.0, 0.04, 0.073])
def test_an_old_estimate_on_the_reference_asks_for_no_correction(space, age_s):
    ctl = _controller(space)
    rng = np.random.default_rng(3)
    for t in np.sort(rng.uniform(1.5, 9.0, 5)):  # estimates come in time order
        q, qd = ctl.traj.sample(t - age_s)
        ctl.set_estimate(t - age_s, q, qd)
        _, qd_now = ctl.traj.sample(t)
        v = ctl.qd_ref(t)
        if space == "joint":
            assert np.allclose(v, qd_now, atol=1e-9)
        else:  # the end effector follows the reference's velocity, no correction on top
            ee = ctl.spec.ee_link
            J = ctl.model.frame_jacobian(q, ee)[:3]
            y_dot = ctl.model.frame_jacobian(ctl.traj.sample(t)[0], ee)[:3] @ qd_now
            assert np.allclose(J @ v, y_dot, atol=1e-6)


def test_an_estimate_off_the_reference_is_corrected_by_kp():
    ctl = _controller("joint")
    t, age = 4.0, 0.05
    q, qd = ctl.traj.sample(t - age)
    ctl.set_estimate(t - age, q - 0.01, qd)
    assert np.allclose(ctl.qd_ref(t) - ctl.traj.sample(t)[1], ctl.cfg.kp * 0.01)
