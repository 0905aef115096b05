"""``visarm replay BAG.mcap`` — tracker + estimator offline on a recording.

Reads the recorded images with their CameraInfo (and ground truth, when the
bag has it), runs :class:`visarm_core.tracking.MarkerTracker` and
:class:`visarm_core.pipeline.FramePipeline` in process as fast as the CPU
allows, and writes the same estimation metrics as ``visarm run`` plus
plots. The scenario comes from the bag's ``scenario.yaml`` attachment (the
recorder stores it) or ``--scenario``.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import yaml

from visarm_core.bag import BagError, bag_attachment, bag_topics, read_bag
from visarm_core.pipeline import FramePipeline, View
from visarm_core.scenario import load_scenario, validate_scenario
from visarm_core.tracking import MarkerTracker

from .metrics_io import estimation_metrics
from visarm_ros import topics


def _key(stamp) -> tuple[int, int]:
    return (stamp.sec, stamp.nanosec)


def _t(key) -> float:
    return key[0] + key[1] * 1e-9


def scenario_of(bag: Path, scenario_path: str | None) -> dict:
    if scenario_path:
        return load_scenario(scenario_path)
    data = bag_attachment(bag, "scenario.yaml")
    if data is None:
        raise BagError(f"{bag}: no scenario.yaml attachment; pass --scenario FILE")
    return validate_scenario(yaml.safe_load(data), f"{bag} (scenario.yaml)")


def _readable(bag, topics_):
    """Messages of the readable part; a BagError at the end marks damage."""
    try:
        yield from read_bag(bag, topics_)
    except BagError as e:
        yield e


def image_array(msg) -> np.ndarray:
    """RGB array of a decoded sensor_msgs/Image (rgb8/bgr8/mono8) or CompressedImage."""
    if hasattr(msg, "format"):  # CompressedImage
        import cv2

        img = cv2.imdecode(np.asarray(msg.data, np.uint8), cv2.IMREAD_COLOR)
        if img is None:
            raise ValueError("undecodable CompressedImage")
        return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    ch = {"rgb8": 3, "bgr8": 3, "mono8": 1}.get(msg.encoding)
    if ch is None:
        raise ValueError(f"unsupported image encoding '{msg.encoding}'")
    a = np.asarray(msg.data, np.uint8).reshape(msg.height, msg.step)[:, : msg.width * ch].reshape(msg.height, msg.width, ch)
    return a[:, :, ::-1] if msg.encoding == "bgr8" else (np.repeat(a, 3, 2) if ch == 1 else a)


def replay(bag: Path, scenario_path: str | None = None, method: str = "reprojection", corner_offset_px: float = 0.2,
           est_kw: dict | None = None, progress=True) -> tuple[dict, dict]:
    """Run tracker + estimator over a bag; returns ``(metrics, series)``."""
    s = scenario_of(bag, scenario_path)
    have = bag_topics(bag)
    cams = [c["name"] for c in s["cameras"]]
    img_topics = {}
    for n in cams:
        for t in (topics.image_topic(n), f"/cameras/{n}/image_raw/compressed"):
            if t in have:
                img_topics[t] = n
    if not img_topics:
        raise BagError(f"{bag}: no camera images recorded (record with `visarm run --record`)")
    info_topics = {topics.camera_info_topic(n): n for n in cams if topics.camera_info_topic(n) in have}
    sizes = {m["id"]: m["size_m"] for m in s["markers"]}
    trackers: dict[str, MarkerTracker] = {}
    kw = {"accel_std": 0.5, "pixel_std": 1.0, "view_weighting": True, "refine_frames": 30} \
        if method == "reprojection" else {}
    kw.update(est_kw or {})
    pipe = FramePipeline(s, method, **kw)
    infos, gt, est, cpu = {}, {}, {}, []
    frames = 0
    wanted = list(img_topics) + list(info_topics) + [topics.GT_JOINTS]
    t_start = time.monotonic()
    last_print = 0.0
    pending: dict[tuple, dict] = {}

    def flush(upto):
        for k in sorted(x for x in pending if x <= upto):
            views = pending.pop(k)
            t0 = time.perf_counter()
            e = pipe.add_frame(_t(k), views)
            cpu.append(1000 * (time.perf_counter() - t0))
            if e is not None:
                est[k] = e.q

    waiting = {}  # images whose CameraInfo (same stamp) was logged after them
    todo = []
    damage = None
    for m in _readable(bag, wanted):  # streamed: a long bag is never held in memory
        if isinstance(m, BagError):
            damage = m
            print(f"\nreplay: warning: {damage}; replaying the readable part", file=sys.stderr)
            break
        if m.topic in info_topics:
            ck = (info_topics[m.topic], _key(m.msg.header.stamp))
            infos[ck] = m.msg
            if ck in waiting:
                todo.append((ck[0], ck[1], waiting.pop(ck), m.msg))
        elif m.topic == topics.GT_JOINTS:
            order = [list(m.msg.name).index(j) for j in pipe.spec.joint_names]
            gt.setdefault(_key(m.msg.header.stamp), np.asarray(m.msg.position)[order])
        else:
            cam, k = img_topics[m.topic], _key(m.msg.header.stamp)
            if (cam, k) in infos:
                todo.append((cam, k, m.msg, infos[(cam, k)]))
            else:
                waiting[(cam, k)] = m.msg
        for cam, k, img_msg, info in todo:
            K = np.asarray(info.k, float).reshape(3, 3)
            if cam not in trackers:
                trackers[cam] = MarkerTracker(s["marker_dictionary"], sizes, K, corner_offset_px=corner_offset_px)
            t0 = time.perf_counter()
            try:
                det = trackers[cam].detect(image_array(img_msg))
            except ValueError as err:
                print(f"replay: {cam} image at {_t(k):.3f} s skipped: {err}", file=sys.stderr)
                continue
            cpu_track = 1000 * (time.perf_counter() - t0)
            flush((k[0], k[1] - 1) if k[1] else (k[0] - 1, 999_999_999))
            pending.setdefault(k, {})[cam] = View(K, {i: d.corners for i, d in det.items()},
                                                  {i: d.T_cam_marker for i, d in det.items() if not d.ambiguous})
            frames += 1
            if progress and time.monotonic() - last_print > 1.0:
                last_print = time.monotonic()
                print(f"\rreplay: {frames} images, sim time {_t(k):.2f} / {s['duration_s']:.2f} s "
                      f"({100 * _t(k) / s['duration_s']:.0f}%), tracker {cpu_track:.1f} ms", end="", file=sys.stderr,
                      flush=True)
        todo.clear()
    flush((2**31, 0))
    if progress:
        print(f"\rreplay: {frames} images in {time.monotonic() - t_start:.1f} s" + " " * 30, file=sys.stderr)
    for line in pipe.pop_log():
        print(f"replay: {line}", file=sys.stderr)
    keys = sorted(k for k in est if k in gt)
    e = estimation_metrics({k: (q, None) for k, q in est.items()}, {k: None for (_, k) in infos}, gt)
    e["estimator_cpu_ms"] = {}
    metrics = {"scenario": s["name"], "bag": str(bag), "method": method, "estimation": e}
    if cpu:
        e["estimator_cpu_ms"] = {"p50": round(float(np.median(cpu)), 2), "p95": round(float(np.percentile(cpu, 95)), 2)}
    metrics["bag_damage"] = str(damage) if damage else None
    series = {"t": np.array([_t(k) for k in keys]), "est": np.array([est[k] for k in keys]),
              "true": np.array([gt[k] for k in keys]), "names": pipe.spec.joint_names}
    return metrics, series


def plot(series: dict, out_dir: Path) -> list[Path]:
    """PNG plots: estimated vs true joint angles, and the estimation error, per joint."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    t, E, G = series["t"], np.degrees(series["est"]), np.degrees(series["true"])
    n = E.shape[1] if E.size else 0
    paths = []
    fig, axes = plt.subplots(n, 1, figsize=(9, 1.6 * n), sharex=True, squeeze=False)
    for j in range(n):
        ax = axes[j, 0]
        ax.plot(t, G[:, j], "k-", lw=1, label="true")
        ax.plot(t, E[:, j], "C1--", lw=1, label="estimate")
        ax.set_ylabel(f"q{j + 1} [deg]")
    axes[0, 0].legend(loc="upper right")
    axes[-1, 0].set_xlabel("sim time [s]")
    fig.tight_layout()
    paths.append(out_dir / "joints.png")
    fig.savefig(paths[-1], dpi=90)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(9, 3))
    for j in range(n):
        ax.plot(t, E[:, j] - G[:, j], lw=1, label=f"q{j + 1}")
    ax.set_xlabel("sim time [s]")
    ax.set_ylabel("estimate - true [deg]")
    ax.legend(ncol=7, fontsize=7)
    fig.tight_layout()
    paths.append(out_dir / "error.png")
    fig.savefig(paths[-1], dpi=90)
    plt.close(fig)
    return paths
