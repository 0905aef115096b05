"""Metrics of a run, read from its bag (ground truth, reference, commands, images)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from visarm_core.bag import read_bag
from visarm_core.metrics import (
    base_metrics,
    camera_metrics,
    constraint_metrics,
    contact_metrics,
    control_metrics,
    rmse_deg,
    tracking_metrics,
)
from visarm_core.model import RobotModel
from visarm_core.robots import get_robot
from visarm_core.scenario import Scenario
from visarm_core.trajectory import make_trajectory
from visarm_ros import topics
from visarm_ros.codecs import decode_diagnostics, decode_event, health, joint_vector
from visarm_ros.convert import from_time, parse_constraint


def receive_ns(m) -> int:
    """The wall time [ns] the recorder received a message: its log time, or (a simulated run's
    bag, log times in sim time) its publish time — the larger of the two either way."""
    return max(m.log_time_ns, m.publish_time_ns)


def metrics_from_bag(bag: Path, scenario: Scenario) -> dict:
    """The ``visarm run --metrics`` JSON of a recorded run."""
    spec = get_robot(scenario.robot)
    cams = {c.name: c for c in scenario.cameras}
    info_topics = {topics.camera_info_topic(c): n for n, c in cams.items()}
    t_gt, q_gt, tau_gt, stamps, events, diag, n_cmd = (
        [],
        [],
        [],
        {n: [] for n in cams},
        [],
        {},
        set(),
    )
    est, frame_log, gt_by_key, detections, statuses, found = {}, {}, {}, [], [], []
    t_base, p_base, t_best, v_best = [], [], [], []
    read = [
        topics.GT_JOINTS,
        *info_topics,
        topics.ESTIMATE,
        topics.GT_BASE,
        topics.BASE_ESTIMATE,
        topics.JOINT_COMMANDS,
        topics.GT_EVENTS,
        topics.CONTACT_EVENTS,
        topics.EXPLORER_CONSTRAINT,
        topics.DIAGNOSTICS,
    ]
    # only these decoded: the images, the tracker's outputs, /tf and the command streams were
    # two thirds of the messages and most of the time (a 10 s run's bag: 1.68 CPU-s in all)
    for m in read_bag(bag, read):
        if m.topic == topics.GT_JOINTS:
            if t_gt and from_time(m.msg.header.stamp) <= t_gt[-1]:
                continue  # re-sent state (lockstep resend): same stamp, same content
            t_gt.append(from_time(m.msg.header.stamp))
            q_gt.append(joint_vector(m.msg, spec.joint_names))
            tau_gt.append(
                joint_vector(m.msg, spec.joint_names, "effort")
                if len(m.msg.effort)
                else np.zeros(spec.n)
            )
            gt_by_key[(m.msg.header.stamp.sec, m.msg.header.stamp.nanosec)] = q_gt[-1]
        elif m.topic in info_topics:
            stamps[info_topics[m.topic]].append(from_time(m.msg.header.stamp))
            key = (m.msg.header.stamp.sec, m.msg.header.stamp.nanosec)
            frame_log.setdefault(key, receive_ns(m))
        elif m.topic == topics.ESTIMATE:
            key = (m.msg.header.stamp.sec, m.msg.header.stamp.nanosec)
            if key not in est:
                est[key] = (joint_vector(m.msg, spec.joint_names), receive_ns(m))
        elif m.topic == topics.GT_BASE:
            t_base.append(from_time(m.msg.header.stamp))
            p_base.append([m.msg.pose.position.x, m.msg.pose.position.y, m.msg.pose.position.z])
        elif m.topic == topics.BASE_ESTIMATE:
            t_best.append(from_time(m.msg.header.stamp))
            p = m.msg.pose.pose.position
            v_best.append([p.x, p.y, p.z])
        elif m.topic == topics.JOINT_COMMANDS:
            n_cmd.add((m.msg.header.stamp.sec, m.msg.header.stamp.nanosec))
        elif m.topic == topics.GT_EVENTS:
            events.append(decode_event(m.msg))
        elif m.topic == topics.CONTACT_EVENTS:
            detections.append(decode_event(m.msg))
        elif m.topic == topics.EXPLORER_CONSTRAINT:
            try:
                space, kind, L, _ = parse_constraint(m.msg)
            except ValueError:
                continue
            # a latched message may reach the recorder again: the same constraint once
            if not found or (found[-1]["space"], found[-1]["L"]) != (space, L.tolist()):
                found.append(
                    {"t": m.log_time_ns * 1e-9, "space": space, "kind": kind, "L": L.tolist()}
                )
        elif m.topic == topics.DIAGNOSTICS:
            for st in decode_diagnostics(m.msg):
                statuses.append(st)
                if st[0] == "sim_hardware":
                    diag = st[3]
    cut = scored_until(scenario)
    stamps = {n: [t for t in v if t <= cut] for n, v in stamps.items()}
    frame_log = {k: v for k, v in frame_log.items() if k[0] + k[1] * 1e-9 <= cut}
    est = {k: v for k, v in est.items() if k[0] + k[1] * 1e-9 <= cut}
    detections = [d for d in detections if float(d.get("t", 0.0)) <= cut]
    kept = [(t, v) for t, v in zip(t_best, v_best) if t <= cut]
    t_best, v_best = [t for t, _ in kept], [v for _, v in kept]
    model = RobotModel(spec)
    traj = make_trajectory(scenario, model)
    t_gt, q_gt = np.asarray(t_gt), np.asarray(q_gt)
    return {
        "scenario": scenario.name,
        "robot": scenario.robot,
        "seed": scenario.seed,
        "duration_s": scenario.duration_s,
        "tracking": tracking_metrics(t_gt, q_gt, traj, model),
        "control": control_metrics(t_gt, q_gt, np.asarray(tau_gt), traj, model),
        "estimation": estimation_metrics(est, frame_log, gt_by_key, scenario.home_hold_s),
        **(
            {"base": base_metrics(t_base, p_base, t_best, v_best, scenario.home_hold_s)}
            if t_best
            else {}
        ),
        "cameras": {
            n: camera_metrics(stamps[n], c.rate_hz, cut - 1e-9, c.dropouts)
            for n, c in cams.items()
        },
        "sim": {
            "ticks": int(len(t_gt)),
            "commands_recorded": len(n_cmd),
            "accepted_commands": int(diag.get("accepted_commands", 0)),
            "rejected_commands": int(diag.get("rejected_commands", 0)),
            "foreign_commands": int(diag.get("foreign_commands", 0)),
            "sim_real_time_factor": float(diag.get("real_time_factor", 0.0)),
        },
        "events": events,
        "contacts": contact_metrics(events, detections),
        "constraints": constraint_metrics(found, events, scenario.environment.surfaces, spec.n),
        "health": health(statuses),
    }


def lost_spans(frame_keys, est_keys, t_start: float = 0.0) -> dict:
    """How long the estimates were lost: frames from ``t_start`` [s] (the end of the home hold,
    when the cameras have calibrated) without an estimate. ``lost_s`` in total, the
    ``longest_gap_s`` and when it began (``longest_gap_from_s``); keys are ``(sec, nanosec)``
    image stamps."""
    ts = sorted(s + ns * 1e-9 for s, ns in frame_keys)
    has = {s + ns * 1e-9 for s, ns in est_keys}
    ts = [t for t in ts if t >= t_start - 1e-9]
    if len(ts) < 2:
        return {"lost_s": 0.0, "longest_gap_s": 0.0, "longest_gap_from_s": None}
    dt = float(np.median(np.diff(ts)))
    lost, run, best, best_from, run_from = 0, 0, 0, None, None
    for t in ts:
        if t in has:
            run = 0
            continue
        lost += 1
        run_from = t if run == 0 else run_from
        run += 1
        if run > best:
            best, best_from = run, run_from
    return {
        "lost_s": round(lost * dt, 3),
        "longest_gap_s": round(best * dt, 3),
        "longest_gap_from_s": None if best_from is None else round(best_from, 3),
    }


def scored_until(scenario) -> float:
    """The last image time [s] a run's metrics count (live and replayed alike). With a modelled
    pipeline latency what an image of the run's last ``pipeline_latency_s`` gives is due only
    after the end, and whether the graph made it before it stopped depends on the machine."""
    return scenario.duration_s - scenario.environment.pipeline_latency_s + 1e-9


def estimation_metrics(est: dict, frame_log: dict, gt: dict, t_start: float = 0.0) -> dict:
    """Estimates vs ground truth at the image stamps; latency image -> estimate (wall, recorder
    clock); how long estimates were lost after ``t_start`` [s] (:func:`lost_spans`).

    ``est``: ``{stamp: (q, log_time_ns or None)}``; ``frame_log``: ``{stamp: log_time_ns or None}``
    of the frames; latency is reported where both log times are known (live runs, not replay).
    """
    keys = sorted(k for k in est if k in gt)
    out = {
        "frames": len(frame_log),
        "frames_with_estimate": len(est),
        **lost_spans(frame_log, est, t_start),
    }
    if keys:
        e = np.array([est[k][0] for k in keys])
        g = np.array([gt[k] for k in keys])
        out["joint_rmse_deg"] = rmse_deg(e, g)
        out["joint_max_error_deg"] = np.degrees(np.max(np.abs(e - g), axis=0)).round(4).tolist()
    else:
        out["joint_rmse_deg"], out["joint_max_error_deg"] = [], []
    lat = [
        (est[k][1] - frame_log[k]) / 1e6
        for k in est
        if frame_log.get(k) is not None and est[k][1] is not None
    ]
    out["latency_ms"] = (
        {
            "p50": round(float(np.percentile(lat, 50)), 2),
            "p95": round(float(np.percentile(lat, 95)), 2),
        }
        if lat
        else {"p50": None, "p95": None}
    )
    return out
