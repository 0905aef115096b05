"""Contact residuals and detection on synthetic signals."""

import numpy as np
import pytest

from visarm_core.contact import ContactDetector, KinematicResidual, ThresholdCalibrator, Thresholds


def test_residual_zero_when_tracking_and_rises_on_blocked_joint():
    res = KinematicResidual(2, K=10.0)
    dt, v = 1 / 30, np.array([0.2, -0.1])
    x = np.zeros(2)
    r = res.update(0.0, x, v)
    for k in range(1, 60):  # free motion, perfectly tracked
        x = x + dt * v
        r = res.update(k * dt, x, v)
    assert np.max(np.abs(r)) < 1e-9
    for k in range(60, 120):  # joint 0 blocked: the contact takes its velocity away
        x = x + dt * np.array([0.0, -0.1])
        r = res.update(k * dt, x, v)
    assert r[0] == pytest.approx(0.2, rel=0.05)  # rd = -K r + K qd_C  ->  r -> qd_C
    assert abs(r[1]) < 1e-9


def test_thresholds_from_contact_free_statistics():
    rng = np.random.default_rng(0)
    cal = ThresholdCalibrator(k_contact=6, k_stop=12)
    for _ in range(200):
        cal.add(rng.normal(0, [0.01, 0.02], 2))
    th = cal.thresholds()
    assert np.all(th.contact > 3 * np.array([0.01, 0.02])) and np.all(th.stop > th.contact)
    with pytest.raises(ValueError, match="calibration samples"):
        ThresholdCalibrator().thresholds()


def test_one_push_is_one_detection_with_hysteresis_and_refractory():
    th = Thresholds(np.array([0.1, 0.1]), np.array([0.5, 0.5]))
    det = ContactDetector(th, np.array([0.02, 0.02]), combine="both", refractory_s=0.5)
    t, events = 0.0, []
    for k in range(300):
        t = k / 30
        bump = 0.3 * np.exp(-(((t - 3.0) / 0.15) ** 2)) + 0.15 * np.exp(
            -(((t - 3.4) / 0.1) ** 2)
        )  # push + bounce
        r = np.array([bump, 0.0])
        ev = det.update(t, r, np.array([bump / 3, 0.0]))
        if ev:
            events.append(ev)
    assert len(events) == 1 and events[0]["first"] == 0 and 2.8 < events[0]["t"] < 3.1


def test_combination_rule_needs_both_by_default():
    th = Thresholds(np.array([0.1]), np.array([0.5]))
    det = ContactDetector(th, np.array([0.05]))
    assert (
        det.update(0.0, np.array([0.3]), np.array([0.0])) is None
    )  # residual only (e.g. estimation error)
    assert det.update(0.1, np.array([0.3]), np.array([0.1])) is not None
    with pytest.raises(ValueError):
        ContactDetector(th, np.array([0.05]), combine="either")


def test_contact_metrics_matching():
    from visarm_core.metrics import contact_metrics

    ev = [
        {"t": 3.0, "kind": "push_start"},
        {"t": 5.0, "kind": "push_start"},
        {"t": 1.0, "kind": "brake_engaged"},
    ]
    m = contact_metrics(ev, [3.04, 3.2, 7.0])
    assert m["detected"] == 1 and m["missed"] == 1 and m["false_positives"] == 2
    assert m["latency_ms_median"] == 40.0 and m["events_s"] == [3.0, 5.0]


def test_a_joint_joining_an_ongoing_contact_extends_it():
    th = Thresholds(np.array([0.1, 0.1, 0.1]), np.array([0.5, 0.5, 0.5]))
    det = ContactDetector(th, np.array([0.02, 0.02, 0.02]))
    out = [
        det.update(0.0, np.array([0.3, 0.0, 0.0]), np.array([0.05, 0, 0])),
        det.update(0.1, np.array([0.3, 0.2, 0.0]), np.array([0.05, 0.05, 0])),
        det.update(0.2, np.array([0.3, 0.2, 0.0]), np.array([0.05, 0.05, 0])),
    ]
    assert out[0]["joints"] == [0] and not out[0]["extends"]
    assert out[1]["joints"] == [1] and out[1]["extends"] and out[2] is None


def test_brake_events_are_matched_by_the_joints_a_detection_implicates():
    from visarm_core.metrics import contact_metrics

    ev = [
        {"t": 2.67, "kind": "brake_blocking", "joint": 2},
        {"t": 2.70, "kind": "brake_blocking", "joint": 3},
        {"t": 2.75, "kind": "brake_blocking", "joint": 1},
    ]
    det = [
        {"t": 2.72, "joints": [2], "extends": False},
        {"t": 2.80, "joints": [1], "extends": True},
    ]
    m = contact_metrics(ev, det)
    assert m["detected"] == 2 and m["missed"] == 1 and m["false_positives"] == 0  # q3 missed
    assert m["detections_s"] == [2.72]  # extensions are not new contacts
    det.append({"t": 2.9, "joints": [3], "extends": True})
    assert contact_metrics(ev, det)["detected"] == 3


@pytest.mark.parametrize("t0", [0.0, 1.8e9])  # a simulated run; a real arm's wall clock
def test_monitor_calibrates_then_detects_a_blocked_joint_once(t0):
    """The same from the task's start, whatever the clock's epoch (the first reference's)."""
    from visarm_core.contact import ContactMonitor

    rng = np.random.default_rng(3)
    mon = ContactMonitor(
        2, home_hold_s=0.5, params={"calibration_s": 1.0, "calibration_delay_s": 0.5}
    )
    events, calibrated_at = [], None
    q_block = None
    for k in range(400):
        t = k / 100
        q_des = np.array([0.3 * np.sin(t), 0.0])
        mon.add_reference(t0 + t, q_des)
        q = q_des + rng.normal(0, 1e-4, 2)
        if t >= 3.0:  # joint 1 blocked from 3 s on while the reference moves on
            q_block = q[0] if q_block is None else q_block
            q[0] = q_block
        out = mon.update(t0 + t, q)
        if out.thresholds is not None:
            calibrated_at = t
        if out.event is not None:
            events.append(out.event)
    assert calibrated_at is not None and 2.0 <= calibrated_at < 2.1
    assert len(events) == 1 and events[0]["first"] == 1 and 3.0 <= events[0]["t"] - t0 < 3.2


def test_monitor_rejects_unknown_parameters():
    from visarm_core.contact import ContactMonitor

    with pytest.raises(ValueError, match=r"unknown parameter\(s\) \[.k_contactt.\]"):
        ContactMonitor(2, 0.5, {"k_contactt": 3})


def test_same_joint_rule_ignores_cross_talk_split_over_joints():
    th = Thresholds(np.array([0.1, 0.1]), np.array([0.5, 0.5]))
    det = ContactDetector(th, np.array([0.05, 0.05]), combine="same_joint")
    # residual high on joint 2 (estimation cross-talk), sheer high on joint 1 (a slow joint
    # lagging): no contact
    assert det.update(0.0, np.array([0.0, 0.3]), np.array([0.1, 0.0])) is None
    ev = det.update(0.1, np.array([0.3, 0.0]), np.array([0.1, 0.0]))
    assert ev is not None and ev["joints"] == [0]


def test_flat_side_metrics():
    from visarm_core.metrics import flat_side_metrics

    th = np.linspace(0, 2 * np.pi, 200)
    ref = np.c_[0.1 * np.cos(th), np.zeros_like(th), 0.5 + 0.1 * np.sin(th)]
    ideal = ref.copy()
    ideal[:, 2] = np.maximum(ideal[:, 2], 0.45)
    m = flat_side_metrics(ideal, ref, ideal, [0, 0, 0.44], [0, 0, 1], offset=0.01)
    assert m["path_rms_m"] < 1e-12 and m["command_depth_max_m"] < 1e-12
    assert abs(m["reference_depth_max_m"] - 0.05) < 1e-3
    m = flat_side_metrics(
        ref, ref, ref, [0, 0, 0.44], [0, 0, 1], offset=0.01
    )  # ignoring the table
    assert abs(m["path_max_m"] - 0.05) < 1e-3 and abs(m["command_depth_max_m"] - 0.05) < 1e-3


def _holding_monitor_events(
    step_at: float, seen_from: float | None, n_steps: int = 400, scope: str = "all"
):
    """A hold (reference constant), estimates at 30 Hz with noise; joint 2's estimate steps by
    1 deg at ``step_at``; joint 1 is unobservable until ``seen_from``."""
    from visarm_core.contact import ContactMonitor

    rng = np.random.default_rng(5)
    prm = {"calibration_s": 1.0, "calibration_delay_s": 0.5, "reacquire_joints": scope}
    mon = ContactMonitor(2, home_hold_s=0.5, params=prm)
    events = []
    for k in range(n_steps):
        t = k / 30
        mon.add_reference(t, np.zeros(2))
        q = rng.normal(0, 2e-4, 2)
        if t >= step_at:
            q[1] += np.radians(1.0)
        seen = np.array([seen_from is None or t >= seen_from, True])
        out = mon.update(t, q, seen)
        if out is not None and out.event is not None:
            events.append(out.event)
    return events


def test_monitor_ignores_the_reconvergence_when_a_joint_comes_into_view():
    # the same 1 deg step is a contact when nothing else happens ...
    assert len(_holding_monitor_events(step_at=5.0, seen_from=None)) == 1
    # ... but not when it comes with joint 1 coming into view (the estimate re-converging), when
    # re-acquiring mutes every joint or the joints distal of the changed one
    assert _holding_monitor_events(step_at=5.0, seen_from=5.0) == []
    assert _holding_monitor_events(step_at=5.0, seen_from=5.0, scope="distal") == []
    # or (the default) the changed one and those the change stepped over their threshold
    assert _holding_monitor_events(step_at=5.0, seen_from=5.0, scope="moved") == []
    # muting the changed joint only leaves joint 2 watched
    assert len(_holding_monitor_events(step_at=5.0, seen_from=5.0, scope="changed")) == 1
    # the same step half a second later is no re-convergence, whatever the scope
    assert len(_holding_monitor_events(step_at=5.5, seen_from=5.0, scope="moved")) == 1


def _flicker_brake_events(scope: str) -> list:
    """Joint 1 moves at 0.2 rad/s through its servo and is blocked (at 0.19 rad, about 4 s)
    while joint 2 (held) flickers in and out of view every 0.1 s from 3.8 s on."""
    from visarm_core.contact import ContactMonitor

    rng = np.random.default_rng(11)
    prm = {"calibration_s": 1.0, "calibration_delay_s": 0.5, "reacquire_joints": scope}
    mon = ContactMonitor(2, home_hold_s=0.5, params=prm)
    events, q1, dt = [], 0.0, 1 / 300
    for k in range(1800):
        t = k * dt
        q_des = np.array([0.2 * max(t - 3.0, 0.0), 0.0])
        mon.add_reference(t, q_des)
        q1 = min(q1 + dt * 15.0 * (q_des[0] - q1), 0.19)  # a servo; the brake blocks at 0.19 rad
        if k % 10 == 0:  # 30 Hz estimates
            q = np.array([q1, 0.0]) + rng.normal(0, 2e-4, 2)
            seen = np.array([True, t < 3.8 or int(t * 10) % 2 == 0])
            out = mon.update(t, q, seen)
            if out is not None and out.event is not None and not out.event["extends"]:
                events.append(out.event)
    return events


def test_a_brake_is_seen_while_another_joint_flickers():
    for scope in ("moved", "changed"):
        ev = _flicker_brake_events(scope)
        assert len(ev) == 1 and ev[0]["first"] == 1 and 4.0 < ev[0]["t"] < 4.3, (scope, ev)
    assert _flicker_brake_events("all") == []  # muting every joint hides it


def test_an_unseen_joints_motion_competes_in_the_dominance_test():
    # joint 1 is unseen and moves (its held estimate lags 3 deg); joint 2, seen, absorbs part
    # of it (1 deg): the seen joint does not stand out, so no contact is declared on it
    th = Thresholds(np.array([0.1, 0.1]), np.array([1.0, 1.0]))
    det = ContactDetector(th, np.radians([0.2, 0.2]), "same_joint", opposed=True, dominance=2.0)
    r, sheer = np.array([-0.5, -0.5]), np.radians([3.0, 1.0])
    unseen = np.array([True, False])
    assert det.update(0.0, r, sheer, mute=unseen) is None
    ev = det.update(0.1, r, np.radians([0.0, 1.0]), mute=unseen)  # nothing else moves
    assert ev is not None and ev["joints"] == [1]


def _dropout_events(params: dict) -> list:
    """A joint tracking a moving reference through a servo (15 1/s), held while the camera is out
    (3.0-3.5 s: the controller holds on a stale estimate), then catching up."""
    from visarm_core.contact import ContactMonitor

    rng = np.random.default_rng(6)
    mon = ContactMonitor(
        1, home_hold_s=0.5, params={"calibration_s": 1.0, "calibration_delay_s": 0.5, **params}
    )
    q, q_cmd, dt, events = 0.0, 0.0, 1 / 300, []
    for k in range(1800):
        t = k * dt
        q_des = 0.3 * np.sin(0.8 * max(t - 2.0, 0.0))
        dark = 3.0 <= t < 3.5
        if not dark:
            q_cmd = q_des  # the controller follows the reference while it sees the arm, else holds
        mon.add_reference(t, np.array([q_des]))
        q += dt * 15.0 * (q_cmd - q)
        if k % 10 == 0 and not dark:  # 30 Hz estimates
            out = mon.update(t, np.array([q + rng.normal(0, 2e-4)]))
            if out is not None and out.event is not None:
                events.append(out.event)
    return events


def test_monitor_restarts_after_an_estimate_gap():
    # without the restart, the arm held during a camera dropout reads as a contact when it returns
    no_restart = {"max_gap_s": float("inf"), "reacquire_s": 0.0, "opposed": False, "confirm": 1}
    assert len(_dropout_events(no_restart)) >= 1
    assert _dropout_events({}) == []


def test_a_slow_cameras_frame_period_is_not_a_dropout():
    # 4 Hz estimates (longer apart than max_gap_s) and one 1.5 s dropout: the residual restarts
    # once, at the dropout; 30 Hz estimates and a 0.3 s dropout (max_gap_s decides): once too
    from visarm_core.contact import ContactMonitor

    def restarts(times) -> int:
        mon = ContactMonitor(1, home_hold_s=0.5)
        mon.add_reference(0.0, np.zeros(1))
        n = 0
        for t in times:
            before = mon.res
            mon.update(t, np.zeros(1))
            n += mon.res is not before
        return n

    assert restarts([*np.arange(0.0, 3.0, 0.25), *np.arange(4.5, 6.0, 0.25)]) == 1
    assert restarts([*np.arange(0.0, 3.0, 1 / 30), *np.arange(3.3, 4.0, 1 / 30)]) == 1


def _blind_joint_events(flag_blind: bool) -> list:
    """Joint 1's reference moves from 3 s on while its estimate stays frozen (the estimator holds a
    joint it cannot see), flagged unobservable or not."""
    from visarm_core.contact import ContactMonitor

    rng = np.random.default_rng(7)
    mon = ContactMonitor(
        2, home_hold_s=0.5, params={"calibration_s": 1.0, "calibration_delay_s": 0.5}
    )
    events = []
    for k in range(180):
        t = k / 30
        q_des = np.array([0.2 * max(t - 3.0, 0.0), 0.0])
        mon.add_reference(t, q_des)
        q = q_des + rng.normal(0, 2e-4, 2)
        blind = t >= 2.9
        if blind:
            q[0] = 0.0
        out = mon.update(t, q, np.array([not (blind and flag_blind), True]))
        if out is not None and out.event is not None:
            events.append(out.event)
    return events


def test_monitor_leaves_blind_joints_out_of_the_tests():
    assert (
        len(_blind_joint_events(flag_blind=False)) == 1
    )  # a frozen joint that is "seen" reads as blocked
    assert _blind_joint_events(flag_blind=True) == []


def test_fit_motion_thresholds_covers_every_sample_with_the_least_rise():
    from visarm_core.contact import fit_motion_thresholds, motion_features

    rng = np.random.default_rng(11)
    v = rng.uniform(-1, 1, (300, 2))
    a = rng.uniform(-3, 3, (300, 2))
    away = rng.uniform(0, 1, 300)
    F = np.array([motion_features(vi, ai, d) for vi, ai, d in zip(v, a, away)])
    excess = np.c_[0.05 * np.abs(v[:, 0]), 0.01 * away + 0.02 * np.abs(a[:, 1])]
    excess *= rng.uniform(0.5, 1.0, excess.shape)
    C = fit_motion_thresholds(F, excess, safety=1.0)
    rise = np.einsum("mnk,nk->mn", F, C)
    assert np.all(rise >= excess - 1e-9) and np.all(C >= 0)
    # the generating terms are found (own speed for joint 1, distance + own accel for joint 2)
    assert C[0, 1] == pytest.approx(0.05, rel=0.1) and C[0, [0, 2, 3, 4]].sum() < 0.01
    assert C[1, 0] + 3 * C[1, 2] <= 0.0705
    assert np.allclose(fit_motion_thresholds(F, excess, safety=1.5), 1.5 * C)
    assert np.all(fit_motion_thresholds(F, np.zeros_like(excess)) == 0)


def test_motion_thresholds_file_round_trip_and_clear_errors(tmp_path):
    from visarm_core.contact import MotionThresholds

    mt = MotionThresholds(np.full((2, 5), 0.1), np.full((2, 5), 0.001), ("a", "b"), {"seed": 1})
    path = tmp_path / "th.yaml"
    mt.save(path)
    back = MotionThresholds.load(path, ("a", "b"))
    assert np.allclose(back.residual, mt.residual) and back.meta == {"seed": 1}
    r, s = back.rise(np.array([1.0, 0.0]), np.array([0.0, 2.0]), away=0.5)
    assert r[0] == pytest.approx(0.1 * (0.5 + 1 + 0 + 1 + 2)) and s[1] == pytest.approx(0.0055)
    with pytest.raises(ValueError, match="learnt for joints"):
        MotionThresholds.load(path, ("a", "c"))
    bad = mt.as_dict()
    bad["residual"][0][0] = -1
    with pytest.raises(ValueError, match="non-negative"):
        MotionThresholds.from_dict(bad)
    (tmp_path / "x.yaml").write_text("format: something else\n")
    with pytest.raises(ValueError, match=r"x\.yaml: not a thresholds file"):
        MotionThresholds.load(tmp_path / "x.yaml")
    with pytest.raises(ValueError, match="not found"):
        MotionThresholds.load(tmp_path / "missing.yaml")


def _spike_events(params: dict, kind: str) -> list:
    """Holding still at 30 Hz; at 3 s joint 1's estimate errs: ``spike`` one frame 1 deg off,
    ``push`` pushed 1 deg over 0.1 s and held."""
    from visarm_core.contact import ContactMonitor

    rng = np.random.default_rng(9)
    mon = ContactMonitor(
        2,
        home_hold_s=0.5,
        params={"calibration_s": 1.0, "calibration_delay_s": 0.5, "reacquire_s": 0.3, **params},
        velocity_limit=np.array([1.0, 1.0]),
    )
    events = []
    for k in range(180):
        t = k / 30
        mon.add_reference(t, np.zeros(2))
        q = rng.normal(0, 2e-4, 2)
        off = 0.0
        if kind == "spike" and k == 90:
            off = 1.0
        if kind == "push" and k >= 90:
            off = min((k - 89) / 3, 1.0)
        q[0] += np.radians(off)
        out = mon.update(t, q)
        if out is not None and out.event is not None and not out.event["extends"]:
            events.append(out.event)
    return events


def test_single_frame_spikes_and_snaps_are_not_contacts_but_a_push_is():
    old = {"opposed": False, "confirm": 1, "jump_speed": 0.0}
    assert len(_spike_events(old, "spike")) == 1  # the detector before: one frame was enough
    assert _spike_events({}, "spike") == []  # two successive frames are needed now
    ev = _spike_events({}, "push")
    assert len(ev) == 1 and ev[0]["first"] == 1 and 3.0 < ev[0]["t"] < 3.2


def test_opposed_rule_wants_the_residual_against_the_sheer_difference():
    """A contact: the joint lags (sheer < 0) the motion it lost (r > 0), or is pushed (sheer > 0)
    and reads as motion taken away (r < 0). An estimate snapping back to the truth after an error
    moves with the error's sign removed: r and sheer of one sign."""
    th = Thresholds(np.array([0.1]), np.array([1.0]))
    for r, sheer, fires in ((0.3, -0.1, True), (-0.3, 0.1, True), (0.3, 0.1, False)):
        det = ContactDetector(th, np.array([0.05]), "same_joint", opposed=True, confirm=2)
        got = [det.update(k / 30, np.array([r]), np.array([sheer])) for k in range(3)]
        assert (got[0] is None) and ((got[1] is not None) == fires)


def test_an_estimate_faster_than_the_arm_mutes_new_contacts():
    from visarm_core.contact import ContactMonitor

    mon = ContactMonitor(
        1,
        0.5,
        {"calibration_s": 1.0, "calibration_delay_s": 0.5, "reacquire_s": 0.3, "jump_speed": 1.5},
        velocity_limit=np.array([1.0]),
    )
    rng, quiet = np.random.default_rng(2), []
    for k in range(150):
        t = k / 30
        mon.add_reference(t, np.zeros(1))
        q = rng.normal(0, 2e-4, 1) + (np.radians(5.0) if k >= 90 else 0.0)  # 2.6 rad/s jump
        mon.update(t, q)
        quiet.append(bool((mon.quiet_until > t).any()))
    assert quiet[90] and quiet[95] and not quiet[89] and not quiet[110]


def test_monitor_rises_with_the_learnt_motion_thresholds(tmp_path):
    """A joint that lags its expected motion by 0.5 deg per 0.8 rad/s (a servo slower than
    modelled) is a contact to the rest thresholds, not once the cell's motion thresholds (learnt:
    own speed and acceleration terms) are loaded."""
    from visarm_core.contact import ContactMonitor, MotionThresholds

    lag_per_speed = np.radians(0.5) / 0.8  # [s]
    res = np.array([[0.0, 0.0, 2 * lag_per_speed, 0.0, 0.0]])  # r = lag' = lag_per_speed x a
    sheer = np.array([[0.0, 2 * lag_per_speed, 0.0, 0.0, 0.0]])
    MotionThresholds(res, sheer, ("j",)).save(tmp_path / "th.yaml")

    def events(extra):
        mon = ContactMonitor(
            1, 0.5, {"calibration_s": 1.0, "calibration_delay_s": 0.5, **extra}, ("j",)
        )
        rng, out, q_exp, dt = np.random.default_rng(4), [], 0.0, 1 / 30
        for k in range(240):
            t = k * dt
            q_des = 0.8 * min(max(t - 3.0, 0.0), 3.0)
            mon.add_reference(t, np.array([q_des]))
            q_exp = (q_exp + 15 * dt * q_des) / (1 + 15 * dt)  # the monitor's expected motion
            q = q_exp - lag_per_speed * 15 * (q_des - q_exp) + rng.normal(0, 2e-4)
            r = mon.update(t, np.array([q]))
            if r is not None and r.event is not None:
                out.append(r.event)
        return out

    assert len(events({"motion_margin": 0.0})) >= 1
    assert events({"thresholds_file": str(tmp_path / "th.yaml")}) == []
    with pytest.raises(ValueError, match="learnt for joints"):
        ContactMonitor(1, 0.5, {"thresholds_file": str(tmp_path / "th.yaml")}, ("other",))


def test_dominance_rule_ignores_coupled_errors_of_like_size():
    """A contact displaces the joint it blocks or yields; estimation errors of a poorly observed
    direction move two joints alike (q5 +2.9 deg with q7 -2.7 deg, measured)."""
    th = Thresholds(np.array([0.01, 0.01, 0.01]), np.array([0.5, 0.5, 0.5]))
    r, q = np.array([-0.3, 0.0, 0.28]), np.radians([3.0, 0.1, -2.7])
    for dominance, fires in ((0.0, True), (2.0, False)):
        det = ContactDetector(
            th,
            np.full(3, np.radians(0.2)),
            "same_joint",
            opposed=True,
            confirm=2,
            dominance=dominance,
        )
        got = [det.update(k / 30, r, q) for k in range(2)]
        assert (got[1] is not None) == fires
    det = ContactDetector(th, np.full(3, np.radians(0.2)), "same_joint", confirm=2, dominance=2.0)
    q1 = np.radians([3.0, 0.1, -0.5])  # one joint displaced: a contact
    assert [det.update(k / 30, r, q1) for k in range(2)][1]["joints"] == [0]


def test_an_unseen_joints_residual_does_not_hold_a_contact():
    th = Thresholds(np.array([0.1, 0.1]), np.array([1.0, 1.0]))
    det = ContactDetector(th, np.radians([0.2, 0.2]), "same_joint", confirm=1)
    push = np.array([-0.5, 0.0]), np.radians([1.0, 0.0])
    assert det.update(0.0, *push) is not None and det.in_contact
    # joint 1 is free again; joint 2 goes out of view while it moves (its residual grows)
    unseen = np.array([False, True])
    det.update(0.1, np.array([0.0, 0.8]), np.radians([0.0, 3.0]), mute=unseen)
    assert not det.in_contact


def test_a_recalibration_step_is_not_a_contact():
    """The estimator refines its calibration once the arm moves (extrinsics, placements: the
    estimate may step by a degree) and flags the first estimate after it. The arm at rest, its
    estimate stepping 1 deg on q3 and the controller bringing it back at the actuator's
    bandwidth: unflagged that is a contact at once; flagged, the residual and the expected
    motion start afresh there (as after a gap) and nothing fires."""
    from visarm_core.contact import ContactMonitor

    def events(flag: bool) -> list:
        rng = np.random.default_rng(2)
        m = ContactMonitor(7, 0.5, None)
        a, out_events = m.p["actuator_bandwidth"], []
        for k in range(30 * 6):  # 6 s at 30 Hz; thresholds from the rest window first
            t = k / 30
            m.add_reference(t, np.zeros(7))
            q = rng.normal(0, np.radians(0.02), 7)
            if k >= 120:  # t = 4 s
                q[2] += np.radians(1.0) * np.exp(-a * (t - 4.0))
            out = m.update(t, q, None, recalibrated=flag and k == 120)
            if out is not None and out.event is not None:
                out_events.append((t, out.event["joints"]))
        return out_events

    unflagged = events(False)
    assert unflagged and unflagged[0][1] == [3] and abs(unflagged[0][0] - 4.0) < 0.1
    assert events(True) == []
