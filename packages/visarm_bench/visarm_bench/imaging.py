"""``visarm bench imaging`` (``visarm bench estimation --imaging PROFILE``): the estimator on
what real cameras deliver.

Each profile of the experiment (``experiments/imaging.yaml``) is a set of camera keys:
``k1`` (plumb_bob radial distortion, rendered through a calibration file written for the run),
``exposure_s`` and ``readout_s`` (motion blur, rolling shutter), any key of the cameras'
``imaging:`` block (specks, illumination, smoke, JPEG, dropped frames, stamp jitter), and
``link_length_mm`` / ``joint_offset_deg`` (the simulated arm's model error, which the
estimator's bundle adjustment then calibrates, unless ``calibrate_model: false``). The 14
estimation trajectories are rendered once per profile with the bench's two cameras (camera_sim's
:class:`SimCamera`, real PyBullet and OpenCV), pixel noise and a 2 mm marker-model error as the
``noisy`` level; our estimator runs on camera 0 alone and on both, the published baselines on
camera 0, all on the same detections, beside the ideal images.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import yaml

from .estimation import (
    CAMERAS,
    LEVELS,
    METHODS,
    estimate_all,
    perturbed_markers,
    render_and_track,
    scenario_for,
    trajectories,
)
from .report import write_report

CAMERA_KEYS = ("exposure_s", "readout_s")
#: the simulated arm's model error (environment.model_error)
MODEL_KEYS = ("link_length_mm", "joint_offset_deg")
#: a profile key, not a camera's: false keeps the estimator's URDF despite a model error
CALIBRATE_KEY = "calibrate_model"
#: the estimator's arm-model calibration in profiles with a model error (README: 2 deg, 5 mm)
ARM_MODEL_STD = (float(np.radians(2.0)), 0.005)


def write_calibration(path: Path, width: int, height: int, fov_deg: float, k1: float) -> Path:
    """A ROS camera calibration file: the pinhole of ``fov_deg`` (vertical) with radial
    distortion ``k1`` (plumb_bob)."""
    f = float(0.5 * height / np.tan(np.radians(fov_deg) / 2))
    K = [f, 0.0, (width - 1) / 2, 0.0, f, (height - 1) / 2, 0.0, 0.0, 1.0]
    d = {
        "image_width": width,
        "image_height": height,
        "camera_name": path.stem,
        "camera_matrix": {"rows": 3, "cols": 3, "data": K},
        "distortion_model": "plumb_bob",
        "distortion_coefficients": {"rows": 1, "cols": 5, "data": [k1, 0.0, 0.0, 0.0, 0.0]},
        "projection_matrix": {
            "rows": 3,
            "cols": 4,
            "data": K[:3] + [0.0] + K[3:6] + [0.0] + K[6:] + [0.0],
        },
    }
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    return path


def model_error_of(profile: dict) -> dict | None:
    """The scenario's ``environment.model_error`` of a profile (None: the arm is its URDF)."""
    me = {k: profile[k] for k in MODEL_KEYS if k in profile}
    return me or None


def camera_with(cam: dict, profile: dict, folder: Path) -> dict:
    """The bench camera ``cam`` (a scenario camera mapping) as ``profile`` makes it."""
    c = dict(cam)
    imaging = {k: v for k, v in profile.items() if k not in (*MODEL_KEYS, CALIBRATE_KEY)}
    k1 = float(imaging.pop("k1", 0.0))
    for k in CAMERA_KEYS:
        if k in imaging:
            c[k] = imaging.pop(k)
    if k1:
        p = folder / f"{c['name']}_k1_{k1:+.3f}.yaml"
        c["calibration_file"] = str(
            write_calibration(
                p, c.get("width", 640), c.get("height", 480), c.get("fov_deg", 60), k1
            )
        )
    if imaging:
        c["imaging"] = imaging
    return c


def _one_camera(s, data):
    """The scenario and frames of camera 0 alone."""
    frames = [(t, q, views[:1]) for t, q, views in data["frames"]]
    return replace(s, cameras=s.cameras[:1]), {**data, "frames": frames, "K": data["K"][:1]}


def profile_suite(name: str, profile: dict, quick: bool, folder: Path, baselines: bool) -> dict:
    """Every trajectory under one profile: per trajectory and camera count, each method's
    per-joint RMSE; the worst joint over all; CPU per frame."""
    duration = 2.0 if quick else 4.0
    lv = LEVELS["noisy"]
    rows, track_ms, est_ms, t0 = [], [], [], time.monotonic()
    cams = [camera_with(c, profile, folder) for c in CAMERAS]
    for i, tr in enumerate(trajectories(duration, quick)):
        s2 = scenario_for(
            tr, duration, 2, "noisy", cameras=cams, model_error=model_error_of(profile)
        )
        data = render_and_track(s2, seed=100 + i)
        track_ms += data["track_ms"]
        mm = perturbed_markers(s2.markers, lv["marker_error_m"], seed=200 + i)
        s1, d1 = _one_camera(s2, data)
        # an arm that is not its URDF: ours calibrates its model (off by default)
        calibrate = model_error_of(profile) and profile.get(CALIBRATE_KEY, True)
        ms = ARM_MODEL_STD if calibrate else None
        r1 = estimate_all(s1, d1, mm, METHODS if baselines else ("reprojection",), model_std=ms)
        r2 = estimate_all(s2, data, mm, ("reprojection",), model_std=ms)
        est_ms.append(r1["reprojection"]["cpu_ms"]["p50"])
        rows.append({"trajectory": tr["name"], "1cam": r1, "2cam": r2})
        w1 = np.nanmax(r1["reprojection"]["joint_rmse_deg"])
        w2 = np.nanmax(r2["reprojection"]["joint_rmse_deg"])
        print(
            f"[imaging {name}] {i + 1}: {tr['name']:<10} worst joint RMSE 1 cam {w1:.2f} deg, "
            f"2 cam {w2:.2f} deg  ({time.monotonic() - t0:.0f} s)",
            flush=True,
        )
    out = {"profile": profile, "trajectories": rows}
    for key in ("1cam", "2cam"):
        for method in METHODS:
            per = [r[key][method] for r in rows if method in r[key]]
            if not per:
                continue
            rm = np.array([p["joint_rmse_deg"] for p in per], float)
            worst = np.nan_to_num(rm, nan=90.0).max(0)
            frames = sum(p["frames"] for p in per)
            expected = frames + sum(p["missed"] for p in per)
            out.setdefault(key, {})[method] = {
                "worst_joint_rmse_deg": round(float(worst.max()), 3),
                "per_joint_worst_deg": worst.round(3).tolist(),
                "estimated_frac": round(frames / max(expected, 1), 4),
            }
    for key in ("1cam", "2cam"):  # the arm model's calibration against what was injected
        cal = [r[key]["reprojection"].get("model_calibration") for r in rows]
        cal = [c for c in cal if c]
        if cal:
            worst = lambda k: max((c[k] for c in cal if c[k] is not None), default=None)  # noqa: E731
            out[key]["calibration"] = {
                "worst_identified_offset_deg": worst("worst_identified_offset_deg"),
                "worst_identified_length_mm": worst("worst_identified_length_mm"),
                "offsets_identified": sum(sum(c["offset_identified"]) for c in cal),
                "lengths_identified": sum(sum(c["length_identified"]) for c in cal),
                "runs": len(cal),
            }
    out["tracker_ms_p50"] = round(float(np.median(track_ms)), 2) if track_ms else None
    out["estimator_ms_p50"] = round(float(np.median(est_ms)), 2) if est_ms else None
    return out


def run_imaging_bench(
    quick: bool,
    json_path: Path | None,
    md_path: Path | None,
    profiles: dict | None = None,
    sections: list | None = None,
    baselines: bool = True,
) -> dict:
    """The ``ideal`` images and each profile of ``sections`` (default: all of ``profiles``)."""
    profiles = {"ideal": {}, **(profiles or {})}
    wanted = list(sections) if sections else list(profiles)
    unknown = [w for w in wanted if w not in profiles]
    if unknown:
        raise ValueError(f"unknown imaging profile(s) {unknown} (known: {', '.join(profiles)})")
    if "ideal" not in wanted:
        wanted.insert(0, "ideal")
    report = {"date": time.strftime("%Y-%m-%d %H:%M"), "quick": quick, "profiles": {}}
    with tempfile.TemporaryDirectory(prefix="visarm_imaging_") as tmp:
        for name in wanted:
            print(f"imaging profile {name}: {profiles[name] or 'ideal images'}", flush=True)
            sec = profile_suite(name, profiles[name], quick, Path(tmp), baselines)
            report["profiles"][name] = sec
            report[name] = {
                k: {"worst_joint_rmse_deg": sec[k]["reprojection"]["worst_joint_rmse_deg"]}
                for k in ("1cam", "2cam")
            }
            # what is done so far, kept if a long run is stopped
            write_report(report, markdown(report), json_path, md_path, echo=False)
    return write_report(report, markdown(report), json_path, md_path)


def markdown(rep: dict) -> str:
    L = [
        f"# visarm bench imaging ({rep['date']}{', quick' if rep['quick'] else ''})",
        "",
        "Worst joint RMSE [deg] over the trajectories (noisy: 2 px pixel noise, 2 mm marker-model"
        " error); estimated: share of frames with an estimate (ours); CPU p50 per frame [ms].",
        "",
        "| profile | ours 1 cam | ours 2 cam | full 1 cam | chained 1 cam | estimated 1 cam | "
        "tracker | estimator | profile keys |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, sec in rep["profiles"].items():
        one, two = sec["1cam"], sec["2cam"]

        def w(d, m):
            return f"{d[m]['worst_joint_rmse_deg']:.3f}" if m in d else "-"

        keys = ", ".join(f"{k}={v}" for k, v in sec["profile"].items()) or "-"
        L.append(
            f"| {name} | {w(one, 'reprojection')} | {w(two, 'reprojection')} | {w(one, 'full')} | "
            f"{w(one, 'chained')} | {100 * one['reprojection']['estimated_frac']:.1f} % | "
            f"{sec['tracker_ms_p50']} | {sec['estimator_ms_p50']} | {keys} |"
        )
    cal = [
        (n, k, sec[k]["calibration"])
        for n, sec in rep["profiles"].items()
        for k in ("1cam", "2cam")
        if "calibration" in sec.get(k, {})
    ]
    if cal:
        L += [
            "",
            "The arm model's calibration against the injected model error (worst over the runs, "
            "of the parameters the estimator's report called identified):",
            "",
            "| profile | cameras | zero offsets identified | worst offset error [deg] | "
            "origin lengths identified | worst length error [mm] |",
            "|---|---|---|---|---|---|",
        ]
        for n, k, c in cal:
            L.append(
                f"| {n} | {k} | {c['offsets_identified']} of {c['runs']} runs | "
                f"{c['worst_identified_offset_deg']} | {c['lengths_identified']} | "
                f"{c['worst_identified_length_mm']} |"
            )
    return "\n".join(L) + "\n"
