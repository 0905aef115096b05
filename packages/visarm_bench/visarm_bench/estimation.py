"""``visarm bench estimation`` — the published estimation protocol, in process.

Renders each trajectory once per condition (real PyBullet rendering, real
OpenCV tracking), then runs ``full``, ``chained`` and ``reprojection`` side by
side on the same detections. Conditions: ``clean`` (no pixel noise, exact
marker model) and ``noisy`` (pixel noise + 2 mm marker-placement error in the
estimator's model), 1 and 2 cameras. Closed-loop runs (Cartesian regulation
and joint-space tracking on estimates) step the real physics (SimArm) with
the camera, tracker, estimator and kinematic controller in one process, in
lockstep, exactly as the node graph does.
"""

from __future__ import annotations

import json
import platform
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from visarm_core.kinematic_control import KinematicController
from visarm_core.model import RobotModel
from visarm_core.pipeline import (
    IDENTIFIED_LENGTH_M,
    IDENTIFIED_OFFSET_RAD,
    FramePipeline,
    PipelineParams,
    View,
    marker_std_of,
    model_std_of,
)
from visarm_core.robots import deg_to_q, get_robot
from visarm_core.scenario import MarkerConfig, Scenario, as_dict, validate_scenario
from visarm_core.sim_arm import base_motion_pose
from visarm_core.sim_camera import SimCamera
from visarm_core.sim_world import World
from visarm_core.tracking import MarkerTracker
from visarm_core.trajectory import make_trajectory

from .report import write_report
from .vision_loop import CALIB_FRAMES, OURS_KW, REFINE_FRAMES, RENDERER, VisionLoop

HOME = [0, 20, 0, -60, 0, 50, 0]
CAMERAS = [
    {"name": "cam0", "position": [1.0, 1.5, 1.1], "look_at": [0.25, 0.0, 0.6]},
    {"name": "cam1", "position": [0.0, 1.5, 1.4], "look_at": [0.25, 0.0, 0.6]},
]
LEVELS = {
    "clean": {"pixel_noise_std": 0.0, "marker_error_m": 0.0},
    "noisy": {"pixel_noise_std": 2.0, "marker_error_m": 0.002},
}
METHODS = ("full", "chained", "reprojection")
BASELINE_KW = {"maxiter": 100, "rhobeg": 0.01}


def trajectories(duration: float, quick: bool, n: int = 7) -> list[dict]:
    """The 14 published-style trajectories (for a 7-joint arm): n moving one joint, 7 moving
    several."""
    out = []
    for j in range(n):
        amp = [0.0] * n
        amp[j] = 25.0 if j == n - 1 else 20.0
        out.append({"name": f"q{j + 1}", "amplitude_deg": amp, "period_s": duration})
    rng = np.random.default_rng(2024)
    for k in range(7):
        joints = rng.choice(n, size=int(rng.integers(2, min(5, n))), replace=False)
        amp = [0.0] * n
        for j in joints:
            amp[int(j)] = float(rng.uniform(8, 20))
        name = "multi" + "".join(str(int(j) + 1) for j in sorted(joints))
        while name in {t["name"] for t in out}:  # results are keyed by name: two draws alike
            name += "b"
        out.append(
            {
                "name": name,
                "amplitude_deg": amp,
                "period_s": duration,
            }
        )
    return [out[0], out[6], out[9]] if quick else out


def scenario_for(
    tr: dict,
    duration: float,
    ncams: int,
    level: str,
    base_motion: dict | None = None,
    cameras: list[dict] | None = None,
    robot: str = "iiwa",
    home=None,
    markers: list[dict] | None = None,
    model_error: dict | None = None,
) -> Scenario:
    cams = [
        dict(c, rate_hz=30, pixel_noise_std=LEVELS[level]["pixel_noise_std"])
        for c in (cameras if cameras is not None else CAMERAS[:ncams])
    ]
    hold = CALIB_FRAMES / 30 + 1e-3
    return validate_scenario(
        {
            "name": f"bench_{tr['name']}",
            "robot": robot,
            "duration_s": duration + hold,
            "seed": 1,
            "home_deg": HOME if home is None else home,
            "cameras": cams,
            "home_hold_s": hold,
            "trajectory": {
                "type": "sinusoid",
                "amplitude_deg": tr["amplitude_deg"],
                "period_s": tr["period_s"],
            },
            "environment": {"base_motion": base_motion, "model_error": model_error},
            **({"markers": markers} if markers is not None else {}),
        }
    )


def perturbed_markers(markers: list[MarkerConfig], err_m: float, seed: int) -> list:
    """The estimator's (imperfect) marker model: each marker moved ``err_m`` in a random
    direction."""
    rng = np.random.default_rng(seed)
    out = []
    for m in markers:
        d = rng.normal(size=3)
        out.append(replace(m, xyz=(np.asarray(m.xyz) + err_m * d / np.linalg.norm(d)).tolist()))
    return out


def frame_times(s: Scenario) -> np.ndarray:
    """The bench's frame times [s] of a scenario: 30 Hz from 0 to its duration."""
    return np.arange(int(np.floor(s.duration_s * 30 + 1e-6)) + 1) / 30


def render_and_track(s: Scenario, seed: int) -> dict:
    """Frames of a scenario: true q, and per camera the tracker's corners and poses. Each camera
    is camera_sim's (:class:`SimCamera`: lens, pixel noise seeded by ``seed``, imaging defects,
    blur and rolling shutter from the trajectory's past); a frame it loses has no detections."""
    world = World(s, markers=True, renderer=RENDERER)
    traj = make_trajectory(s)
    bm = s.environment.base_motion
    cams = [SimCamera(c, i, seed, world.renderer_name) for i, c in enumerate(s.cameras)]
    sizes = {m.id: m.size_m for m in s.markers}
    trackers = [MarkerTracker(s.marker_dictionary, sizes, None, lens=c.lens) for c in cams]

    def pose_at(t):
        return traj.sample(t)[0], (base_motion_pose(bm, t) if bm is not None else None)

    frames, track_ms = [], []
    for t in frame_times(s):
        q = traj.sample(t)[0]
        views = []
        for cam, tr in zip(cams, trackers):
            if not cam.takes(t):
                views.append(({}, {}, {}))
                continue
            img = cam.image(world, t, pose_at)  # the camera poses the world
            t0 = time.perf_counter()
            det = tr.detect(img)
            track_ms.append(1000 * (time.perf_counter() - t0))
            views.append(
                (
                    {i: d.corners for i, d in det.items()},
                    {i: d.T_cam_marker for i, d in det.items() if not d.ambiguous},
                    {i: (d.T_cam_marker, d.T_alt) for i, d in det.items() if d.ambiguous},
                )
            )
        frames.append((t, q, views))
    renderer, truth = world.renderer_name, world.model_error
    world.close()
    Ks = [tr.K for tr in trackers]
    return {
        "frames": frames,
        "K": Ks,
        "track_ms": track_ms,
        "renderer": renderer,
        "model_error": truth,  # what the simulated arm's URDF injected (None: the nominal one)
    }


def estimate_all(
    s: Scenario,
    data: dict,
    markers_model: list,
    methods,
    estimate_base: bool = False,
    model_std: tuple[float, float] | None = model_std_of(PipelineParams()),
) -> dict:
    """Every method on the same detections, through the same FramePipeline as the live node
    (ours with the node's defaults; ``model_std``: the arm model's calibration priors)."""
    out = {}
    bm = s.environment.base_motion
    for name in methods:
        ours = name == "reprojection"
        pipe = FramePipeline(
            s,
            name,
            markers=markers_model,
            calibration_frames=CALIB_FRAMES,
            refine_frames=REFINE_FRAMES if ours else 0,
            marker_std=marker_std_of(PipelineParams()) if ours else None,
            model_std=model_std if ours else None,
            estimate_base=estimate_base and ours,
            **(OURS_KW if ours else BASELINE_KW),
        )
        errs, ms, missed, base_errs = [], [], 0, []
        if (
            bm is not None
        ):  # the true displacement is measured from the mean pose over the calibration views
            p0 = np.mean(
                [base_motion_pose(bm, t)[:3, 3] for t, _, _ in data["frames"][:CALIB_FRAMES]], 0
            )
        for t, q_true, views in data["frames"]:
            vs = {cfg.name: View(data["K"][c], *views[c]) for c, cfg in enumerate(s.cameras)}
            calibrating = not pipe.calibrated
            t0 = time.perf_counter()
            e = pipe.add_frame(t, vs)
            if calibrating:
                continue
            if e is None:
                missed += 1
                continue
            ms.append(1000 * (time.perf_counter() - t0))
            errs.append(e.q - q_true)
            if e.base is not None:
                base_errs.append(e.base[:3] - (base_motion_pose(bm, t)[:3, 3] - p0))
        errs = np.array(errs)
        if not len(errs):
            out[name] = {
                "joint_rmse_deg": [float("nan")] * pipe.spec.n,
                "frames": 0,
                "missed": missed,
                "cpu_ms": {"p50": float("nan"), "p95": float("nan")},
            }
            continue
        out[name] = {
            "joint_rmse_deg": np.degrees(np.sqrt(np.mean(errs**2, axis=0))).round(3).tolist(),
            "frames": len(errs),
            "missed": missed,
            "cpu_ms": {
                "p50": round(float(np.median(ms)), 2),
                "p95": round(float(np.percentile(ms, 95)), 2),
            },
        }
        if base_errs:
            out[name]["base_rmse_mm"] = round(
                1000 * float(np.sqrt(np.mean(np.sum(np.square(base_errs), 1)))), 3
            )
        if ours and pipe.model_fit is not None and data.get("model_error") is not None:
            out[name]["model_calibration"] = calibration_errors(
                pipe.model_fit, data["model_error"]
            )
    return out


def calibration_errors(fit, truth) -> dict:
    """How far the estimator's arm-model calibration (a ModelFit) is from what the simulated
    arm injected (a ModelError), per joint, and which parameters its report calls identified."""
    ok_o, ok_l = fit.identified(IDENTIFIED_OFFSET_RAD, IDENTIFIED_LENGTH_M)
    d_o = np.degrees(np.abs(fit.offsets - truth.offsets))
    d_l = 1000 * np.abs(fit.lengths - truth.lengths)
    return {
        "offset_error_deg": d_o.round(3).tolist(),
        "length_error_mm": d_l.round(3).tolist(),
        "offset_std_deg": np.degrees(fit.offset_std).round(3).tolist(),
        "length_std_mm": (1000 * fit.length_std).round(3).tolist(),
        "offset_identified": ok_o.tolist(),
        "length_identified": ok_l.tolist(),
        "worst_identified_offset_deg": round(float(d_o[ok_o].max()), 3) if ok_o.any() else None,
        "worst_identified_length_mm": round(float(d_l[ok_l].max()), 3) if ok_l.any() else None,
    }


def placement_suite(
    robot: str, n_place: int, quick: bool, ncams: int = 1, seed: int = 7000
) -> dict:
    """Seeded random camera placements on a shell 1.4-2.5 m from the base (looking at the arm),
    every trajectory, the robot's default layout, noisy: per placement the share of frames with an
    estimate and the worst joint RMSE over the trajectories."""
    from visarm_core.layout import shell_cameras

    spec = get_robot(robot)
    model = RobotModel(spec)
    duration = 2.0 if quick else 4.0
    trajs = trajectories(duration, quick, spec.n)
    home = list(spec.home_deg)
    q_home = deg_to_q(spec, home)
    lv = LEVELS["noisy"]
    rows = []
    t0 = time.monotonic()
    for i in range(n_place):
        cams = [as_dict(c) for c in shell_cameras(model, q_home, ncams, seed + i)]
        worst, frames, est = np.zeros(spec.n), 0, 0
        per_traj = []
        for k, tr in enumerate(trajs):
            s = scenario_for(tr, duration, ncams, "noisy", cameras=cams, robot=robot, home=home)
            data = render_and_track(s, seed=100 + k)
            mm = perturbed_markers(s.markers, lv["marker_error_m"], seed=200 + k)
            r = estimate_all(s, data, mm, ("reprojection",))["reprojection"]
            nf = len(data["frames"]) - CALIB_FRAMES
            frames += nf
            est += r["frames"]
            rm = np.nan_to_num(np.asarray(r["joint_rmse_deg"], float), nan=90.0)
            worst = np.maximum(worst, rm)
            per_traj.append(
                {
                    "trajectory": tr["name"],
                    "joint_rmse_deg": r["joint_rmse_deg"],
                    "frames": r["frames"],
                    "frames_expected": nf,
                    "predicted_sigma_deg": predicted_sigma_deg(s, data),
                    "moving": [bool(a) for a in tr["amplitude_deg"]],
                }
            )
        row = {
            "placement": i,
            "seed": seed + i,
            "cameras": cams,
            "estimated_frac": round(est / max(frames, 1), 4),
            "worst_joint_rmse_deg": worst.round(3).tolist(),
            "worst_deg": round(float(worst.max()), 3),
            "trajectories": per_traj,
        }
        rows.append(row)
        print(
            f"[placements {robot} {ncams} cam] {i + 1}/{n_place}: estimates on "
            f"{100 * row['estimated_frac']:.1f} % "
            f"of frames, worst joint RMSE {row['worst_deg']:.2f} deg "
            f"(q{int(np.argmax(worst)) + 1})"
            f"  ({time.monotonic() - t0:.0f} s)",
            flush=True,
        )
    w = np.array([r["worst_deg"] for r in rows])
    f = np.array([r["estimated_frac"] for r in rows])
    return {
        "robot": robot,
        "cameras": ncams,
        "placements": rows,
        "markers": len(get_markers(robot)),
        # what was measured (for `visarm bench advisor`)
        "layout": [as_dict(m) for m in get_markers(robot)],
        "summary": {
            "estimated_frac_min": round(float(f.min()), 4),
            "share_estimated_95": round(float(np.mean(f >= 0.95)), 3),
            "share_worst_le_1deg": round(float(np.mean(w <= 1.0)), 3),
            "share_worst_le_0_5deg": round(float(np.mean(w <= 0.5)), 3),
            "share_worst_le_2deg": round(float(np.mean(w <= 2.0)), 3),
            "worst_deg_median": round(float(np.median(w)), 3),
            "worst_deg_p90": round(float(np.percentile(w, 90)), 3),
            "worst_deg_max": round(float(w.max()), 3),
        },
        "prediction": prediction_ratios(rows),
    }


def predicted_sigma_deg(s: Scenario, data: dict) -> list[float]:
    """The advisor's predicted per-joint 1-sigma [deg] of a run (all its cameras together) over the
    poses of its frames after the calibration views (every 4th)."""
    from visarm_core.layout import predict_layout

    q = np.array([f[1] for f in data["frames"]])
    acc = np.gradient(
        np.gradient(q, 1 / 30, axis=0), 1 / 30, axis=0
    )  # the true motion's accelerations
    ts = np.arange(len(q))[CALIB_FRAMES::4] / 30
    _, table = predict_layout(
        s, poses=q[CALIB_FRAMES::4], accels=acc[CALIB_FRAMES::4], pose_times=ts
    )
    return np.degrees(table.predict_together(range(len(s.markers)))).round(4).tolist()


def prediction_ratios(rows: list[dict]) -> dict:
    """Measured RMSE over predicted sigma, per (placement, trajectory, joint): all joints, and the
    joints the trajectory moves."""
    allr, mov = [], []
    for r in rows:
        for t in r["trajectories"]:
            if "predicted_sigma_deg" not in t:
                continue
            for m, p, mv in zip(t["joint_rmse_deg"], t["predicted_sigma_deg"], t["moving"]):
                if m == m and p > 0:
                    allr.append(m / p)
                    if mv:
                        mov.append(m / p)

    def stats(x):
        x = np.asarray(x)
        if not len(x):
            return {}
        return {
            "n": int(len(x)),
            "within_2x": round(float(np.mean((x >= 0.5) & (x <= 2.0))), 3),
            "p5": round(float(np.percentile(x, 5)), 3),
            "median": round(float(np.median(x)), 3),
            "p95": round(float(np.percentile(x, 95)), 3),
            "min": round(float(x.min()), 3),
            "max": round(float(x.max()), 3),
        }

    return {"all_joints": stats(allr), "moving_joints": stats(mov)}


def repredict_placements(quick: bool, json_path, md_path, results=()) -> dict:
    """``visarm bench advisor``: the advisor's predictions of placement runs computed again (the
    current advisor model) against their measured RMSE, without rendering again: each run's
    poses follow from its scenario (the reference is what the simulated arm moved)."""
    from .report import RESULTS

    sections = []
    for name in results:
        path = Path(name) if Path(name).is_absolute() else RESULTS / name
        if not path.exists():
            raise ValueError(f"{path}: no such placement results (run visarm bench placements)")
        rep = json.loads(path.read_text())
        for sec in rep["sections"]:
            if "layout" not in sec:
                raise ValueError(
                    f"{path}: the placement run does not record its layout (re-run it)"
                )
            spec = get_robot(sec["robot"])
            duration = 2.0 if rep.get("quick") else 4.0
            trajs = {t["name"]: t for t in trajectories(duration, bool(rep.get("quick")), spec.n)}
            for r in sec["placements"]:
                for t in r["trajectories"]:
                    s = scenario_for(
                        trajs[t["trajectory"]],
                        duration,
                        len(r["cameras"]),
                        "noisy",
                        cameras=r["cameras"],
                        robot=sec["robot"],
                        home=list(spec.home_deg),
                        markers=sec["layout"],
                    )
                    t["moving"] = [bool(a) for a in trajs[t["trajectory"]]["amplitude_deg"]]
                    traj = make_trajectory(s)
                    frames = [(t, traj.sample(t)[0], None) for t in frame_times(s)]
                    t["predicted_sigma_deg"] = predicted_sigma_deg(s, {"frames": frames})
            sec["prediction"] = prediction_ratios(sec["placements"])
            sec["source"] = path.name
            print(
                f"[advisor] {path.name} {sec['robot']} {sec['cameras']} cam: within 2x "
                f"{100 * sec['prediction']['all_joints'].get('within_2x', 0):.0f} % (all joints)",
                flush=True,
            )
            sections.append(sec)
    L = [
        f"# visarm bench advisor ({time.strftime('%Y-%m-%d %H:%M')})",
        "",
        "The advisor's predicted per-joint 1-sigma (the current model) against the RMSE measured "
        "by placement runs (target: within a factor 2 on every joint).",
        "",
        "| results | robot | cameras | joints | n | within 2x | p5 | median | p95 | min | max |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for sec in sections:
        for key, st in sec["prediction"].items():
            if st:
                L.append(
                    f"| {sec['source']} | {sec['robot']} | {sec['cameras']} | "
                    f"{key.replace('_', ' ')} | {st['n']} | {100 * st['within_2x']:.0f} % | "
                    f"{st['p5']} | {st['median']} | {st['p95']} | {st['min']} | {st['max']} |"
                )
    report = {
        "date": time.strftime("%Y-%m-%d %H:%M"),
        "quick": quick,
        "sections": [
            {k: sec[k] for k in ("source", "robot", "cameras", "prediction", "placements")}
            for sec in sections
        ],
    }
    return write_report(report, "\n".join(L) + "\n", json_path, md_path)


def get_markers(robot: str) -> list[MarkerConfig]:
    """The robot's default layout."""
    return validate_scenario({"name": "m", "robot": robot, "duration_s": 1.0}).markers


def placement_markdown(sections: list[dict]) -> str:
    L = [
        "## Camera placements (noisy, seeded random poses on a shell 1.4-2.5 m from the base)",
        "",
        "Each placement: every trajectory from that camera (or pair), the robot's default "
        "layout; worst joint "
        "RMSE = the largest per-joint RMSE over the trajectories; estimated = frames with an "
        "estimate after "
        "the calibration views.",
        "",
        "| robot | cameras | placements | plates | estimated >= 95 % | worst <= 0.5 deg | worst "
        "<= 1 deg | "
        "worst <= 2 deg | worst deg: median / p90 / max | least estimated |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for sec in sections:
        m = sec["summary"]
        L.append(
            f"| {sec['robot']} | {sec['cameras']} | {len(sec['placements'])} | "
            f"{sec['markers']} | "
            f"{100 * m['share_estimated_95']:.0f} % | "
            f"{100 * m['share_worst_le_0_5deg']:.0f} % | "
            f"{100 * m['share_worst_le_1deg']:.0f} % | {100 * m['share_worst_le_2deg']:.0f} "
            "% | "
            f"{m['worst_deg_median']} / {m['worst_deg_p90']} / {m['worst_deg_max']} | "
            f"{100 * m['estimated_frac_min']:.1f} % |"
        )
    L += [
        "",
        "Targets: 1 camera: estimates on >= 95 % of frames in every placement, worst joint "
        "<= 1.0 deg in "
        ">= 90 % of placements and <= 2.0 deg in all; 2 cameras: <= 0.5 deg in >= 90 %.",
        "",
        "Advisor (`visarm markers`) prediction vs measurement: measured RMSE / predicted "
        "1-sigma per placement, "
        "trajectory and joint (target: within a factor 2).",
        "",
        "| robot | cameras | joints | n | within 2x | p5 | median | p95 | min | max |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for sec in sections:
        for key, st in sec.get("prediction", {}).items():
            if st:
                L.append(
                    f"| {sec['robot']} | {sec['cameras']} | {key.replace('_', ' ')} | "
                    f"{st['n']} | "
                    f"{100 * st['within_2x']:.0f} % | {st['p5']} | {st['median']} | "
                    f"{st['p95']} | {st['min']} | "
                    f"{st['max']} |"
                )
    L.append("")
    for sec in sections:
        L += [
            f"### {sec['robot']}, {sec['cameras']} camera(s): per placement",
            "",
            "| placement | camera position(s) [m] | estimated | worst joint RMSE per joint "
            "[deg] |",
            "|---|---|---|---|",
        ]
        for r in sec["placements"]:
            pos = "; ".join(str(c["position"]) for c in r["cameras"])
            L.append(
                f"| {r['placement']} | {pos} | {100 * r['estimated_frac']:.1f} % | "
                + " ".join(f"{x:.2f}" for x in r["worst_joint_rmse_deg"])
                + " |"
            )
        L.append("")
    return "\n".join(L)


def run_placement_bench(
    quick: bool,
    json_path,
    md_path,
    robots=("iiwa", "panda"),
    placements: int = 20,
    cameras=(1, 2),
    seed: int = 7000,
) -> dict:
    """``visarm bench placements``: :func:`placement_suite` per robot and camera count
    (``placements`` seeded random poses each; placement i is drawn from seed ``seed + i``, so
    one placement can be re-run alone)."""
    if int(placements) < 1:
        raise ValueError(f"placements must be >= 1, got {placements}")
    sections = [
        placement_suite(r, int(placements), quick, int(nc), seed) for r in robots for nc in cameras
    ]
    report = {"date": time.strftime("%Y-%m-%d %H:%M"), "quick": quick, "sections": sections}
    return write_report(
        report,
        f"# visarm bench placements ({report['date']})\n\n" + placement_markdown(sections),
        json_path,
        md_path,
    )


#: the shaking platform of the base-motion runs (as config/scenarios/base_shake.yaml)
BASE_SHAKE = {"amplitude_m": [0.005, 0.005, 0.0], "frequency_hz": 2.0}


def base_motion_suite(quick: bool) -> list[dict]:
    """Noisy level on a shaking base: the fixed-base model vs the base estimated, on the same
    images."""
    duration = 2.0 if quick else 4.0
    trajs = trajectories(duration, quick)
    trajs = trajs[:1] if quick else [trajs[0], trajs[3], trajs[10]]
    out = []
    for ncam in (1, 2):
        for i, tr in enumerate(trajs):
            s = scenario_for(tr, duration, ncam, "noisy", BASE_SHAKE)
            data = render_and_track(s, seed=300 + i)
            model_markers = perturbed_markers(
                s.markers, LEVELS["noisy"]["marker_error_m"], seed=400 + i
            )
            row = {"trajectory": tr["name"], "cameras": ncam}
            for key, eb in (("fixed_base", False), ("base_estimated", True)):
                row[key] = estimate_all(
                    s, data, model_markers, ("reprojection",), estimate_base=eb
                )["reprojection"]
            out.append(row)
            print(
                f"[base motion] {ncam} cam {tr['name']:<10} worst joint RMSE fixed base "
                f"{max(row['fixed_base']['joint_rmse_deg']):.2f} deg, base estimated "
                f"{max(row['base_estimated']['joint_rmse_deg']):.2f} deg "
                f"(base {row['base_estimated']['base_rmse_mm']:.2f} mm)",
                flush=True,
            )
    return out


def closed_loop(s: Scenario, seed: int, goal=None) -> dict:
    """Physics + camera + tracker + estimator + kinematic controller, in lockstep, in one
    process."""
    loop = VisionLoop(s, seed)
    model = RobotModel(loop.arm.spec)
    traj = make_trajectory(s, model)
    ctl = KinematicController(model, traj, s.controller, np.radians(s.home_deg))
    q_true_log, q_ref_log = [], []
    for _ in range(int(round(s.duration_s / loop.dt)) + 1):
        t = loop.t
        e = loop.sense()
        if e is not None:
            ctl.set_estimate(t, e.q, e.qd)
        q_true_log.append(loop.q_true)
        q_ref_log.append(traj.sample(t)[0])
        loop.act(ctl.command(t)[0])
    q_true_log, q_ref_log = np.array(q_true_log), np.array(q_ref_log)
    out = {
        "joint_rmse_deg": np.degrees(np.sqrt(np.mean((q_true_log - q_ref_log) ** 2, axis=0)))
        .round(3)
        .tolist()
    }
    if goal is not None:
        ee = model.ee_position(loop.q_true)
        out["final_error_mm"] = round(float(1000 * np.linalg.norm(ee - goal)), 2)
        out["final_error_axis_mm"] = (1000 * (ee - goal)).round(2).tolist()
    loop.close()
    return out


def closed_loop_suite(quick: bool) -> dict:
    model = RobotModel(get_robot("iiwa"))
    q_home = np.radians(HOME)
    p_home = model.ee_position(q_home)
    offsets = [
        [0.08, 0.0, 0.0],
        [0.0, 0.1, 0.0],
        [0.0, -0.1, -0.05],
        [-0.06, 0.06, 0.05],
        [0.05, -0.05, -0.08],
    ]
    offsets = offsets[:2] if quick else offsets
    hold = CALIB_FRAMES / 30 + 0.05
    res = {"cartesian_regulation": [], "joint_tracking": []}
    cam = [dict(CAMERAS[0], rate_hz=30, pixel_noise_std=2.0)]
    for off in offsets:
        goal = p_home + np.array(off)
        q_goal = model.ik_position(goal, q_home)
        s = validate_scenario(
            {
                "name": "bench_goal",
                "robot": "iiwa",
                "duration_s": 5.0,
                "home_deg": HOME,
                "cameras": cam,
                "home_hold_s": hold,
                "seed": 3,
                "trajectory": {
                    "type": "waypoints",
                    "times_s": [0.0, 2.0],
                    "joints_deg": [HOME, np.degrees(q_goal).tolist()],
                },
                "controller": {"mode": "kinematic", "space": "cartesian", "kp": 4.0, "kd": 0.0},
            }
        )
        r = closed_loop(s, 3, goal)
        r["goal_offset_m"] = off
        res["cartesian_regulation"].append(r)
        print(f"  cartesian goal {off}: final error {r['final_error_mm']} mm", flush=True)
    for amp in ([15, 10, 0, 10, 0, 0, 0], [0, 0, 15, 0, 15, 0, 20], [10, 8, 8, 8, 8, 8, 8])[
        : 1 if quick else 3
    ]:
        s = validate_scenario(
            {
                "name": "bench_joint",
                "robot": "iiwa",
                "duration_s": 8.0,
                "home_deg": HOME,
                "cameras": cam,
                "home_hold_s": hold,
                "seed": 4,
                "trajectory": {"type": "sinusoid", "amplitude_deg": amp, "period_s": 6.0},
                "controller": {"mode": "kinematic", "space": "joint", "kp": 4.0},
            }
        )
        r = closed_loop(s, 4)
        r["amplitude_deg"] = amp
        res["joint_tracking"].append(r)
        print(f"  joint trajectory {amp}: RMSE vs reference {r['joint_rmse_deg']} deg", flush=True)
    return res


def summarize(results: list[dict]) -> dict:
    """Per condition and method: mean and max (over trajectories) joint RMSE, CPU."""
    out = {}
    for r in results:
        for name, m in r["methods"].items():
            key = (r["level"], r["cameras"], name)
            out.setdefault(key, []).append(m)
    summ = {}
    for (level, ncam, name), ms in out.items():
        rm = np.array([m["joint_rmse_deg"] for m in ms])
        summ.setdefault(f"{level}/{ncam}cam", {})[name] = {
            "mean_joint_rmse_deg": rm.mean(0).round(3).tolist(),
            "max_joint_rmse_deg": rm.max(0).round(3).tolist(),
            "cpu_ms_p50": round(float(np.median([m["cpu_ms"]["p50"] for m in ms])), 2),
            "cpu_ms_p95": round(float(np.max([m["cpu_ms"]["p95"] for m in ms])), 2),
            "trajectories": len(ms),
        }
    return summ


def markdown(report: dict) -> str:
    L = [
        f"# visarm bench estimation ({report['date']})",
        "",
        f"Machine: {report['machine']}. Trajectories: {report['n_trajectories']} x "
        f"{report['duration_s']} s at "
        f"30 Hz, 640x480 ({report.get('renderer', 'tiny')} renderer, corners from line fits to "
        "the marker edges), "
        f"the default marker layout ({report.get('markers', 'six 8 cm markers, links 2-7')}), "
        "one camera at ~1.7 m (+ a second one above-left). Noisy = pixel noise sigma 2 + 2 mm "
        "marker-placement "
        "error in the estimator's model. Per-joint RMSE [deg], mean over trajectories (max in "
        "brackets). "
        "Baselines (full, chained: COBYLA on the tracker's IPPE marker poses, ambiguous flips "
        "resolved against "
        "the model) are run on exactly the same detections. CPU p95 of reprojection includes "
        "the one frame "
        "that bundle-adjusts the extrinsics.",
        "",
    ]
    for cond, methods in report["summary"].items():
        L += [
            f"## {cond}",
            "",
            "| method | " + " | ".join(f"q{j}" for j in range(1, 8)) + " | CPU p50 / p95 [ms] |",
            "|---|" + "---|" * 8,
        ]
        for name, m in methods.items():
            L.append(
                f"| {name} | "
                + " | ".join(
                    f"{a:.2f} ({b:.2f})"
                    for a, b in zip(m["mean_joint_rmse_deg"], m["max_joint_rmse_deg"])
                )
                + f" | {m['cpu_ms_p50']} / {m['cpu_ms_p95']} |"
            )
        if "reprojection" in methods and ("full" in methods or "chained" in methods):
            best = np.minimum.reduce(
                [
                    np.array(methods[b]["mean_joint_rmse_deg"])
                    for b in ("full", "chained")
                    if b in methods
                ]
            )
            ratio = np.array(methods["reprojection"]["mean_joint_rmse_deg"]) / np.maximum(
                best, 1e-9
            )
            L.append("| ours / best baseline | " + " | ".join(f"{x:.2f}" for x in ratio) + " | |")
        L.append("")
    bm = report.get("base_motion")
    if bm:
        L += [
            "## Shaking base (noisy; 5 mm at 2 Hz in x and y, as `base_shake`)",
            "",
            "Same images for both: the estimator with a fixed base vs with the base "
            "translation in its "
            "state (`estimate_base`; `auto` turns it on with two or more cameras only). "
            "Per-joint RMSE [deg].",
            "",
            "| trajectory | cameras | fixed base | base estimated | base error [mm] |",
            "|---|---|---|---|---|",
        ]
        for r in bm:
            L.append(
                f"| {r['trajectory']} | {r['cameras']} | "
                + " ".join(f"{x:.2f}" for x in r["fixed_base"]["joint_rmse_deg"])
                + " | "
                + " ".join(f"{x:.2f}" for x in r["base_estimated"]["joint_rmse_deg"])
                + f" | {r['base_estimated']['base_rmse_mm']:.2f} |"
            )
        L.append("")
    t = report["tracker_cpu_ms"]
    L += [f"Tracker CPU per frame: p50 {t['p50']} ms, p95 {t['p95']} ms (one camera image).", ""]
    cl = report.get("closed_loop")
    if cl:
        L += [
            "## Closed loop on estimates (1 camera, noisy)",
            "",
            "| Cartesian goal offset [m] | final error [mm] | per axis [mm] |",
            "|---|---|---|",
        ]
        for r in cl["cartesian_regulation"]:
            L.append(
                f"| {r['goal_offset_m']} | {r['final_error_mm']} | {r['final_error_axis_mm']} |"
            )
        L += [
            "",
            "| joint trajectory amplitudes [deg] | joint RMSE vs reference [deg] |",
            "|---|---|",
        ]
        for r in cl["joint_tracking"]:
            L.append(
                f"| {r['amplitude_deg']} | {' '.join(f'{x:.2f}' for x in r['joint_rmse_deg'])} |"
            )
    L += [
        "",
        "Targets (noisy, 1 camera): reprojection <= 1.0 deg on every joint of every "
        "trajectory; 2 cameras "
        "<= 0.5 deg; tracker + estimator <= 10 ms p50; Cartesian regulation within 3 mm.",
        "",
    ]
    return "\n".join(L)


def run_estimation_bench(
    quick: bool, json_path: Path | None, md_path: Path | None, methods=METHODS, closed: bool = True
) -> dict:
    duration = 2.0 if quick else 4.0
    trajs = trajectories(duration, quick)
    results, track_ms, renderers = [], [], set()
    t_start = time.monotonic()
    total = len(trajs) * len(LEVELS) * 2
    done = 0
    for level, lv in LEVELS.items():
        for ncam in (1, 2):
            for i, tr in enumerate(trajs):
                s = scenario_for(tr, duration, ncam, level)
                data = render_and_track(s, seed=100 + i)
                track_ms += data["track_ms"]
                renderers.add(data["renderer"])
                model_markers = perturbed_markers(s.markers, lv["marker_error_m"], seed=200 + i)
                ms = methods if (ncam == 1 or not quick) else ("reprojection",)
                res = estimate_all(s, data, model_markers, ms)
                results.append(
                    {"trajectory": tr["name"], "level": level, "cameras": ncam, "methods": res}
                )
                done += 1
                worst = (
                    max(res["reprojection"]["joint_rmse_deg"])
                    if "reprojection" in res
                    else float("nan")
                )
                print(
                    f"[{done}/{total}] {level} {ncam} cam {tr['name']:<10} reprojection max "
                    f"RMSE {worst:.2f} deg"
                    f"  ({time.monotonic() - t_start:.0f} s)",
                    flush=True,
                )
    report = {
        "date": time.strftime("%Y-%m-%d %H:%M"),
        "markers": f"{len(scenario_for(trajs[0], duration, 1, 'clean').markers)} x 8 cm "
        "markers on links "
        + ", ".join(
            sorted({m.link[-1] for m in scenario_for(trajs[0], duration, 1, "clean").markers})
        ),
        "machine": f"{platform.processor() or platform.machine()}, "
        f"{__import__('os').cpu_count()} cores, Python {sys.version.split()[0]}",
        "renderer": "+".join(sorted(renderers)),
        "quick": quick,
        "duration_s": duration,
        "n_trajectories": len(trajs),
        "tracker_cpu_ms": {
            "p50": round(float(np.median(track_ms)), 2),
            "p95": round(float(np.percentile(track_ms, 95)), 2),
        },
        "summary": None,
        "results": results,
    }
    report["summary"] = summarize(results)
    print("base motion:", flush=True)
    report["base_motion"] = base_motion_suite(quick)
    if closed:
        print("closed loop on estimates:", flush=True)
        report["closed_loop"] = closed_loop_suite(quick)
    return write_report(report, markdown(report), json_path, md_path)
