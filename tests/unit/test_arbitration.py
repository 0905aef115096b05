"""The controller's arbitration (ROS-free): explorer takeover within the limits, the gentle
resume, constraints projected out of later steps, one step-and-limit clip."""

import numpy as np
import pytest

from visarm_core.arbitration import RESUME_S, RESUME_SPEED, CommandArbiter, clip_step
from visarm_core.model import RobotModel
from visarm_core.robots import get_robot
from visarm_core.scenario import validate_scenario
from visarm_core.trajectory import make_trajectory


def _arbiter(mode: str = "open_loop", robot: str = "planar3"):
    s = validate_scenario(
        {"name": "t", "robot": robot, "duration_s": 10.0, "controller": {"mode": mode}}
    )
    model = RobotModel(get_robot(robot))
    home = np.radians(s.home_deg)
    return CommandArbiter(model, make_trajectory(s, model), s.controller, home), home


def test_clip_step_limits_the_step_then_the_range():
    q = clip_step(
        np.array([1.0, -1.0, 0.05]),
        np.zeros(3),
        np.full(3, 0.1),
        np.array([-1.0, -0.05, -1.0]),
        np.ones(3),
    )
    assert np.allclose(q, [0.1, -0.05, 0.05])


def test_explorer_takeover_is_clipped_and_becomes_the_reference():
    arb, home = _arbiter()
    step = arb.spec.velocity_limit * arb.dt
    far = home + 1.0
    out = arb.tick(1.0, far)
    assert out.kind == "position" and out.probing
    assert np.allclose(out.values, clip_step(far, home, step, arb.spec.lower, arb.spec.upper))
    assert np.allclose(out.q_des, far) and np.allclose(out.qd_des, (far - home) / arb.dt)
    assert out.events and "takes over" in out.events[0][1]
    assert not arb.tick(1.01, far).events  # said once


def test_task_resumes_slowly_after_an_exploration():
    arb, home = _arbiter()
    arb.tick(1.0, home + 0.2)  # one explorer tick moved the arm a full step off the task
    q_off = arb.q_last.copy()
    out = arb.tick(1.01)
    assert not out.probing and "task resumed" in out.events[0][1]
    slow = RESUME_SPEED * arb.spec.velocity_limit * arb.dt
    moved = np.abs(out.values - q_off)
    assert np.all(moved <= slow + 1e-12) and np.allclose(moved.max(), slow.max())
    # what the resume limit held back is not desired motion: the reference carries it
    step = arb.spec.velocity_limit * arb.dt
    q_raw = clip_step(
        arb.traj.sample(1.01 + arb.dt)[0], q_off, step, arb.spec.lower, arb.spec.upper
    )
    assert np.allclose(out.q_des - arb.traj.sample(1.01)[0], out.values - q_raw)
    arb.tick(1.02 + RESUME_S)  # the slow approach is over: a full step is allowed again
    arb.q_last = q_off.copy()
    full = np.abs(arb.tick(1.03 + RESUME_S).values - q_off)
    assert full.max() > slow.max() * 1.5


def test_a_unilateral_joint_constraint_stops_steps_into_it_and_frees_steps_away():
    arb, home = _arbiter()
    L = np.zeros((1, arb.spec.n))
    L[0, 0] = 1.0  # q1 may only increase from here
    arb.add_constraint("joint", "unilateral", L)
    q_in = arb.q_last.copy()
    q_in[0] -= 0.01
    assert arb._project(q_in)[0] == pytest.approx(arb.q_last[0])
    q_out = arb.q_last.copy()
    q_out[0] += 0.01
    assert np.allclose(arb._project(q_out), q_out)


def test_torque_mode_hands_its_command_through():
    arb, home = _arbiter("classical_id", "iiwa")
    out = arb.tick(0.5)  # no estimate yet: the torque controller holds position
    assert out.kind == "position" and np.allclose(out.values, home)
    arb.set_estimate(1.0, home, np.zeros(7), np.ones(7))
    out = arb.tick(1.01)
    assert out.kind == "effort" and np.all(np.isfinite(out.values))
    assert np.allclose(arb.q_last, home)  # where the arm was seen: an explorer starts there
    out = arb.tick(1.5)  # the estimate went stale: a position hold, said as a warning
    assert out.kind == "position" and [lv for lv, _ in out.events] == ["warn"]


def test_task_start_waits_for_the_first_estimate_and_says_so():
    from visarm_core.arbitration import TaskStart

    ts = TaskStart(closed_loop=True, timeout_s=5.0)
    assert ts.poll(1000.0, False) == (False, [])
    go, events = ts.poll(1006.0, False)
    assert not go and events[0][0] == "error" and "no estimate after 6 s" in events[0][1]
    assert ts.poll(1007.0, False) == (False, [])  # told again only after another timeout
    go, events = ts.poll(1008.5, True)
    assert go and ts.epoch == 1008.5 and "after 8.5 s" in events[0][1]
    assert ts.poll(1010.0, False) == (True, [])  # started for good
    open_loop = TaskStart(closed_loop=False, timeout_s=5.0)
    assert open_loop.poll(3.0, False)[0] and open_loop.epoch == 3.0


def test_the_task_plays_from_its_start_on_a_wall_clock():
    from visarm_core.trajectory import Delayed

    s = validate_scenario(
        {
            "name": "t",
            "robot": "planar3",
            "duration_s": 10.0,
            "trajectory": {"type": "sinusoid", "amplitude_deg": [10, 0, 0], "period_s": [4, 4, 4]},
        }
    )
    model = RobotModel(get_robot("planar3"))
    inner = make_trajectory(s, model)
    home = np.radians(s.home_deg)
    traj = Delayed(inner, 0.0, home)
    assert np.array_equal(traj.sample(1.3)[0], inner.sample(1.3)[0])  # lockstep: unchanged
    traj.start_at(1.8e9)
    assert np.array_equal(traj.sample(1.8e9 - 1)[0], home)
    assert np.allclose(traj.sample(1.8e9 + 1.5)[0], inner.sample(1.5)[0], atol=1e-6)


@pytest.mark.parametrize("mode", ["kinematic", "projected_id"])
def test_a_modelled_latency_uses_each_estimate_from_its_stamp_plus_the_latency(mode):
    """With ``latency_s`` an estimate given early is in force from the tick at its stamp +
    latency, never before: the commands equal an arbiter's that is given each estimate just
    before that tick."""
    a, home = _arbiter(mode)
    delayed = CommandArbiter(a.model, a.traj, a.cfg, home, latency_s=0.04)
    rng = np.random.default_rng(5)
    ests = [
        (0.1 * k, home + rng.normal(0, 0.02, home.size), rng.normal(0, 0.1, home.size))
        for k in range(1, 6)
    ]
    for t, q, qd in ests:  # all of them at once, long before they are due
        delayed.set_estimate(t, q, qd)
    for k in range(70):
        t = round(0.01 * k, 6)
        for te, q, qd in ests:
            if abs(te + 0.04 - t) < 1e-9:
                a.set_estimate(te, q, qd)
        got, want = delayed.tick(t), a.tick(t)
        assert got.kind == want.kind and np.array_equal(got.values, want.values), t
