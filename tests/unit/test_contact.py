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


def _holding_monitor_events(step_at: float, seen_from: float | None, n_steps: int = 400):
    """A hold (reference constant), estimates at 30 Hz with noise; joint 2's estimate steps by
    1 deg at ``step_at``; joint 1 is unobservable until ``seen_from``."""
    from visarm_core.contact import ContactMonitor

    rng = np.random.default_rng(5)
    mon = ContactMonitor(
        2, home_hold_s=0.5, params={"calibration_s": 1.0, "calibration_delay_s": 0.5}
    )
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
    # ... but not when it comes with joint 1 coming into view (the estimate re-converging)
    assert _holding_monitor_events(step_at=5.0, seen_from=5.0) == []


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
    assert len(_dropout_events({"max_gap_s": float("inf"), "reacquire_s": 0.0})) >= 1
    assert _dropout_events({}) == []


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
