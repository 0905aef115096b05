"""Projected dynamics: algebraic properties with seeded random inputs, and against Pinocchio."""
import numpy as np
import pytest

from visarm_core.model import RobotModel
from visarm_core.projected_dynamics import (Dynamics, cartesian_constraint, constrained_terms, constraint_torques,
                                            forward_dynamics, projected_id, classical_id, projector)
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
        assert np.linalg.norm(P @ v) <= np.linalg.norm(v) + 1e-12  # projecting never increases a torque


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
        # with the recovered constraint torques the unconstrained dynamics hold: M qdd + h = tau - Jc^T lambda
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
    np.testing.assert_allclose(forward_dynamics(ct, tau, qd), pin.aba(m.model, m.data, q, qd, tau), atol=1e-8)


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
