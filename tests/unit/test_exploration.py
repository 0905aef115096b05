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


def _settings(**kw):
    from visarm_core.scenario import validate_scenario

    s = validate_scenario(
        {"name": "t", "robot": "iiwa", "duration_s": 60.0, "exploration": {"space": "joint", **kw}}
    )
    return s.exploration


def test_joint_moves_explore_the_implicated_joints_within_the_budget():
    from visarm_core.exploration import exploration_config, joint_moves, moves_within

    x = _settings()
    dirs, joints = joint_moves(x, 7, [3])
    assert joints == (3,) and np.allclose(dirs, [np.eye(7)[3], -np.eye(7)[3]])
    dirs, joints = joint_moves(x, 7, [5, 1])
    assert joints == (1, 5) and len(dirs) == 8 and np.allclose(dirs[0], np.eye(7)[5])
    assert np.allclose(np.abs(dirs[4:]).sum(1), np.sqrt(2))  # the pair's mixes
    # three implicated (more than max_implicated 2) is ambiguous: every joint, implicated first
    dirs, joints = joint_moves(x, 7, [6, 2, 4])
    assert (
        joints is None
        and np.allclose(dirs[0], np.eye(7)[6])
        and np.allclose(dirs[2], np.eye(7)[2])
    )
    assert len(dirs) == moves_within(x, 14 + 28) == 24  # 30 s of 1.2 s moves
    dirs, joints = joint_moves(_settings(implicated_only=False), 7, [3])
    assert joints is None and np.allclose(dirs[0], np.eye(7)[3])
    cart = exploration_config(_settings(max_s=6.3, cartesian_grid=8), 7, "cartesian")
    assert len(cart.directions) == 5
    assert np.max(cart.directions @ cart.directions.T - 2 * np.eye(5)) < 0.5  # spread out


def test_a_brake_on_one_joint_is_explored_in_seconds_in_its_subspace():
    """The session after a contact implicating q4: +-q4 only; the estimates carry other joints'
    noise, the constraint stays on q4 (+e4: the brake blocks q4 going down)."""
    from visarm_core.exploration import ExplorationSession
    from visarm_core.model import RobotModel
    from visarm_core.robots import get_robot

    spec = get_robot("iiwa")
    sess = ExplorationSession(RobotModel(spec), _settings(on_contact=True), start_delay_s=0.3)
    q0 = np.radians(spec.home_deg)
    rng = np.random.default_rng(1)
    sess.observe(5.0, q0)
    assert sess.contact(5.0, {"joints": [4, 2], "first": 4}) and sess.implicated == [3, 1]
    sess = ExplorationSession(RobotModel(spec), _settings(on_contact=True), start_delay_s=0.3)
    sess.observe(5.0, q0)
    assert sess.contact(5.0, {"joints": [4], "first": 4})
    t, found, log = 5.0, [], sess.advance(5.0)[1]
    assert "of q4: 2 moves" in log[0][1]
    while sess.explorer is not None and t < 30:
        t = round(t + 0.01, 2)
        q = sess.command(t)
        q[3] = max(q[3], q0[3])  # the brake
        sess.observe(t, q + rng.normal(0, np.radians(0.2), 7))
        found += sess.advance(t)[0]
    assert t - 5.0 <= 8.0 and len(found) == 1
    L = found[0].L
    assert found[0].kind == "unilateral" and L.shape == (1, 7) and L[0, 3] > 0.999
    assert np.allclose(np.delete(L[0], 3), 0)


def test_constraint_metrics_score_against_the_simulators_truth():
    from visarm_core.metrics import constraint_metrics
    from visarm_core.scenario import SurfaceConfig

    events = [
        {"t": 1.0, "kind": "brake_engaged", "joint": 2, "side": "upper"},
        {"t": 2.0, "kind": "surface_contact", "surface": 1},
    ]
    L = np.zeros((1, 3))
    L[0, 1] = -0.99
    L[0, 0] = 0.14
    surfaces = [
        SurfaceConfig(point=[0, 0, 0], normal=[1, 0, 0]),
        SurfaceConfig(point=[0, 0, 0], normal=[0, 0, 2]),
    ]
    found = [
        {"t": 3.0, "space": "joint", "kind": "unilateral", "L": L},
        {"t": 3.5, "space": "cartesian", "kind": "unilateral", "L": [[0, 0, -1]]},
        {"t": 0.5, "space": "joint", "kind": "none", "L": np.zeros((0, 3))},
    ]
    m = constraint_metrics(found, events, surfaces, 3)
    assert m[0]["true"] == [[0.0, -1.0, 0.0]] and m[0]["sign_ok"] is True
    assert abs(m[0]["subspace_error_deg"] - np.degrees(np.arctan2(0.14, 0.99))) < 0.01
    assert m[1]["true"] == [[0.0, 0.0, 1.0]] and m[1]["sign_ok"] is False  # sign reversed
    assert m[1]["subspace_error_deg"] < 1e-6
    assert m[2]["true"] is None and m[2]["subspace_error_deg"] is None and m[2]["t_s"] == 0.5
