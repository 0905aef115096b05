"""Pairing by stamp, dropped-input counting, frame schedules, per-camera trackers, SimRun."""

import numpy as np
import pytest

from visarm_core.camera import FrameSchedule
from visarm_core.robots import get_robot
from visarm_core.scenario import Window, validate_scenario
from visarm_core.sim_arm import SimRun, SimRunParams
from visarm_core.sync import FaultCounter, FrameAssembler
from visarm_core.tracking import CameraTracker


def test_frame_assembler_hands_out_complete_frames_in_time_order():
    fa = FrameAssembler(["a", "b"], ("corners", "info"))
    assert not fa.add(20, "a", "corners", 1)
    assert fa.add(20, "a", "info", 2)
    fa.add(10, "b", "corners", 3)
    fa.add(10, "b", "info", 4)
    assert fa.ready(20, final=False) == []  # 10 lacks a, 20 lacks b
    fa.add(20, "b", "corners", 5)
    fa.add(20, "b", "info", 6)
    assert [k for k, _ in fa.ready(20, final=False)] == [20]
    # final: what is complete of the older frame goes too, in order
    assert fa.ready(20) == [(10, {"b": {"corners": 3, "info": 4}})]
    fa.add(30, "a", "corners", 7)  # never completed: dropped when final
    assert fa.ready(30) == [] and not fa.pending


def test_a_pairing_bounded_in_memory_keeps_the_newest():
    fa = FrameAssembler(["cam"], ("image", "info"), max_pending=4)
    for k in range(100):  # images whose camera info never comes
        assert not fa.add(k, "cam", "image", k)
    assert sorted(fa.pending) == [96, 97, 98, 99]
    assert fa.add(99, "cam", "info", "i99")
    assert fa.ready(99) == [(99, {"cam": {"image": 99, "info": "i99"}})] and not fa.pending


def test_fault_counter_reports_each_cause_once_and_counts_all():
    lines = []
    fc = FaultCounter(lines.append, "image")
    for _ in range(5):
        fc.dropped("left", ValueError("0-height image"))
    fc.dropped("right", ValueError("0-height image"))
    fc.dropped("left", RuntimeError("cv2 failed\nstack..."))
    assert fc.total == 7 and len(lines) == 3
    assert lines[0] == "left: image dropped (ValueError: 0-height image); further ones counted"
    assert "stack" not in lines[2]


def test_frame_schedule_takes_each_frame_once_and_skips_dropouts():
    s = FrameSchedule(10.0, [Window(from_s=0.3, to_s=0.5)])
    taken = [t for t in np.arange(0, 1.0, 0.01).round(3) if s.due(t)]
    assert taken == [0.0, 0.1, 0.2, 0.5, 0.6, 0.7, 0.8, 0.9]
    assert not s.due(0.9)  # the same frame index again: not due


def test_camera_tracker_rebuilds_on_new_intrinsics_and_refuses_invalid_ones():
    from sensor_msgs.msg import CameraInfo

    from visarm_ros.convert import lens_of

    def info(K, D=(0.0,) * 5, model="plumb_bob"):
        return CameraInfo(width=640, height=480, k=K, d=list(D), distortion_model=model)

    ct = CameraTracker("DICT_4X4_50", {0: 0.05})
    K = [500.0, 0, 320, 0, 500.0, 240, 0, 0, 1]
    t1 = ct.for_lens(lens_of(info(K)))
    assert ct.for_lens(lens_of(info(K))) is t1  # unchanged: the same tracker (its flip memory)
    K2 = list(K)
    K2[0] = 600.0
    assert ct.for_lens(lens_of(info(K2))) is not t1
    assert ct.for_lens(lens_of(info(K2, (-0.2, 0, 0, 0, 0)))).lens is not None  # distorted
    with pytest.raises(ValueError, match="invalid camera_info: camera_matrix"):
        lens_of(info([0.0] * 9))
    with pytest.raises(ValueError, match="distortion coefficients .* are not finite"):
        lens_of(info(K, [float("nan")] * 5))
    with pytest.raises(ValueError, match="unknown distortion_model 'kannala'"):
        lens_of(info(K, (0.1, 0, 0, 0), "kannala"))


def _run(mode="open_loop", duration=0.05):
    s = validate_scenario(
        {
            "name": "t",
            "robot": "planar3",
            "duration_s": duration,
            "home_hold_s": 0.0,
            "controller": {"mode": mode},
        }
    )
    return SimRun(s, SimRunParams(tick_rate_hz=100.0))


def test_sim_run_refuses_and_reports_without_moving_the_arm():
    sim = _run()
    q0 = sim.arm.state()[0].copy()

    bad = ValueError("position out of limits")
    events, ok = sim.command(bad)
    assert not ok and events[0][0] == "warn" and "out of limits" in events[0][1]
    # the same refusal within a second: counted, not logged again
    assert sim.command(bad) == ([], False) and sim.guard.rejected == 2
    # an effort command to a position-controlled arm: refused, mode unchanged
    events, ok = sim.command(("effort", np.full(3, 40.0)))
    assert not ok and sim.guard.rejected == 3 and sim.status()[2]["mode"] == "position"
    for _ in range(5):
        sim.step()
    assert np.allclose(sim.arm.state()[0], q0, atol=1e-6)
    # foreign commands: the first and every 1000th reported, the diagnostics at error
    assert len(sim.refuse_foreign()) == 1
    assert sum(len(sim.refuse_foreign()) for _ in range(999)) == 1
    message, level, values = sim.status()
    assert level == "error" and values["foreign_commands"] == 1000 and "foreign" in message
    sim.arm.close()


def test_sim_run_ends_at_the_duration_with_progress_lines():
    sim = _run(duration=0.1)
    sim.start()
    lines = []
    while not sim.over:
        sim.step()
        lines += sim.progress()
    assert sim.k == 10 and len(lines) == 10 and lines[-1][1].startswith("progress: sim time 0.1")
    assert "0 commands accepted" in sim.summary()
    sim.arm.close()


def test_a_position_command_never_jumps_further_than_the_velocity_limit_allows():
    sim = _run(duration=1.0)
    v, dt = sim.arm.spec.velocity_limit, sim.tick_dt
    q0 = sim.arm.q_cmd.copy()
    far = q0 + np.array([0.5, -0.3, 0.0])  # 30 deg in one tick: a broken or hostile driver
    events, ok = sim.command(("position", far))
    assert ok and events[0][0] == "warn" and "limited" in events[0][1], events
    assert np.all(np.abs(sim.arm.q_cmd - q0) <= v * dt + 2e-9)
    assert sim.arm.q_cmd[2] == q0[2] and sim.guard.limited == 1
    # a step within the limit passes exactly, and commands keep approaching a far target at the
    # limit's pace, reported once (then every 1000th)
    lines = []
    for _ in range(20):
        before = sim.arm.q_cmd.copy()
        lines += sim.command(("position", far))[0]
        sim.step()
        assert np.all(np.abs(sim.arm.q_cmd - before) <= v * dt + 2e-9)
    # q1's 0.5 rad at 0.03 rad a command: 16 limited, the 17th reaches the target
    assert lines == [] and sim.status()[2]["limited_commands"] == 16
    assert np.allclose(sim.arm.q_cmd, far)
    near = sim.arm.q_cmd + 0.5 * v * dt
    assert sim.command(("position", near)) == ([], True)
    assert np.array_equal(sim.arm.q_cmd, near)
    sim.arm.close()


def test_the_compute_budget_sums_its_stages_against_the_cores():
    from visarm_core.budget import Budget, measure_budget

    b = Budget(render_s=2.0, track_s=1.5, estimate_s=0.3, physics_s=0.2, cores=2)
    assert b.total_s == 4.0 and b.load == 2.0
    assert "this asks for 2.0x the CPU this machine has" in b.describe()
    assert "real-time factor <= 0.50" in b.describe()
    assert "25 % of this machine" in Budget(0.2, 0.2, 0.05, 0.05, cores=2).describe()
    s = validate_scenario({"name": "t", "robot": "planar3", "duration_s": 1.0})
    m = measure_budget(s, renderer="tiny", repeats=1)
    assert m.cores >= 1 and all(
        0 < v < 1e3 for v in (m.render_s, m.track_s, m.estimate_s, m.physics_s)
    )


def test_statuses_say_what_is_wrong():
    from visarm_core.tracking import tracking_status

    assert tracking_status({"a": None}, 0)[:2] == ("ok", "waiting for images")
    assert tracking_status({"a": 5, "b": 1}, 0)[:2] == ("warn", "b: fewer than 2 markers in view")
    level, message, values = tracking_status({"a": 5}, 3)
    assert level == "warn" and "3 image(s) dropped" in message and values["images_dropped"] == 3
    assert tracking_status({"a": 5, "b": 4}, 0)[:2] == ("ok", "tracking")
    assert tracking_status({"a": 5}, 0, 12)[2]["images_tracked"] == 12


def test_diagnostics_decode_and_sum_up_per_node():
    from visarm_ros.codecs import decode_diagnostics, diagnostics, health

    msgs = [
        diagnostics("ctl", "holding: the estimate is stale", {"mode": "kinematic"}, level="warn"),
        diagnostics("est", "estimating every joint", {}, level="ok"),
        diagnostics("ctl", "tracking on the estimates", {"mode": "kinematic"}, level="ok"),
    ]
    statuses = [st for m in msgs for st in decode_diagnostics(m)]
    assert statuses[0] == ("ctl", "warn", "holding: the estimate is stale", {"mode": "kinematic"})
    h = health(statuses)
    assert h["ctl"] == {
        "level": "ok",
        "message": "tracking on the estimates",
        "values": {"mode": "kinematic"},
        "warn": 1,
        "error": 0,
    }
    assert h["est"]["warn"] == 0


def test_the_arbiter_and_the_pipeline_report_holding_and_blind_joints():
    from visarm_core.arbitration import CommandArbiter
    from visarm_core.model import RobotModel
    from visarm_core.pipeline import FramePipeline
    from visarm_core.trajectory import make_trajectory

    s = validate_scenario(
        {"name": "t", "robot": "planar3", "duration_s": 2.0, "controller": {"mode": "kinematic"}}
    )
    model = RobotModel(get_robot("planar3"))
    arb = CommandArbiter(model, make_trajectory(s, model), s.controller, np.zeros(3))
    assert arb.status()[:2] == ("warn", "holding: no estimate yet")
    arb.set_estimate(0.0, np.zeros(3), np.zeros(3))
    arb.tick(0.0)
    assert arb.status()[:2] == ("ok", "tracking on the estimates")
    arb.tick(1.0)  # the estimate is a second old
    level, message, _ = arb.status()
    assert level == "warn" and message.startswith("holding: the estimate is stale")
    pipe = FramePipeline(s)
    assert pipe.status()[:2] == ("ok", "calibrating at home")


@pytest.mark.parametrize("rate", [30.0, 25.0, 7.0, 100.0])
def test_no_frame_is_due_before_the_promised_time(rate):
    """camera_sim acknowledges ticks up to ``next_due_s`` at once: on a 100 Hz tick grid, no
    tick before it may be due, and the first tick after it that is due is the next frame."""
    s = FrameSchedule(rate)
    ticks = [k / 100 for k in range(300)]
    promised = -1.0
    for t in ticks:
        due = s.due(t)
        assert not (due and t < promised), (t, promised)
        promised = s.next_due_s()
    assert s.last == int(np.floor(ticks[-1] * rate + 1e-6))


def test_ack_ahead_covers_the_ticks_between_frames_and_answers_repeats():
    from visarm_core.sync import AckAhead

    a, ms = AckAhead(), 1_000_000
    assert a.after(0, 33 * ms) == 33 * ms - AckAhead.MARGIN_NS  # a frame at 0: done until 33 ms
    assert a.after(10 * ms, 33 * ms) is None and a.after(20 * ms, 33 * ms) is None  # covered
    assert a.after(20 * ms, 33 * ms) == 33 * ms - AckAhead.MARGIN_NS  # re-sent tick: again
    assert a.after(30 * ms, 33 * ms) is None
    assert a.after(40 * ms, 66 * ms) == 66 * ms - AckAhead.MARGIN_NS  # the next frame's tick
    assert a.after(70 * ms, 50 * ms) == 70 * ms  # never behind the tick itself


def test_the_start_waits_for_the_nodes_then_goes_without_them_naming_them():
    from visarm_ros.codecs import ack_ready
    from visarm_ros.lockstep import LockstepCoordinator

    c = LockstepCoordinator(None, [], ["camera_sim", "recorder"])
    assert c.may_start(timeout_s=60.0) == (False, [])
    c.on_ack(ack_ready("camera_sim"))
    go, events = c.may_start(timeout_s=0.0)  # real time, waited long enough: start, and say so
    assert go and "recorder" in events[0][1] and "camera_sim" not in events[0][1]
    c.on_ack(ack_ready("recorder"))
    assert c.may_start(timeout_s=60.0) == (True, [])
    assert LockstepCoordinator(None, ["a"]).may_start(None) == (False, [])  # lockstep: no timeout


def test_a_huge_jump_is_refused_where_the_arm_says_so():
    s = validate_scenario({"name": "t", "robot": "planar3", "duration_s": 1.0})
    sim = SimRun(s, SimRunParams(tick_rate_hz=100.0, jump_refuse_steps=10.0))
    q0 = sim.arm.q_cmd.copy()
    events, ok = sim.command(("position", q0 + np.array([0.5, 0.0, 0.0])))  # 16 steps
    assert not ok and "refused" in events[0][1] and np.array_equal(sim.arm.q_cmd, q0)
    events, ok = sim.command(("position", q0 + np.array([0.2, 0.0, 0.0])))  # 7: limited
    assert ok and "limited" in events[0][1]
    sim.arm.close()


def test_due_buffer_hands_items_out_from_their_stamp_plus_the_latency_in_stamp_order():
    from visarm_core.sync import DueBuffer

    b = DueBuffer(0.04)
    for t, x in ((0.10, "b"), (0.0, "a"), (0.10, "b2"), (0.2, "c")):
        b.add(t, x)
    assert b.due(0.039) == [] and b.newest(0.039) is None
    assert b.due(0.04) == ["a"]  # due exactly at stamp + latency (whole nanoseconds)
    assert b.due(0.139) == [] and b.due(0.14) == ["b", "b2"]  # equal stamps: arrival order
    n = DueBuffer(0.04)
    for t, x in ((0.10, "b"), (0.0, "a"), (0.2, "c")):
        n.add(t, x)
    assert n.newest(0.039) is None and n.newest(0.2) == "b"  # the newest due, kept
    assert n.newest(0.239) == "b" and n.newest(0.24) == "c" and n.newest(10.0) == "c"
    assert DueBuffer().due(0.2) == [] and DueBuffer().newest(0.0) is None
    zero = DueBuffer(0.0)
    zero.add(0.3, "x")
    assert zero.due(0.3 - 1e-6) == [] and zero.due(0.3) == ["x"]


def test_frame_cpu_times_the_callback_and_the_whole_process_per_frame():
    import time

    from visarm_core.frame_cpu import FrameCpu

    def spin(s: float) -> None:  # CPU work, not sleep: process_time counts only CPU
        t = time.process_time()
        while time.process_time() - t < s:
            pass

    cpu = FrameCpu(window=3)
    assert cpu.stats() == {"frames": 0} and cpu.summary("x") == "x: 0 frames"
    for _ in range(4):
        spin(0.004)  # between frames: what the messaging would cost
        cpu.start()
        spin(0.002)  # the frame's own work
        cpu.done()
    s = cpu.stats()
    assert s["frames"] == 3  # the window: the newest frames
    assert 2.0 <= s["callback_cpu_ms_p50"] < 4.0
    # from one frame's end to the next's: the frame and what came between
    assert 6.0 <= s["process_cpu_ms_p50"] < 9.0 and s["process_cpu_ms_mean"] >= 6.0
    assert "the whole process per frame p50" in cpu.summary("tracker")
