"""Projected dynamics: algebraic properties with seeded random inputs, and against Pinocchio."""

import numpy as np
import pytest

from visarm_core.model import RobotModel
from visarm_core.projected_dynamics import (
    Dynamics,
    cartesian_constraint,
    classical_id,
    constrained_terms,
    constraint_torques,
    forward_dynamics,
    projected_id,
    projector,
)
from visarm_core.robots import get_robot

RNG = np.random.default_rng(42)


@pytest.mark.parametrize("n, k", [(3, 1), (7, 1), (7, 2), (7, 3)])
def test_projector_properties(n, k):
    for _ in range(5):
        Jc = RNG.normal(size=(k, n))
        P = projector(Jc)
        np.testing.assert_allclose(P @ P, P, atol=1e-10)
        np.testing.assert_allclose(P, P.T, atol=1e-10)
        np.testing.assert_allclose(Jc @ P, 0, atol=1e-10)
        lam = RNG.normal(size=k)
        np.testing.assert_allclose(P @ Jc.T @ lam, 0, atol=1e-10)
        v = RNG.normal(size=n)
        assert (
            np.linalg.norm(P @ v) <= np.linalg.norm(v) + 1e-12
        )  # projecting never increases a torque


@pytest.fixture(scope="module", params=["iiwa", "planar3"])
def robot(request):
    return Dynamics(RobotModel(get_robot(request.param)))


def _random_state(dyn):
    spec = dyn.model.spec
    return RNG.uniform(spec.lower * 0.6, spec.upper * 0.6), RNG.normal(0, 0.5, dyn.n)


def test_mc_invertible_and_constraint_kept(robot):
    for _ in range(5):
        q, qd = _random_state(robot)
        d = robot.at(q, qd)
        L = np.array([[0.0, 1.0, 0.0]]) if robot.n == 3 else RNG.normal(size=(2, 3))
        Jc, Jcd = cartesian_constraint(L, d["J"], d["Jd"])
        qd = projector(Jc) @ qd  # a state that satisfies Jc qd = 0
        d = robot.at(q, qd)
        Jc, Jcd = cartesian_constraint(L, d["J"], d["Jd"])
        ct = constrained_terms(d["M"], d["h"], d["g"], Jc, Jcd)
        assert np.linalg.cond(ct.Mc) < 1e8
        tau = RNG.normal(0, 5, robot.n)
        qdd = forward_dynamics(ct, tau, qd)
        # d/dt (Jc qd) = Jcd qd + Jc qdd = 0: the constraint stays satisfied
        np.testing.assert_allclose(Jcd @ qd + Jc @ qdd, 0, atol=1e-8)
        # with the recovered constraint torques the unconstrained dynamics hold: M qdd + h = tau -
        # Jc^T lambda
        JtL = constraint_torques(ct, tau, qd)
        np.testing.assert_allclose(ct.M @ qdd + ct.h, tau - JtL, atol=1e-8)
        # Jc^T lambda lies in the constrained directions only
        np.testing.assert_allclose(ct.P @ JtL, 0, atol=1e-8)


def test_no_constraint_is_plain_dynamics(robot):
    import pinocchio as pin

    q, qd = _random_state(robot)
    d = robot.at(q, qd)
    ct = constrained_terms(d["M"], d["h"], d["g"], np.zeros((0, robot.n)), np.zeros((0, robot.n)))
    tau = RNG.normal(0, 5, robot.n)
    m = robot.model
    np.testing.assert_allclose(
        forward_dynamics(ct, tau, qd), pin.aba(m.model, m.data, q, qd, tau), atol=1e-8
    )


def test_jd_matches_finite_difference(robot):
    q, qd = _random_state(robot)
    h = 1e-6
    Jp = robot.at(q + h * qd, qd)["J"]
    Jm = robot.at(q - h * qd, qd)["J"]
    np.testing.assert_allclose(robot.at(q, qd)["Jd"], (Jp - Jm) / (2 * h), atol=1e-6)


def test_projected_torque_never_exceeds_classical(robot):
    for _ in range(5):
        q, qd = _random_state(robot)
        d = robot.at(q, qd)
        Jc, Jcd = cartesian_constraint(np.array([[0.0, 0.0, 1.0]]), d["J"], d["Jd"])
        ct = constrained_terms(d["M"], d["h"], d["g"], Jc, Jcd)
        yr = RNG.normal(0, 1, 3)
        t_cl = classical_id(d["M"], d["J"], d["Jdqd"], yr, d["h"])
        t_pr = projected_id(ct, d["J"], d["Jdqd"], yr)
        assert np.linalg.norm(t_pr) <= np.linalg.norm(t_cl) + 1e-9


def _constrained(robot, L=None):
    q, qd = _random_state(robot)
    L = np.array([[0.0, 0.0, 1.0]]) if L is None else L
    d = robot.at(q, qd)
    Jc, _ = cartesian_constraint(L, d["J"], d["Jd"])
    qd = projector(Jc) @ qd
    d = robot.at(q, qd)
    Jc, Jcd = cartesian_constraint(L, d["J"], d["Jd"])
    return q, qd, d, constrained_terms(d["M"], d["h"], d["g"], Jc, Jcd)


def test_tau_c_sets_the_constraint_force_and_keeps_the_motion(robot):
    from visarm_core.projected_dynamics import contact_force_torque

    for _ in range(5):
        q, qd, d, ct = _constrained(robot)
        tau_m = projected_id(ct, d["J"], d["Jdqd"], RNG.normal(0, 1, 3))
        lam = RNG.normal(0, 5, 1)
        tau_c = contact_force_torque(ct, tau_m, qd, lam)
        np.testing.assert_allclose(ct.P @ tau_c, 0, atol=1e-8)  # only constrained directions
        np.testing.assert_allclose(
            forward_dynamics(ct, tau_m + tau_c, qd), forward_dynamics(ct, tau_m, qd), atol=1e-8
        )
        np.testing.assert_allclose(
            constraint_torques(ct, tau_m + tau_c, qd), ct.Jc.T @ lam, atol=1e-8
        )


def test_projected_osc_realises_the_allowed_task_acceleration():
    from visarm_core.projected_dynamics import projected_osc

    dyn = Dynamics(RobotModel(get_robot("iiwa")))
    for _ in range(5):
        q, qd, d, ct = _constrained(dyn)
        yr = RNG.normal(0, 1, 3)
        for tau0 in (None, RNG.normal(0, 5, 7)):
            qdd = forward_dynamics(ct, projected_osc(ct, d["J"], d["Jd"], qd, yr, tau0=tau0), qd)
            ydd = d["J"] @ qdd + d["Jdqd"]
            np.testing.assert_allclose(ydd[:2], yr[:2], atol=1e-7)  # tangential: as asked
            np.testing.assert_allclose(ydd[2], 0.0, atol=1e-7)  # normal: held by the constraint


def test_selection_osc_decouples_motion_and_force_in_free_space():
    from visarm_core.projected_dynamics import selection_osc

    dyn = Dynamics(RobotModel(get_robot("iiwa")))
    S = np.diag([0.0, 0.0, 1.0])
    for _ in range(5):
        q, qd = _random_state(dyn)
        d = dyn.at(q, qd)
        yr = RNG.normal(0, 1, 3)
        ct = constrained_terms(d["M"], d["h"], d["g"], np.zeros((0, 7)), np.zeros((0, 7)))
        tau = selection_osc(
            d["M"], d["J"], d["Jd"], qd, d["h"], yr, S, np.zeros(3), tau_null=RNG.normal(0, 5, 7)
        )
        ydd = d["J"] @ forward_dynamics(ct, tau, qd) + d["Jdqd"]
        np.testing.assert_allclose(
            ydd, (np.eye(3) - S) @ yr, atol=1e-7
        )  # the null-space torque stays out


def test_orientation_acceleration_points_back_to_the_goal():
    import pinocchio as pin

    from visarm_core.projected_dynamics import orientation_acceleration

    R = pin.exp3(np.array([0.0, 0.0, 0.1]))
    np.testing.assert_allclose(orientation_acceleration(R, R, np.zeros(3), 10, 1), 0, atol=1e-12)
    a = orientation_acceleration(
        np.eye(3), R, np.zeros(3), 10.0, 1.0
    )  # R is 0.1 rad about +z past the goal
    np.testing.assert_allclose(a, [0.0, 0.0, -1.0], atol=1e-9)


def test_recovered_constraint_force_matches_pybullet_contact():
    """The planar arm (vertical plane) resting its end effector on a real PyBullet wall under P h:
    the wall's measured normal force equals -lambda recovered from Jc^T lambda."""
    from visarm_core.scenario import validate_scenario
    from visarm_core.sim_arm import SimArm

    model = RobotModel(get_robot("planar3_vertical"))
    dyn = Dynamics(model)
    q0 = model.ik_position(np.array([1.4, 0.0, -0.9]), np.radians([-10.0, -60.0, -60.0]))
    s = validate_scenario(
        {
            "name": "t",
            "robot": "planar3_vertical",
            "duration_s": 2.0,
            "home_deg": np.degrees(q0).tolist(),
            "environment": {
                "surfaces": [
                    {
                        "point": [1.4, 0.0, -0.93],
                        "normal": [0, 0, 1],
                        "size_m": 2.0,
                        "friction": 0.0,
                    }
                ]
            },
        }
    )
    arm = SimArm(s)
    L = np.array([[0.0, 0.0, 1.0]])
    try:
        for _ in range(50):
            q, qd, _ = arm.state()
            d = dyn.at(q, qd)
            Jc, Jcd = cartesian_constraint(L, d["J"], d["Jd"])
            ct = constrained_terms(d["M"], d["h"], d["g"], Jc, Jcd)
            tau = ct.P @ d["h"]  # hold still, leaning on the wall
            arm.command_effort(tau)
            arm.step(0.01)
        lam = np.linalg.lstsq(Jc.T, constraint_torques(ct, tau, qd), rcond=None)[0][0]
        assert np.linalg.norm(arm.state()[1]) < 1e-3  # at rest: the wall holds it
        assert -lam > 5.0  # the arm leans its weight on the wall
        assert abs(arm.contact_force[0] - (-lam)) < 0.01 * abs(lam)
    finally:
        arm.close()
