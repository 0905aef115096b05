"""Projected-dynamics optimal control on Crocoddyl: its dynamics are ours, and it reaches the
goal."""

import crocoddyl
import numpy as np
import pinocchio as pin
import pytest

from visarm_core.model import RobotModel
from visarm_core.optimal_control import solve_projected_oc
from visarm_core.projected_dynamics import (
    Dynamics,
    cartesian_constraint,
    constrained_terms,
    forward_dynamics,
)
from visarm_core.robots import get_robot

RNG = np.random.default_rng(7)


@pytest.mark.parametrize("robot", ["planar3_vertical", "iiwa"])
def test_crocoddyl_contact_dynamics_are_the_projected_dynamics(robot):
    """Crocoddyl's 1-D contact forward dynamics == ``Mc^-1 (P (tau - h) + Cc qd)`` (and its free
    dynamics == Pinocchio's ABA: this fails, with garbage accelerations, on a Pinocchio the
    wheels were not built for)."""
    model = RobotModel(get_robot(robot))
    dyn = Dynamics(model)
    state = crocoddyl.StateMultibody(model.model)
    act = crocoddyl.ActuationModelFull(state)
    costs = crocoddyl.CostModelSum(state, act.nu)
    free = crocoddyl.DifferentialActionModelFreeFwdDynamics(state, act, costs)
    contacts = crocoddyl.ContactModelMultiple(state, act.nu)
    contacts.addContact(
        "c",
        crocoddyl.ContactModel1D(
            state, dyn.fid, 0.0, pin.LOCAL_WORLD_ALIGNED, np.eye(3), act.nu, np.zeros(2)
        ),
    )
    cont = crocoddyl.DifferentialActionModelContactFwdDynamics(
        state, act, contacts, costs, 0.0, False
    )
    fd, cd = free.createData(), cont.createData()
    spec = model.spec
    for _ in range(5):
        q = RNG.uniform(spec.lower * 0.6, spec.upper * 0.6)
        d = dyn.at(q, np.zeros(model.n))
        Jc, _ = cartesian_constraint(np.array([[0.0, 0.0, 1.0]]), d["J"], d["Jd"])
        qd = (np.eye(model.n) - np.linalg.pinv(Jc) @ Jc) @ RNG.normal(0, 0.5, model.n)
        d = dyn.at(q, qd)
        Jc, Jcd = cartesian_constraint(np.array([[0.0, 0.0, 1.0]]), d["J"], d["Jd"])
        ct = constrained_terms(d["M"], d["h"], d["g"], Jc, Jcd)
        tau = RNG.normal(0, 5, model.n)
        x = np.concatenate([q, qd])
        free.calc(fd, x, tau)
        np.testing.assert_allclose(
            fd.xout, pin.aba(model.model, model.data, q, qd, tau), atol=1e-8
        )
        cont.calc(cd, x, tau)
        np.testing.assert_allclose(cd.xout, forward_dynamics(ct, tau, qd), atol=1e-7)


def test_oc_reaches_the_terminal_goal_on_the_wall():
    model = RobotModel(get_robot("planar3_vertical"))
    q0 = model.ik_position(np.array([1.2, 0.0, -0.9]), np.radians([-10.0, -60.0, -60.0]))
    goal = np.array([2.0, 0.0, -0.9])
    sol = solve_projected_oc(model, q0, goal, 2.0, 0.01, normal=np.array([0.0, 0.0, 1.0]))
    assert sol.converged
    assert sol.us.shape == (200, 3) and sol.xs.shape == (201, 6)
    assert sol.goal_error_m < 1e-3
    assert np.linalg.norm(sol.xs[-1][3:]) < 0.05  # at rest at the end
    assert np.all(np.abs(sol.us) <= model.spec.torque_limit + 1e-9)
    dyn = Dynamics(model)
    for x in sol.xs[::20]:  # stays on the wall: Jc qd = 0 and z constant
        d = dyn.at(x[:3], x[3:])
        assert abs(d["J"][2] @ x[3:]) < 1e-2
        assert abs(d["y"][2] - goal[2]) < 1e-3
    # the feedback law gives the nominal torque on the nominal state
    assert sol.feedback(0, sol.xs[0][:3], sol.xs[0][3:]) == pytest.approx(sol.us[0])
