"""``visarm replay BAG.mcap`` — tracker + estimator + contact detector offline on a recording.

Reads the recorded images with their CameraInfo (and the controller's
reference, ground truth and true events, when the bag has them), runs
:class:`visarm_core.tracking.MarkerTracker`,
:class:`visarm_core.pipeline.FramePipeline` and
:class:`visarm_core.contact.ContactMonitor` — the nodes' own cores — in
process as fast as the CPU allows, and writes the same estimation and
contact metrics as ``visarm run`` plus plots. The scenario and the node
parameters come from the bag's ``scenario.yaml`` / ``params.yaml``
attachments (the recorder stores them; ``--scenario`` and ``--set`` override).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import yaml

from visarm_core.bag import BagError, bag_attachment, bag_topics, read_bag
from visarm_core.contact import (
    ContactMonitor,
    ContactParams,
    MotionThresholds,
    learn_motion_thresholds,
)
from visarm_core.metrics import TRUE_EVENT_KINDS, contact_metrics
from visarm_core.params import ParamError, build, defaults
from visarm_core.pipeline import PipelineParams, View, pipeline_from_params
from visarm_core.robots import get_robot
from visarm_core.scenario import Scenario, load_scenario, validate_scenario
from visarm_core.sync import FrameAssembler
from visarm_core.tracking import CameraTracker, TrackerParams
from visarm_ros import topics
from visarm_ros.codecs import decode_event, is_probing, joint_order, joint_vector, observable_of
from visarm_ros.convert import from_time, lens_of, rgb_from_image

from .metrics_io import estimation_metrics, scored_until
from .params import ParamsError, load_params, node_params, parse_params


def _key(stamp) -> tuple[int, int]:
    return (stamp.sec, stamp.nanosec)


def _t(key) -> float:
    return key[0] + key[1] * 1e-9


def scenario_of(bag: Path, scenario_path: str | None) -> Scenario:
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


#: the nodes whose parameters replay applies, and the definition of the ones each takes
REPLAY_PARAMS = {
    "state_estimator": PipelineParams,
    "contact_detector": ContactParams,
    "marker_tracker": TrackerParams,
}


#: what a parameter missing from a bag's params.yaml meant when the bag was recorded (the parameter
#: came later, and its old behaviour is not the new default)
LEGACY = {
    "marker_tracker": {"corner_refinement": "subpix"},
    "state_estimator": {"marker_std_mm": 0.0, "marker_std_deg": 0.0},
    "contact_detector": {"sheer_floor_deg": 0.5, "reacquire_s": 0.0, "max_gap_s": float("inf")},
}


def params_of(bag: Path, overrides: dict | None = None) -> dict:
    """The parameters replay runs with: the bag's ``params.yaml`` attachment (the live run's) or
    the shipped defaults, then ``overrides`` (``{name: value}``; a name is unique across nodes,
    or ``node.name``). Raises BagError naming an unknown parameter."""
    data = bag_attachment(bag, "params.yaml")
    try:
        base = (
            parse_params(data, f"{bag} (params.yaml)") if data is not None else load_params(None)
        )
    except ParamsError as e:
        raise BagError(str(e)) from None
    out = {
        node: {
            **d,
            **(
                {
                    k: v
                    for k, v in LEGACY.get(node, {}).items()
                    if data is not None and node in base
                }
            ),
            **{k: v for k, v in node_params(base, node).items() if k in d},
        }
        for node, d in ((n, defaults(c)) for n, c in REPLAY_PARAMS.items())
    }
    for name, value in (overrides or {}).items():
        node, _, key = name.rpartition(".")
        owners = [n for n, c in REPLAY_PARAMS.items() if key in defaults(c) and node in ("", n)]
        if not owners:
            known = ", ".join(sorted({k for c in REPLAY_PARAMS.values() for k in defaults(c)}))
            raise BagError(f"unknown parameter '{name}' (known: {known})")
        out[owners[0]][key] = _coerce(name, value, defaults(REPLAY_PARAMS[owners[0]])[key])
    try:
        for node, cls in REPLAY_PARAMS.items():
            build(cls, out[node])
    except ParamError as e:
        raise BagError(str(e)) from None
    return out


def _coerce(name: str, value, default):
    """``value`` (a command-line string or a typed value) as the type of the parameter's
    default."""
    if not isinstance(value, str) or isinstance(default, str):
        return value
    try:
        if isinstance(default, bool):
            if value.lower() not in ("true", "false", "1", "0"):
                raise ValueError
            return value.lower() in ("true", "1")
        return type(default)(float(value)) if isinstance(default, (int, float)) else value
    except ValueError:
        raise BagError(
            f"parameter '{name}': '{value}' is not a {type(default).__name__}"
        ) from None


def replay(
    bag: Path, scenario_path: str | None = None, overrides: dict | None = None, progress=True
) -> tuple[dict, dict]:
    """Run tracker + estimator + contact detector over a bag; returns ``(metrics, series)``.

    ``overrides``: parameter values over the live run's (see :func:`params_of`).
    """
    s = scenario_of(bag, scenario_path)
    prm = params_of(bag, overrides)
    try:
        pipe = pipeline_from_params(s, prm["state_estimator"])
        spec = get_robot(s.robot)
        names = spec.joint_names
        monitor = ContactMonitor(
            len(names), s.home_hold_s, prm["contact_detector"], names, spec.velocity_limit
        )
    except ValueError as e:
        raise BagError(f"parameter {e}") from None
    run = _Replay(bag, s, prm, pipe, progress)
    run.read()
    return run.results(monitor)


class _Replay:
    """One replay's state: the recorded streams read once, in log order, every image paired with
    the CameraInfo of its stamp (as the marker_tracker node pairs them), tracked, and the
    frames of one image time estimated together (as the state_estimator node does)."""

    def __init__(self, bag: Path, s, prm: dict, pipe, progress: bool):
        self.bag, self.s, self.prm, self.pipe, self.progress = bag, s, prm, pipe, progress
        have = bag_topics(bag)
        cams = [c.name for c in s.cameras]
        self.img_topics = {}
        for n in cams:
            for t in (topics.image_topic(n), topics.compressed_image_topic(n)):
                if t in have:
                    self.img_topics[t] = n
        if not self.img_topics:
            raise BagError(f"{bag}: no camera images recorded (record with `visarm run --record`)")
        self.info_topics = {
            topics.camera_info_topic(n): n for n in cams if topics.camera_info_topic(n) in have
        }
        tp = prm["marker_tracker"]
        kw = {k: tp[k] for k in ("corner_offset_px", "corner_refinement")}
        sizes = {m.id: m.size_m for m in s.markers}
        self.trackers = {n: CameraTracker(s.marker_dictionary, sizes, **kw) for n in cams}
        self.rectified = {c.name: c.rectified for c in s.cameras}
        self.pairs = {n: FrameAssembler([n], ("image", "info")) for n in cams}
        self.assembler = FrameAssembler(cams)
        self.stamps, self.gt, self.est, self.seen, self.cpu = set(), {}, {}, {}, []
        self.refs, self.true_events, self.live_det = [], [], []
        self.frames, self.damage = 0, None
        self.t_start, self.last_print = time.monotonic(), 0.0

    def read(self) -> None:
        """Every message of the readable part (streamed: a long bag is never held in memory)."""
        wanted = (
            list(self.img_topics)
            + list(self.info_topics)
            + [topics.GT_JOINTS, topics.REFERENCE, topics.GT_EVENTS, topics.CONTACT_EVENTS]
        )
        names = self.pipe.spec.joint_names
        for m in _readable(self.bag, wanted):
            if isinstance(m, BagError):
                self.damage = m
                print(f"\nreplay: warning: {m}; replaying the readable part", file=sys.stderr)
                break
            if m.topic in self.info_topics or m.topic in self.img_topics:
                cam = self.info_topics.get(m.topic) or self.img_topics[m.topic]
                part = "info" if m.topic in self.info_topics else "image"
                self.paired(cam, part, m.msg)
            elif m.topic == topics.GT_JOINTS:
                self.gt.setdefault(_key(m.msg.header.stamp), joint_vector(m.msg, names))
            elif m.topic == topics.REFERENCE:
                q = joint_vector(m.msg, names)
                self.refs.append((from_time(m.msg.header.stamp), q, is_probing(m.msg)))
            elif m.topic == topics.GT_EVENTS:
                self.true_events.append(decode_event(m.msg))
            elif m.topic == topics.CONTACT_EVENTS:
                self.live_det.append(decode_event(m.msg))
        self.flush((2**31, 0))
        if self.progress:
            print(
                f"\rreplay: {self.frames} images in {time.monotonic() - self.t_start:.1f} s"
                + " " * 30,
                file=sys.stderr,
            )
        for level, text in self.pipe.pop_log():
            print(f"replay: {level}: {text}", file=sys.stderr)

    def paired(self, cam: str, part: str, msg) -> None:
        """An image or a CameraInfo: tracked once both of one stamp are in."""
        k = _key(msg.header.stamp)
        if part == "info":
            self.stamps.add(k)
        if not self.pairs[cam].add(k, cam, part, msg):
            return
        for _, frame in self.pairs[cam].ready(k):
            self.track(cam, k, frame[cam]["image"], frame[cam]["info"])

    def track(self, cam: str, k, img_msg, info) -> None:
        t0 = time.perf_counter()
        try:
            tracker = self.trackers[cam].for_lens(lens_of(info, self.rectified.get(cam, False)))
            det = tracker.detect(rgb_from_image(img_msg))
        except ValueError as err:
            print(f"replay: {cam} image at {_t(k):.3f} s skipped: {err}", file=sys.stderr)
            return
        cpu_track = 1000 * (time.perf_counter() - t0)
        self.flush((k[0], k[1] - 1) if k[1] else (k[0] - 1, 999_999_999))
        view = View(
            tracker.K,
            {i: d.corners for i, d in det.items()},
            {i: d.T_cam_marker for i, d in det.items() if not d.ambiguous},
        )
        self.assembler.add(k, cam, "view", view)
        self.frames += 1
        if self.progress and time.monotonic() - self.last_print > 1.0:
            self.last_print = time.monotonic()
            d = self.s.duration_s
            print(
                f"\rreplay: {self.frames} images, sim time {_t(k):.2f} / {d:.2f} s "
                f"({100 * _t(k) / d:.0f}%), tracker {cpu_track:.1f} ms",
                end="",
                file=sys.stderr,
                flush=True,
            )

    def flush(self, upto) -> None:
        """Estimate the frames of every image time up to ``upto`` (all cameras' views in)."""
        for k, parts in self.assembler.ready(upto):
            t0 = time.perf_counter()
            e = self.pipe.add_frame(_t(k), {c: p["view"] for c, p in parts.items()})
            self.cpu.append(1000 * (time.perf_counter() - t0))
            if e is not None:
                self.est[k], self.seen[k] = e.q, e.observable

    def results(self, monitor) -> tuple[dict, dict]:
        """``(metrics, series)`` of what was read, up to the image time the live run's metrics
        count (:func:`~visarm_bringup.metrics_io.scored_until`)."""
        cut = scored_until(self.s)
        est = {k: q for k, q in self.est.items() if _t(k) <= cut}
        stamps = [k for k in self.stamps if _t(k) <= cut]
        gt, cpu, prm = self.gt, self.cpu, self.prm
        contact = run_contacts(monitor, est, self.refs, self.seen)
        keys = sorted(k for k in est if k in gt)
        e = estimation_metrics(
            {k: (q, None) for k, q in est.items()}, {k: None for k in stamps}, gt
        )
        e["estimator_cpu_ms"] = {}
        if cpu:
            e["estimator_cpu_ms"] = {
                "p50": round(float(np.median(cpu)), 2),
                "p95": round(float(np.percentile(cpu, 95)), 2),
            }
        metrics = {
            "scenario": self.s.name,
            "bag": str(self.bag),
            "method": prm["state_estimator"]["method"],
            "parameters": prm,
            "estimation": e,
        }
        if self.refs:
            metrics["contacts"] = contact_metrics(self.true_events, contact["detections"])
            metrics["contacts"]["live_detections_s"] = contact_metrics(
                self.true_events, self.live_det
            )["detections_s"]
        metrics["bag_damage"] = str(self.damage) if self.damage else None
        series = {
            "t": np.array([_t(k) for k in keys]),
            "est": np.array([est[k] for k in keys]),
            "true": np.array([gt[k] for k in keys]),
            "names": self.pipe.spec.joint_names,
            "contact": contact,
            "true_events": sorted(
                ev["t"] for ev in self.true_events if ev.get("kind") in TRUE_EVENT_KINDS
            ),
        }
        return metrics, series


def contacts_from_bag(bag: Path, overrides: dict | None = None) -> tuple[dict, dict]:
    """The contact detector alone on a bag's *recorded* estimates and reference (no images needed):
    ``(contact metrics, series)``; ``overrides`` as in :func:`params_of`. Seconds per minute of
    bag, so detector settings can be compared side by side on the same estimates."""
    s = scenario_of(bag, None)
    prm = params_of(bag, overrides)
    names = list(get_robot(s.robot).joint_names)
    try:
        monitor = ContactMonitor(
            len(names),
            s.home_hold_s,
            prm["contact_detector"],
            tuple(names),
            get_robot(s.robot).velocity_limit,
        )
    except ValueError as e:
        raise BagError(f"parameter {e}") from None
    est, seen, refs, true_events = {}, {}, [], []
    for m in read_bag(bag, [topics.ESTIMATE, topics.REFERENCE, topics.GT_EVENTS]):
        if m.topic == topics.GT_EVENTS:
            true_events.append(decode_event(m.msg))
            continue
        order = joint_order(m.msg.name, names)
        q = joint_vector(m.msg, names, order=order)
        if m.topic == topics.ESTIMATE:
            k = _key(m.msg.header.stamp)
            est.setdefault(k, q)
            flags = observable_of(m.msg, order)
            if flags is not None:
                seen.setdefault(k, flags)
        else:
            refs.append((from_time(m.msg.header.stamp), q, is_probing(m.msg)))
    series = run_contacts(monitor, est, refs, seen)
    return contact_metrics(true_events, series["detections"]), series


def motion_thresholds_from_bags(bags: list[Path], safety: float = 1.5) -> MotionThresholds:
    """The cell's :class:`MotionThresholds` from contact-free recorded runs (their estimates and
    references; no images needed), each replayed with no motion term; BagError when a bag cannot
    serve (another robot than the first's, no rest window, a contact in it)."""
    runs, robot = [], None
    for bag in bags:
        s = scenario_of(bag, None)
        robot = robot or s.robot
        if s.robot != robot:
            raise BagError(f"{bag}: robot '{s.robot}', the other bags' is '{robot}'")
        m, series = contacts_from_bag(bag, {"motion_margin": 0.0, "thresholds_file": ""})
        if m["events_s"]:
            raise BagError(f"{bag}: the run had contacts (at {m['events_s']} s): not contact-free")
        if series["thresholds"] is None:
            raise BagError(f"{bag}: the contact detector never calibrated (no rest window)")
        runs.append((series["samples"], series["thresholds"]))
    names = get_robot(robot).joint_names
    meta = {"bags": [Path(b).name for b in bags], "safety": safety, "robot": robot}
    try:
        return learn_motion_thresholds(runs, safety, names, meta)
    except ValueError as e:
        raise BagError(str(e)) from None


def run_contacts(monitor: ContactMonitor, est: dict, refs: list, seen: dict | None = None) -> dict:
    """The contact chain over the estimates in time order, each seeing the references up to its
    stamp (what the lockstep node sees); residual series, thresholds and detection times.
    ``seen``: the estimates' observability flags by stamp (missing: all observable)."""
    seen = seen or {}
    refs = sorted(refs, key=lambda r: r[0])
    i, t_s, r_s, detections, both, samples = 0, [], [], [], None, []
    for k in sorted(est):
        t = _t(k)
        while i < len(refs) and refs[i][0] <= t + 1e-9:
            monitor.add_reference(*refs[i])
            i += 1
        out = monitor.update(t, est[k], seen.get(k))
        if out is None:
            continue
        t_s.append(t)
        r_s.append(out.r)
        samples.append(out)
        if out.thresholds is not None:
            both = out.thresholds
        if out.event is not None:
            detections.append(out.event)
    return {
        "t": np.array(t_s),
        "r": np.array(r_s),
        "threshold": None if both is None else both[0].contact,  # the residual's, for plots
        "thresholds": both,
        "samples": samples,
        "detections": detections,
    }


def plot(series: dict, out_dir: Path) -> list[Path]:
    """PNG plots: estimated vs true joint angles, the estimation error per joint, and the contact
    residuals (relative to their thresholds) with detections and true events."""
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
    c = series.get("contact")
    if c is not None and len(c["t"]):
        fig, ax = plt.subplots(figsize=(9, 3))
        ratio = np.abs(c["r"]) / c["threshold"] if c["threshold"] is not None else np.abs(c["r"])
        for j in range(ratio.shape[1]):
            ax.plot(c["t"], ratio[:, j], lw=1, label=f"q{j + 1}")
        if c["threshold"] is not None:
            ax.axhline(1.0, color="k", ls=":", lw=1, label="threshold")
        for k, t in enumerate(series.get("true_events", [])):
            ax.axvline(t, color="k", lw=1.5, label="true event" if k == 0 else None)
        for k, t in enumerate(d["t"] for d in c["detections"] if not d["extends"]):
            ax.axvline(t, color="r", ls="--", lw=1.5, label="detection" if k == 0 else None)
        ax.set_xlabel("sim time [s]")
        ax.set_ylabel(
            "|residual| / threshold" if c["threshold"] is not None else "|residual| [rad/s]"
        )
        ax.legend(ncol=5, fontsize=7)
        fig.tight_layout()
        paths.append(out_dir / "contact.png")
        fig.savefig(paths[-1], dpi=90)
        plt.close(fig)
    return paths
