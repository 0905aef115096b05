"""``visarm bench realtime``: how fast the graph runs on this machine, against its floors.

Side by side in one run:

* **lockstep** (``visarm run``, deterministic) of the scenario with 1 and 2 cameras (the
  second a seeded camera on the shell around the arm): the simulator's real-time factor
  (sim time / wall time from the first tick), the wall time with start-up and shutdown, the
  CPU of every node, frames estimated, image-to-estimate latency (recorder receive times);
  beside it the same run with no modelled pipeline latency (``environment.pipeline_latency_s``
  0: render, tracking and estimation on the tick's critical path), the baseline;
* **real time** (``visarm up --record``, no lockstep) for a fixed wall time: the camera rate
  delivered, the fraction of frames estimated, the latency p50 / p95;
* **per-frame floors** (CPU) in this process on rendered frames of the same scenario, right
  after the one-camera runs the nodes' per-frame CPU comes from: the render,
  ArUco detection alone, the tracker's detection with its edge fits, the estimator's core
  (:class:`visarm_core.pipeline.FramePipeline`) — and what the nodes spend per frame (CPU
  difference between a short and a long lockstep run, divided by the frames between them:
  all of a node's work per frame, its messaging included; and its p50, each frame's cost to
  the node's whole process, :mod:`visarm_core.frame_cpu`).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from visarm_core.paths import config_dir

from .report import write_report


def _scenario(base: dict, cameras: int, seed: int) -> dict:
    """The base scenario with ``cameras`` cameras (the base's first, then seeded shell ones)."""
    from visarm_core.layout import shell_cameras
    from visarm_core.model import RobotModel
    from visarm_core.robots import get_robot
    from visarm_core.scenario import as_dict

    cams = list(base["cameras"][:cameras])
    if len(cams) < cameras:
        spec = get_robot(base["robot"])
        q_home = np.radians(base.get("home_deg", spec.home_deg))
        extra = shell_cameras(RobotModel(spec), q_home, cameras - len(cams), seed)
        for c in extra:
            d = as_dict(c)
            d.update(
                {k: cams[0][k] for k in ("width", "height", "fov_deg", "rate_hz") if k in cams[0]}
            )
            d["pixel_noise_std"] = cams[0].get("pixel_noise_std", 0.0)
            d["name"] = f"cam{len(cams)}"
            cams.append(d)
    return {**base, "cameras": cams, "name": f"{base['name']}_{cameras}cam"}


def _visarm(*args: str) -> list[str]:
    return [sys.executable, "-m", "visarm_bringup", *args]


def separate_nodeset(out: Path) -> Path:
    """The default node set with every node in a process of its own (``process:`` dropped):
    what each node costs, and the graph before its nodes shared processes."""
    import yaml

    from visarm_bringup.launch import load_nodeset, nodeset_path

    nodes = [
        {k: v for k, v in n.items() if k != "process"} for n in load_nodeset(nodeset_path(None))
    ]
    out.write_text(yaml.safe_dump({"nodes": nodes}))
    return out


def lockstep_run(scen: Path, duration: float, out: Path, nodeset: Path | None = None) -> dict:
    """One ``visarm run`` of ``duration`` [s] (the default node set, or ``nodeset``): its
    metrics."""
    more = ["--nodeset", str(nodeset)] if nodeset else []
    r = subprocess.run(
        _visarm(
            "run", str(scen), "--duration", str(duration), "--metrics", str(out), "--quiet", *more
        ),
        capture_output=True,
        text=True,
    )
    if r.returncode != 0:
        raise RuntimeError(
            f"{scen.name}: visarm run failed:\n{r.stdout[-1500:]}{r.stderr[-1500:]}"
        )
    return json.loads(out.read_text())


def up_for(args: list, wall_s: float, env: dict | None = None) -> str:
    """``visarm up ARGS`` for ``wall_s`` [s] of wall time, then Ctrl-C: its output."""
    p = subprocess.Popen(
        _visarm("up", *map(str, args)),
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        time.sleep(wall_s)
    finally:
        p.send_signal(signal.SIGINT)
        out = p.communicate(timeout=60)[0]
    return out


def realtime_run(scen: Path, wall_s: float, bag: Path, nodeset: Path | None = None) -> dict:
    """``visarm up --record`` (the default node set, or ``nodeset``) for ``wall_s`` [s] of wall
    time, then Ctrl-C: the bag's metrics.

    The scenario runs for ``wall_s`` so that the bag's metrics (cut at its duration) and
    camera_sim's frame count cover the same frames: the run never reaches its end in that time.
    """
    import yaml

    from visarm_bringup.metrics_io import metrics_from_bag
    from visarm_core.scenario import load_scenario

    long = bag.with_suffix(".yaml")
    long.write_text(yaml.safe_dump({**yaml.safe_load(scen.read_text()), "duration_s": wall_s}))
    more = ["--nodeset", nodeset] if nodeset else []
    out = up_for([long, "--record", bag, "--quiet", *more], wall_s)
    if not bag.is_file():
        raise RuntimeError(f"{scen.name}: visarm up left no bag:\n{out[-1500:]}")
    s = load_scenario(long)
    m = metrics_from_bag(bag, s)
    # the frames rendered: camera_sim's count (its last diagnostics) or, if more, those recorded
    m["frames_sent"] = max(
        _frames_sent(bag, [c.name for c in s.cameras]),
        max((v["frames"] for v in m["cameras"].values()), default=0),
    )
    return m


def _frames_sent(bag: Path, cams: list[str]) -> int:
    """Frame times camera_sim rendered (its last diagnostics, at most a second of frames old:
    the bag's own image count misses what a busy recorder dropped)."""
    from visarm_core.bag import read_bag
    from visarm_ros import topics
    from visarm_ros.codecs import decode_diagnostics

    last = {}
    for msg in read_bag(bag, [topics.DIAGNOSTICS]):
        for name, _, _, values in decode_diagnostics(msg.msg):
            if name == "camera_sim":
                last = values
    return max((int(last.get(f"{c}_frames", 0)) for c in cams), default=0)


def floors(scen_path: Path, frames: int) -> dict:
    """Per-frame CPU [ms] (p50) in this process, on ``frames`` rendered frames of the
    scenario's motion: render, noise, ArUco alone, the tracker's detect, the estimator core
    (and the wall time of render, noise and ArUco, for reference)."""
    import cv2

    from visarm_core import markers as mk
    from visarm_core.camera import PinholeCamera, PixelNoise
    from visarm_core.pipeline import PipelineParams, View, pipeline_from_params
    from visarm_core.scenario import load_scenario
    from visarm_core.sim_world import World
    from visarm_core.tracking import MarkerTracker
    from visarm_core.trajectory import make_trajectory

    s = load_scenario(scen_path)
    traj = make_trajectory(s)
    world = World(s, markers=True, renderer="auto")
    cams = [PinholeCamera.from_scenario(c) for c in s.cameras]
    noise = [
        PixelNoise(c.pixel_noise_std, np.random.default_rng(i)) for i, c in enumerate(s.cameras)
    ]
    sizes = {m.id: m.size_m for m in s.markers}
    Ks = [c.K_rendered(world.renderer_name) for c in cams]
    trackers = [MarkerTracker(s.marker_dictionary, sizes, K) for K in Ks]
    aruco = cv2.aruco.ArucoDetector(
        mk.dictionary(s.marker_dictionary), cv2.aruco.DetectorParameters()
    )
    pipe = pipeline_from_params(s, PipelineParams())
    # CPU (every thread of this process), as the nodes' figures are; OpenCV with the threads the
    # tracker node gives it, the render with llvmpipe's default threads (camera_sim's default)
    from visarm_marker_tracker.params import MarkerTrackerParams

    cv_threads = cv2.getNumThreads()
    tracker_threads = MarkerTrackerParams().native_threads or cv_threads
    cv2.setNumThreads(tracker_threads)
    t_render, t_noise, t_aruco, t_track, t_est, wall, t_fixed = [], [], [], [], [], [], []
    rate = s.cameras[0].rate_hz
    clock = time.process_time
    try:
        for k in range(frames):
            t = k / rate
            world.set_joint_positions(traj.sample(t)[0])
            views = {}
            for c, cam, nz, tr, K in zip(s.cameras, cams, noise, trackers, Ks):
                w0, t0 = time.perf_counter(), clock()
                rgb = world.render(cam)
                t1 = clock()
                img = nz(rgb)
                t2 = clock()
                aruco.detectMarkers(cv2.cvtColor(img, cv2.COLOR_RGB2GRAY))
                w3, t3 = time.perf_counter(), clock()
                det = tr.detect(img)
                t4 = clock()
                t_render.append(t1 - t0)
                t_noise.append(t2 - t1)
                t_aruco.append(t3 - t2)
                t_track.append(t4 - t3)
                wall.append(w3 - w0)
                views[c.name] = View(K, {i: d.corners for i, d in det.items()})
            t0 = clock()
            pipe.add_frame(t, views)
            if k >= pipe.calib_frames:  # the calibration frames are not the steady state
                t_est.append(clock() - t0)
        # the renderer's cost per image whatever its size: the same view at 16 x 12 px, where
        # rasterising costs next to nothing (PyBullet's EGL path and llvmpipe per call)
        tiny = PinholeCamera.from_scenario(replace(s.cameras[0], width=16, height=12))
        for k in range(min(frames, 20)):
            world.set_joint_positions(traj.sample(k / rate)[0])
            t0 = clock()
            world.render(tiny)
            t_fixed.append(clock() - t0)
    finally:
        cv2.setNumThreads(cv_threads)
        world.close()

    def ms(xs):
        return round(1000 * float(np.median(xs)), 2) if xs else None

    return {
        "renderer": world.renderer_name,
        "frames": frames,
        "render_ms": ms(t_render),
        "render_fixed_ms": ms(t_fixed),
        "rate_hz": rate,
        "noise_ms": ms(t_noise),
        "aruco_ms": ms(t_aruco),
        "tracker_detect_ms": ms(t_track),
        "estimator_core_ms": ms(t_est),
        "render_noise_aruco_wall_ms": ms(wall),
        "opencv_threads": tracker_threads,
    }


def run_realtime_bench(
    quick: bool,
    json_path: Path | None,
    md_path: Path | None,
    scenario: str = "default",
    cameras: list = (1, 2),
    duration_s: float = 10.0,
    realtime_wall_s: float = 30.0,
    seed: int = 11,
) -> dict:
    """The runs of the module docstring; ``quick``: shorter runs (4 s lockstep, 12 s real
    time, 40 floor frames)."""
    import yaml

    from visarm_core.scenario import load_scenario

    long_s = 4.0 if quick else float(duration_s)
    short_s = 1.0 if quick else 2.0
    rt_wall = 12.0 if quick else float(realtime_wall_s)
    base = yaml.safe_load((config_dir() / "scenarios" / f"{scenario}.yaml").read_text())
    report = {"date": time.strftime("%Y-%m-%d %H:%M"), "quick": quick, "scenario": scenario}
    report["machine"] = {"cpus": os.cpu_count()}
    rows = []
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="visarm_bench_realtime_") as tmp:
        tmp = Path(tmp)
        alone = separate_nodeset(tmp / "separate.yaml")

        def one_camera_floors() -> None:
            """The floors on the one-camera scenario (the loop's file when it ran one)."""
            path = tmp / f"{scenario}_1cam.yaml"
            if not path.exists():
                path.write_text(yaml.safe_dump(_scenario(base, 1, seed)))
            report["floors"] = floors(path, 40 if quick else 150)

        for n in cameras:
            scen = tmp / f"{scenario}_{n}cam.yaml"
            sc = _scenario(base, int(n), seed)
            scen.write_text(yaml.safe_dump(sc))
            # each node's CPU from runs with every node alone; the default node set's beside it
            short = lockstep_run(scen, short_s, tmp / f"short_{n}.json", alone)
            long = lockstep_run(scen, long_s, tmp / f"long_{n}.json", alone)
            if int(n) == 1:
                # the floors right after the runs each node's per-frame CPU comes from: the
                # machine's speed moved by half between the start and the end of one bench
                one_camera_floors()
            shared = lockstep_run(scen, long_s, tmp / f"shared_{n}.json")
            # the baseline beside it: the pipeline on the tick's critical path (no latency)
            flat = {
                **sc,
                "environment": {**(sc.get("environment") or {}), "pipeline_latency_s": 0},
            }
            (tmp / f"flat_{n}.yaml").write_text(yaml.safe_dump(flat))
            zero = lockstep_run(tmp / f"flat_{n}.yaml", long_s, tmp / f"zero_{n}.json")
            frames = long["estimation"]["frames"] - short["estimation"]["frames"]
            per_frame = (
                {
                    node: round(
                        1000 * (long["cpu_s"][node] - short["cpu_s"].get(node, 0.0)) / frames, 1
                    )
                    for node in long["cpu_s"]
                }
                if frames > 0
                else {}
            )
            # the p50 of each frame's cost to its node's whole process (FrameCpu, in the long
            # run's last diagnostics): a refinement's long frame weighs on the mean only
            p50 = {
                node: float(h["values"]["process_cpu_ms_p50"])
                for node, h in long.get("health", {}).items()
                if "process_cpu_ms_p50" in h.get("values", {})
            }
            es = shared["estimation"]
            row = {
                "cameras": int(n),
                "lockstep": {
                    "duration_s": long_s,
                    "sim_real_time_factor": shared["sim"]["sim_real_time_factor"],
                    "wall_s": shared["wall_time_s"],
                    "cpu_s_processes": shared["cpu_s"],
                    # every node in a process of its own (the node set before process: groups)
                    "sim_real_time_factor_separate": long["sim"]["sim_real_time_factor"],
                    "wall_s_separate": long["wall_time_s"],
                    "pipeline_latency_s": load_scenario(scen).environment.pipeline_latency_s,
                    "sim_real_time_factor_no_latency": zero["sim"]["sim_real_time_factor"],
                    "wall_s_no_latency": zero["wall_time_s"],
                    "wall_s_short_run": short["wall_time_s"],
                    "cpu_s": long["cpu_s"],
                    "node_cpu_ms_per_frame": per_frame,
                    "node_cpu_ms_per_frame_p50": p50,
                    "frames": es["frames"],
                    "frames_with_estimate": es["frames_with_estimate"],
                    "latency_ms": es.get("latency_ms"),
                },
            }
            print(
                f"{n} camera(s), lockstep: RTF {row['lockstep']['sim_real_time_factor']} "
                f"(no latency: {row['lockstep']['sim_real_time_factor_no_latency']}) "
                f"({long_s} s in {shared['wall_time_s']} s with start-up), "
                f"{es['frames_with_estimate']}/{es['frames']} frames estimated  "
                f"({time.monotonic() - t0:.0f} s)",
                flush=True,
            )
            rt = realtime_run(scen, rt_wall, tmp / f"rt_{n}.mcap")
            rt_es = rt["estimation"]
            alone_rt = realtime_run(scen, rt_wall, tmp / f"rt_alone_{n}.mcap", alone)
            row["realtime_separate"] = {
                "camera_rate_hz": {
                    c: v["rate_hz_measured"] for c, v in alone_rt["cameras"].items()
                },
                "fraction_estimated": round(
                    min(
                        1.0,
                        alone_rt["estimation"]["frames_with_estimate"]
                        / max(alone_rt["frames_sent"], 1),
                    ),
                    3,
                ),
            }
            row["realtime"] = {
                "wall_s": rt_wall,
                "camera_rate_hz": {c: v["rate_hz_measured"] for c, v in rt["cameras"].items()},
                "frames_recorded": rt_es["frames"],
                "frames_sent": rt["frames_sent"],
                "frames_with_estimate": rt_es["frames_with_estimate"],
                # of the frame times rendered (the newest diagnostics: up to 1 s of frames short)
                "fraction_estimated": round(
                    min(1.0, rt_es["frames_with_estimate"] / max(rt["frames_sent"], 1)), 3
                ),
                "latency_ms": rt_es.get("latency_ms"),
            }
            print(
                f"{n} camera(s), real time: {row['realtime']['camera_rate_hz']} Hz, "
                f"{row['realtime']['fraction_estimated']:.0%} of frames estimated  "
                f"({time.monotonic() - t0:.0f} s)",
                flush=True,
            )
            rows.append(row)
        report["runs"] = rows
        if "floors" not in report:  # no one-camera run: the floors on its scenario, at the end
            one_camera_floors()
    return write_report(report, markdown(report), json_path, md_path)


def markdown(r: dict) -> str:
    """The report's tables."""
    f = r["floors"]
    lines = [
        f"# visarm bench realtime ({r['date']}{', quick' if r['quick'] else ''})",
        "",
        f"Scenario `{r['scenario']}`, {r['machine']['cpus']} CPUs. Lockstep: `visarm run` "
        "(deterministic; beside it the same with `pipeline_latency_s: 0`, the pipeline on "
        "the tick's critical path); real time: `visarm up --record`, stopped after a fixed "
        "wall time (frames estimated: of the frame times camera_sim rendered, by its last "
        "diagnostics; latency: recorder receive times, so a recorder that falls behind counts "
        "in it).",
        "",
        "| cameras | lockstep RTF | every node its own process | the same with no pipeline "
        "latency | wall with start-up [s] | frames estimated | latency p50 / p95 [ms] | "
        "real-time camera rate [Hz] | real-time frames estimated | every node its own process "
        "| real-time latency p50 / p95 [ms] |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in r["runs"]:
        ls, rt = row["lockstep"], row["realtime"]
        lat = ls["latency_ms"] or {}
        rlat = rt["latency_ms"] or {}
        lines.append(
            f"| {row['cameras']} | {ls['sim_real_time_factor']} "
            f"(latency {ls.get('pipeline_latency_s')} s) | "
            f"{ls.get('sim_real_time_factor_separate', '-')} | "
            f"{ls.get('sim_real_time_factor_no_latency', '-')} | {ls['wall_s']} "
            f"({ls['duration_s']} s simulated) | {ls['frames_with_estimate']}/{ls['frames']} | "
            f"{lat.get('p50')} / {lat.get('p95')} | "
            + ", ".join(f"{v}" for v in rt["camera_rate_hz"].values())
            + f" | {rt['fraction_estimated']:.1%} | "
            + (
                f"{row['realtime_separate']['fraction_estimated']:.1%}"
                if row.get("realtime_separate")
                else "-"
            )
            + f" | {rlat.get('p50')} / {rlat.get('p95')} |"
        )
    lines += [
        "",
        "CPU per node [s] in the lockstep run with every node its own process (start-up "
        "included; the default node set's processes: "
        + "; ".join(
            ", ".join(
                f"{k} {v:.1f}" for k, v in row["lockstep"].get("cpu_s_processes", {}).items()
            )
            + f" ({row['cameras']} camera(s))"
            for row in r["runs"]
        )
        + "):",
        "",
    ]
    nodes = sorted(r["runs"][0]["lockstep"]["cpu_s"])
    lines += [
        "| cameras | " + " | ".join(nodes) + " |",
        "|---" * (len(nodes) + 1) + "|",
    ]
    for row in r["runs"]:
        c = row["lockstep"]["cpu_s"]
        lines.append(
            f"| {row['cameras']} | " + " | ".join(f"{c.get(n, 0):.1f}" for n in nodes) + " |"
        )
    lines += [
        "",
        "Per frame, node (all its work: messaging included) vs its floor (measured right after "
        "the runs the nodes' figures come from):",
        "",
    ]
    pf = r["runs"][0]["lockstep"]["node_cpu_ms_per_frame"]
    p50 = r["runs"][0]["lockstep"].get("node_cpu_ms_per_frame_p50", {})

    def ratio(a, b):
        return f"{a / b:.1f}x" if a and b else "-"

    floors = {
        "camera_sim": (
            (f["render_ms"] or 0) + (f["noise_ms"] or 0),
            f"render {f['render_ms']} + noise {f['noise_ms']} ({f['renderer']})",
        ),
        "marker_tracker": (
            f["aruco_ms"],
            f"ArUco alone {f['aruco_ms']} (detect with edge fits {f['tracker_detect_ms']})",
        ),
        "state_estimator": (f["estimator_core_ms"], f"core {f['estimator_core_ms']}"),
    }
    lines += [
        "| stage | node CPU per frame p50 [ms] | mean [ms] | floor: CPU p50 in one process "
        "[ms] | ratio (p50) | ratio (mean) |",
        "|---|---|---|---|---|---|",
    ]
    for node, (floor, what) in floors.items():
        a, m = p50.get(node), pf.get(node)
        lines.append(
            f"| {node} | {a if a is not None else '-'} | {m} | {what} | {ratio(a, floor)} | "
            f"{ratio(m, floor)} |"
        )
    lines += [
        "",
        "p50: of each frame's CPU to its node's whole process, from the end of one frame to the "
        "end of the next (every thread: messaging, lockstep's ticks; `visarm_core.frame_cpu`), "
        "in the long run; mean: the CPU difference between the long and the short run over the "
        "frames between them (an extrinsic refinement's long frames included).",
        "",
    ]
    if f.get("render_ms") and f.get("rate_hz"):
        per_s = f["render_ms"] * f["rate_hz"] / 1000  # CPU-s of rendering per simulated second
        cpus = r["machine"]["cpus"]
        lines += [
            f"Rendering alone: {f['render_ms']} ms CPU an image, {f.get('render_fixed_ms')} ms "
            "of it whatever the image's size (the same view at 16 x 12 px: PyBullet's EGL path "
            f"and llvmpipe per call). A camera at {f['rate_hz']:g} Hz takes {per_s:.2f} CPU-s of "
            f"rendering per simulated second, so on {cpus} CPUs lockstep cannot pass an RTF of "
            f"{cpus / per_s:.2f} with one camera and {cpus / (2 * per_s):.2f} with two, were "
            "every other node free.",
            "",
        ]
    return "\n".join(lines)
