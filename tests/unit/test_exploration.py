"""Explorer: the move schedule and the constraint it recovers on a synthetic constrained arm."""

import numpy as np
import pytest

from visarm_core.constraints import blocked_velocity, sign_ok, subspace_error_deg
from visarm_core.exploration import ExplorationConfig, Explorer, joint_directions
from visarm_core.model import RobotModel
from visarm_core.robots import get_robot

MODEL = RobotModel(get_robot("iiwa"))
Q0 = np.radians([0, 20, 0, -60, 0, 50, 0])


def _run(cfg, plant, noise=0.0, seed=0):
    """Feed the explorer estimates of a plant: ``q = plant(q_cmd)`` (+ noise), at 30 Hz."""
    rng = np.random.default_rng(seed)
    ex = Explorer(MODEL, Q0, 1.0, cfg)
    t = 1.0
    while not ex.finished(t):
        q = plant(ex.command(t))
        ex.observe(t, q + rng.normal(0, noise, 7))
        t += 1 / 30
    return ex


def test_schedule_returns_to_hold_and_lasts_as_announced():
    cfg = ExplorationConfig(space="joint", amplitude=0.05, directions=np.eye(7)[:2])
    ex = Explorer(MODEL, Q0, 2.0, cfg)
    assert ex.duration_s == pytest.approx(
        cfg.rest_s + 2 * (2 * cfg.move_s + cfg.settle_s + cfg.rest_s)
    )
    far = ex.command(2.0 + cfg.rest_s + cfg.move_s + 0.01)  # settle of move 1: fully out
    assert far[0] == pytest.approx(Q0[0] + 0.05) and np.allclose(far[1:], Q0[1:])
    assert np.allclose(ex.command(2.0 + ex.duration_s + 0.1), Q0) and ex.finished(
        2.0 + ex.duration_s + 0.1
    )
    with pytest.raises(ValueError):
        Explorer(MODEL, Q0, 0.0, ExplorationConfig(space="task"))


@pytest.mark.parametrize("joints", [[0], [0, 1]])
def test_joint_space_brakes_recovered(joints):
    L = np.eye(7)[joints]  # unilateral: q_j may only increase from the hold pose

    def plant(q_cmd):
        return (
            Q0 + blocked_velocity((q_cmd - Q0)[None], L, True)[0]
            if np.any(L @ (q_cmd - Q0) < 0)
            else q_cmd
        )

    est = _run(
        ExplorationConfig(
            space="joint", amplitude=np.radians(3), directions=joint_directions(7, 28)
        ),
        plant,
        noise=np.radians(0.05),
    )
    assert est.result().L.shape[0] == len(joints)
    assert subspace_error_deg(L, est.result().L) < 3.0
    assert est.result().kind == "unilateral" and sign_ok(L, est.result().L)


def test_cartesian_plane_recovered_through_the_kinematics():
    n = np.array([0.0, -np.sin(np.radians(47)), np.cos(np.radians(47))])
    x0 = MODEL.ee_position(Q0)

    def plant(
        q_cmd,
    ):  # the end effector slides on the plane through x0 (no friction): project the motion
        dx = MODEL.ee_position(q_cmd) - x0
        if dx @ n >= 0:
            return q_cmd
        return MODEL.ik_position(x0 + dx - (dx @ n) * n, q_cmd)

    ex = _run(ExplorationConfig(space="cartesian", amplitude=0.05), plant)
    est = ex.result()
    assert (
        subspace_error_deg(n[None], est.L) < 1.0
        and est.kind == "unilateral"
        and sign_ok(n[None], est.L)
    )
    cmd, obs = ex.displacements()
    assert cmd.shape == obs.shape == (64, 3)


def test_two_unilateral_brakes_with_per_joint_stops():
    """Real brakes stop their own joint only: a move stopped by q1's brake still moves q2 freely,
    so the blocked moves share no null space (see constraints._lost_motion_rows)."""
    L = np.eye(7)[[0, 1]]

    def plant(q_cmd):
        q = q_cmd.copy()
        q[:2] = np.maximum(
            q[:2], Q0[:2]
        )  # each brake: its joint may only increase from the hold pose
        return q

    est = _run(
        ExplorationConfig(
            space="joint", amplitude=np.radians(3), directions=joint_directions(7, 28)
        ),
        plant,
        noise=np.radians(0.05),
    ).result()
    assert est.L.shape[0] == 2 and est.kind == "unilateral" and sign_ok(L, est.L)
    assert subspace_error_deg(L, est.L) < 3.0


def test_two_unilateral_brakes_robust_to_sag_of_the_other_joints():
    """While a brake holds, a servoed arm's other joints fall short of their commands (measured
    0.3-0.5 deg on q3 with brakes on q1 and q2): the rows must not lean toward q3."""
    L = np.eye(7)[[0, 1]]

    def plant(q_cmd):
        q = q_cmd.copy()
        q[:2] = np.maximum(q[:2], Q0[:2])
        if np.any(q_cmd[:2] < Q0[:2]):  # a brake is holding: q3 keeps only 85 % of its move
            q[2] = Q0[2] + 0.85 * (q_cmd[2] - Q0[2])
        return q

    est = _run(
        ExplorationConfig(
            space="joint", amplitude=np.radians(5), directions=joint_directions(7, 28)
        ),
        plant,
        noise=np.radians(0.05),
    ).result()
    assert est.L.shape[0] == 2 and est.kind == "unilateral" and sign_ok(L, est.L)
    assert subspace_error_deg(L, est.L) < 1.0


def test_exploration_session_triggers_explores_publishes_and_cools_down():
    from visarm_core.exploration import ExplorationSession
    from visarm_core.model import RobotModel
    from visarm_core.robots import get_robot
    from visarm_core.scenario import validate_scenario

    s = validate_scenario(
        {"name": "t", "robot": "planar3", "duration_s": 60.0, "exploration": {"space": "joint"}}
    )
    model = RobotModel(get_robot("planar3"))
    sess = ExplorationSession(model, s.exploration, start_delay_s=0.3)
    assert sess.request() == (False, "no estimate yet: cannot hold the arm")
    q0 = np.radians(s.home_deg)
    sess.observe(1.0, q0)
    assert sess.contact(1.0, {"joints": [1]}) == s.exploration.on_contact
    sess.requested = True
    _, log = sess.advance(1.0)
    assert sess.explorer is not None and "joint-space exploration" in log[0][1]
    assert sess.request()[0] is False  # one at a time
    assert not sess.contact(1.5, {"joints": [1]})
    # a free arm: the estimates follow the commands, nothing blocks
    t, found = 1.0, []
    while sess.explorer is not None and t < 60:
        t = round(t + 0.01, 2)
        q = sess.command(t)
        sess.observe(t, q)
        f, log = sess.advance(t)
        found += f
    assert len(found) == 1 and found[0].space == "joint" and sess.n_published == 1
    assert found[0].L.shape[1] in (0, 3) and sess.command(t + 1) is None
    assert ("info", "exploration done: control back to the controller") in log
    assert not sess.contact(t + 0.1, {"joints": [1]})  # cooling down
    assert sess.contact(t + s.exploration.repeat_after_s + 0.1, {}) == s.exploration.on_contact
