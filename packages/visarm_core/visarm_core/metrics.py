"""Run metrics from recorded data (ground truth is used here, never in the pipeline).

Inputs are plain arrays, so live runs (``visarm run``) and offline replays
compute the same numbers from the same bag.
"""

from __future__ import annotations

import numpy as np


def rmse_deg(a: np.ndarray, b: np.ndarray) -> list[float]:
    """Per-joint RMS difference [deg] of two T x n arrays in [rad]."""
    d = np.asarray(a, float) - np.asarray(b, float)
    return np.degrees(np.sqrt(np.mean(d**2, axis=0))).round(4).tolist() if len(d) else []


def base_metrics(
    t_gt: np.ndarray, p_gt: np.ndarray, t_est: np.ndarray, v_est: np.ndarray, hold_s: float
) -> dict:
    """The estimated base displacement vs the true one.

    Args:
        t_gt, p_gt: times [s] and true base positions [m] (T x 3, world);
        t_est, v_est: stamps [s] and estimated displacements [m] (from the calibrated pose);
        hold_s: the home hold [s] over which the extrinsics were calibrated: the true
            displacement is measured from the mean true position over it.
    Returns ``{"base_rmse_mm", "base_motion_rms_mm", "samples"}`` (the motion's own RMS for scale).
    """
    t_gt, p_gt = np.asarray(t_gt, float), np.asarray(p_gt, float).reshape(-1, 3)
    if not len(t_est) or not len(t_gt):
        return {"base_rmse_mm": None, "base_motion_rms_mm": None, "samples": 0}
    p0 = p_gt[t_gt < hold_s].mean(0) if np.any(t_gt < hold_s) else p_gt[0]
    d_true = np.array([np.interp(t_est, t_gt, p_gt[:, k]) for k in range(3)]).T - p0
    e = np.asarray(v_est, float) - d_true
    return {
        "base_rmse_mm": round(1000 * float(np.sqrt(np.mean(np.sum(e**2, 1)))), 3),
        "base_motion_rms_mm": round(1000 * float(np.sqrt(np.mean(np.sum(d_true**2, 1)))), 3),
        "samples": int(len(t_est)),
    }


def tracking_metrics(t: np.ndarray, q_true: np.ndarray, traj, model=None) -> dict:
    """Real joints vs the reference ``traj`` sampled at the same times.

    Args:
        t: T sample times [s]; q_true: T x n true joint angles [rad].
        traj: a :class:`visarm_core.trajectory.Trajectory`.
        model: optional :class:`visarm_core.model.RobotModel` for the end-effector error [m].
    """
    if len(t) == 0:
        return {"joint_rmse_deg": [], "ee_final_error_m": None, "samples": 0}
    q_ref = np.array([traj.sample(float(x))[0] for x in t])
    out = {
        "joint_rmse_deg": rmse_deg(q_true, q_ref),
        "samples": int(len(t)),
        "joint_max_error_deg": np.degrees(np.max(np.abs(q_true - q_ref), axis=0))
        .round(4)
        .tolist(),
    }
    if model is not None:
        out["ee_final_error_m"] = round(
            float(np.linalg.norm(model.ee_position(q_true[-1]) - model.ee_position(q_ref[-1]))), 6
        )
    return out


def control_metrics(t: np.ndarray, q_true: np.ndarray, tau_true: np.ndarray, traj, model) -> dict:
    """Effort and task accuracy: ``sum_sq_torque`` = sum over the samples of ``|tau|^2`` [N^2 m^2]
    (the applied joint torques), ``task_rms_m`` = RMS end-effector distance to the reference's
    [m]."""
    if len(t) == 0:
        return {"sum_sq_torque": None, "task_rms_m": None, "samples": 0}
    y = np.array([model.ee_position(q) for q in q_true])
    y_ref = np.array([model.ee_position(traj.sample(float(x))[0]) for x in t])
    e = np.linalg.norm(y - y_ref, axis=1)
    tau = np.asarray(tau_true, float)
    return {
        "sum_sq_torque": round(float((tau**2).sum()), 3),
        "task_rms_m": round(float(np.sqrt(np.mean(e**2))), 6),
        "task_max_m": round(float(e.max()), 6),
        "samples": int(len(t)),
    }


def flat_side_metrics(
    y_true: np.ndarray, y_ref: np.ndarray, y_cmd: np.ndarray, point, normal, offset: float = 0.0
) -> dict:
    """A reference cut by a surface vs the ideal path "with a flat side".

    The ideal path is the reference with every point below the surface lifted onto it:
    ``y_ideal = y_ref + n max(0, offset - n (y_ref - point))`` (``offset`` [m]: the end effector's
    height above the surface when touching, e.g. a tip sphere's radius). Returns the RMS and max
    distance of the true path to it [m] and how deep the *commands* ``y_cmd`` [m] reach into the
    surface (the controller pushing into it; 0 when it respects the surface).
    """
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    h_ref = (np.asarray(y_ref) - point) @ n - offset
    ideal = np.asarray(y_ref) + np.maximum(0.0, -h_ref)[:, None] * n
    e = np.linalg.norm(np.asarray(y_true) - ideal, axis=1)
    depth = np.maximum(0.0, -((np.asarray(y_cmd) - point) @ n - offset))
    return {
        "path_rms_m": round(float(np.sqrt(np.mean(e**2))), 6),
        "path_max_m": round(float(e.max()), 6),
        "command_depth_max_m": round(float(depth.max()), 6),
        "command_depth_rms_m": round(float(np.sqrt(np.mean(depth**2))), 6),
        "reference_depth_max_m": round(float(max(0.0, -h_ref.min())), 6),
        "samples": int(len(e)),
    }


def camera_metrics(
    stamps_s: list[float], rate_hz: float, duration_s: float, dropouts: list
) -> dict:
    """Frames received and the rate measured in sim time."""
    s = np.asarray(sorted(stamps_s), float)
    expected = int(np.floor(duration_s * rate_hz + 1e-6)) + 1
    dropped = sum(
        1 for i in range(expected) if any(d.from_s <= i / rate_hz < d.to_s for d in dropouts)
    )
    return {
        "frames": int(len(s)),
        "frames_expected": expected - dropped,
        "rate_hz_measured": round(float((len(s) - 1) / (s[-1] - s[0])), 3) if len(s) > 1 else 0.0,
    }


TRUE_EVENT_KINDS = ("push_start", "brake_blocking", "surface_contact")


def contact_metrics(events: list[dict], detections: list, window_s: float = 0.5) -> dict:
    """True contact events (sim) vs detections.

    ``detections``: the contact detector's events (``{"t", "joints" (1-based), "extends"}``) or
    bare times [s]. A push or surface event is detected by a new contact (not an extension)
    within ``window_s`` [s] after it; a brake event (``brake_blocking`` of joint J) by any
    detection within the window that implicates J (a contact start or its extension). Each
    contact start counts once; starts that detect nothing are false positives.
    """
    dets = sorted(
        (
            {"t": d, "joints": [], "extends": False} if isinstance(d, (int, float)) else d
            for d in detections
        ),
        key=lambda d: d["t"],
    )
    ev = sorted((e for e in events if e.get("kind") in TRUE_EVENT_KINDS), key=lambda e: e["t"])
    used, lat, detected = set(), [], 0
    for e in ev:
        t, joint = e["t"], e.get("joint") if e["kind"] == "brake_blocking" else None
        hit = next(
            (
                i
                for i, d in enumerate(dets)
                if t - 1e-9 <= d["t"] <= t + window_s
                and (
                    joint in d["joints"]
                    if joint is not None
                    else (i not in used and not d.get("extends"))
                )
            ),
            None,
        )
        if hit is not None:
            used.add(hit)
            detected += 1
            lat.append(1000 * (dets[hit]["t"] - t))
    starts = [i for i, d in enumerate(dets) if not d.get("extends")]
    return {
        "events_s": [round(e["t"], 4) for e in ev],
        "detections_s": [round(dets[i]["t"], 4) for i in starts],
        "detected": detected,
        "missed": len(ev) - detected,
        "false_positives": sum(1 for i in starts if i not in used),
        "latency_ms_median": round(float(np.median(lat)), 1) if lat else None,
        "latencies_ms": [round(x, 1) for x in lat],
    }


def true_constraints(space: str, t: float, events: list[dict], surfaces: list, n: int):
    """The simulator's true constraint of ``space`` at ``t`` [s]: ``(kind, L)`` or None.

    Joint space: one row per brake engaged before ``t`` (``brake_engaged`` events), ``+e_j`` for
    a brake that blocks the lower side (the joint may move up: ``L dq >= 0``), ``-e_j`` for the
    upper side, ``e_j`` locked both ways (bilateral). Cartesian: the outward normal of every
    surface touched before ``t`` (``surface_contact``), or of every surface when none was.
    """
    if space == "joint":
        rows, kinds = [], set()
        for e in events:
            if e.get("kind") == "brake_engaged" and e["t"] <= t + 1e-9:
                row = np.zeros(n)
                row[int(e["joint"]) - 1] = -1.0 if e.get("side") == "upper" else 1.0
                rows.append(row)
                kinds.add("bilateral" if e.get("side") == "lock" else "unilateral")
        if not rows:
            return None
        return ("unilateral" if kinds == {"unilateral"} else "bilateral"), np.array(rows)
    touched = sorted(
        {
            int(e["surface"])
            for e in events
            if e.get("kind") == "surface_contact" and e["t"] <= t + 1e-9
        }
    )
    chosen = [surfaces[i] for i in touched] or list(surfaces)
    if not chosen:
        return None
    L = np.array([np.asarray(s.normal, float) / np.linalg.norm(s.normal) for s in chosen])
    return "unilateral", L


def constraint_metrics(found: list[dict], events: list[dict], surfaces: list, n: int) -> list:
    """Each constraint an exploration published (``found``: ``{t, space, kind, L}``) against the
    simulator's truth at that time (:func:`true_constraints`): ``{space, kind, estimated, true,
    true_kind, subspace_error_deg, sign_ok, t_s}`` (error and sign None when there is no truth or
    no estimate; the sign only for unilateral constraints of as many rows as the truth)."""
    from .constraints import sign_ok, subspace_error_deg

    out = []
    for f in found:
        L = np.atleast_2d(np.asarray(f["L"], float))
        truth = true_constraints(f["space"], f["t"], events, surfaces, n)
        err = sign = None
        if truth is not None and L.size:
            err = round(float(subspace_error_deg(truth[1], L)), 3)
            if f["kind"] == "unilateral" == truth[0] and L.shape == truth[1].shape:
                sign = sign_ok(truth[1], L)
        out.append(
            {
                "space": f["space"],
                "kind": f["kind"],
                "estimated": np.round(L, 4).tolist() if L.size else [],
                "true": None if truth is None else np.round(truth[1], 4).tolist(),
                "true_kind": None if truth is None else truth[0],
                "subspace_error_deg": err,
                "sign_ok": sign,
                "t_s": round(float(f["t"]), 3),
            }
        )
    return out
