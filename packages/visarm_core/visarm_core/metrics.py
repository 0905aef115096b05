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
    out = {"joint_rmse_deg": rmse_deg(q_true, q_ref), "samples": int(len(t)),
           "joint_max_error_deg": np.degrees(np.max(np.abs(q_true - q_ref), axis=0)).round(4).tolist()}
    if model is not None:
        out["ee_final_error_m"] = round(float(np.linalg.norm(model.ee_position(q_true[-1]) -
                                                             model.ee_position(q_ref[-1]))), 6)
    return out


def camera_metrics(stamps_s: list[float], rate_hz: float, duration_s: float, dropouts: list[dict]) -> dict:
    """Frames received and the rate measured in sim time."""
    s = np.asarray(sorted(stamps_s), float)
    expected = int(np.floor(duration_s * rate_hz + 1e-6)) + 1
    dropped = sum(1 for i in range(expected) if any(d["from_s"] <= i / rate_hz < d["to_s"] for d in dropouts))
    return {"frames": int(len(s)), "frames_expected": expected - dropped,
            "rate_hz_measured": round(float((len(s) - 1) / (s[-1] - s[0])), 3) if len(s) > 1 else 0.0}


TRUE_EVENT_KINDS = ("push_start", "brake_blocking", "surface_contact")


def contact_metrics(events: list[dict], detections_s: list[float], window_s: float = 0.5) -> dict:
    """True contact events (sim) vs detections: a detection within ``window_s`` [s] after an
    event detects it (each detection counts once); the others are false positives."""
    ev = sorted(e["t"] for e in events if e.get("kind") in TRUE_EVENT_KINDS)
    det = sorted(detections_s)
    used, lat, detected = set(), [], 0
    for t in ev:
        hit = next((i for i, d in enumerate(det) if i not in used and t - 1e-9 <= d <= t + window_s), None)
        if hit is not None:
            used.add(hit)
            detected += 1
            lat.append(1000 * (det[hit] - t))
    return {"events_s": [round(t, 4) for t in ev], "detections_s": [round(d, 4) for d in det],
            "detected": detected, "missed": len(ev) - detected, "false_positives": len(det) - len(used),
            "latency_ms_median": round(float(np.median(lat)), 1) if lat else None}
