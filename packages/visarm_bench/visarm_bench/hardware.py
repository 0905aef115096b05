"""``visarm bench hardware``: visarm on a real arm's interface, against its targets.

* **cold start** (in this process, real rendering and ArUco): the robot's default marker
  layout (and, beside it, each of ``layouts``) plus a ring of plates on the floor around the
  base (``layout.floor_plates``, ``base_plate_size_m`` each; none for a layout that carries
  its own), one camera (the robot's default);
  ``poses`` seeded
  random collision-free poses anywhere within the joint limits. Per pose the state_estimator's
  pipeline (defaults, cold start on) gets frames of the still arm at the camera's rate; in real
  time each attempt takes the newest frame, so the time to the first estimate is the CPU of the
  attempts. Converged: an estimate within ``within_s`` of the first image and within 1 deg of
  the truth on every joint; a wrong answer: an estimate further off.
* **real time** (the hardware node set against the ros2_control stand-in, ``visarm up
  --nodeset hardware_sim`` as the bringup starts it, this process listening on the run's
  domain): frames estimated after the first estimate, the estimation error against the
  stand-in's state of the same stamp next to the same scenario in lockstep (``visarm run``, as
  far into the scenario as the real-time estimates went: the same stretch of the motion; the
  real-time run, its watchdog and its refused commands ``live_runs`` times, each figure the
  worst over the runs, every run's beside it: real time is not deterministic),
  the commands reaching the bridge (its diagnostics' accepted count) against the controller's
  ``rate_hz``.
* **watchdog**: the controller is killed; how long after its last command the bridge's output
  stops changing (the arm holds), against ``watchdog_timeout_s``.
* **refused**: with the arm held, a fuzzed command set (NaN, inf, wrong lengths, out of
  limits, huge jumps, all signed with the run's key; and valid-looking commands from a second,
  unsigned publisher): how far the arm moved [deg].
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from .report import write_report

WATCHDOG_S = 0.2  # the arm_bridge's default watchdog_timeout_s


# ---------------------------------------------------------------- cold start
def collision_free_poses(
    world, count: int, seed: int, floor_m: float = 0.05, max_draws: int = 100_000
) -> np.ndarray:
    """``count`` seeded poses uniform within the joint limits with no link touching another
    and every link above ``floor_m`` [m]: where a real arm can be. Links adjacent in the
    URDF's order, or touching already at home (a Panda's hand, its intermediate flange and its
    fingers: siblings and fixed links, not neighbours in the order), may touch. ValueError
    after ``max_draws`` draws without ``count`` such poses."""
    import pybullet as pb

    from visarm_core.robots import deg_to_q

    spec, rng, out = world.spec, np.random.default_rng(seed), []
    links = sorted(i for i in world.link_index.values())

    def touch(a: int, b: int) -> bool:
        return bool(
            pb.getClosestPoints(world.robot, world.robot, 0.0, a, b, physicsClientId=world.cid)
        )

    world.set_joint_positions(deg_to_q(spec, spec.home_deg))
    pairs = [(a, b) for a in links for b in links if b > a + 1 and not touch(a, b)]
    for _ in range(max_draws):
        if len(out) == count:
            break
        q = rng.uniform(spec.lower, spec.upper)
        world.set_joint_positions(q)
        low = min(
            pb.getAABB(world.robot, i, physicsClientId=world.cid)[0][2] for i in links if i >= 0
        )
        if low < floor_m:
            continue
        if not any(touch(a, b) for a, b in pairs):
            out.append(q)
    if len(out) < count:
        raise ValueError(
            f"{spec.name}: {len(out)} collision-free poses above {floor_m} m in {max_draws} "
            f"draws, {count} asked"
        )
    return np.array(out)


def cold_start_bench(
    robot: str,
    poses: int,
    seed: int,
    base_plates: int,
    within_s: float,
    noise: float,
    base_plate_size_m: float = 0.12,
    markers: str | None = None,
) -> dict:
    """The cold-start figures of the module docstring; ``markers``: a layout file (relative to
    the repository) instead of the robot's default."""
    from visarm_core.camera import PinholeCamera, PixelNoise
    from visarm_core.cold_start import BASE_LINKS
    from visarm_core.layout import floor_plates
    from visarm_core.paths import config_dir
    from visarm_core.pipeline import PipelineParams, View, pipeline_from_params
    from visarm_core.scenario import dictionary_size, validate_scenario
    from visarm_core.sim_world import World
    from visarm_core.tracking import MarkerTracker

    d = {"name": "cold_start", "robot": robot, "duration_s": 60.0}
    if markers:  # its ids may pass 50: DICT_4X4_100's first 50 are DICT_4X4_50's
        d.update(markers=str(markers), marker_dictionary="DICT_4X4_100")
    s = validate_scenario(d, base_dir=config_dir().parent)  # a layout relative to the repo
    probe = World(s, markers=False)
    first = max(m.id for m in s.markers) + 1
    fixed = set(BASE_LINKS) | {probe.spec.base_link}
    carries = any(m.link in fixed for m in s.markers)  # a layout with its own base plates
    extra = [] if carries else floor_plates(probe, base_plates, base_plate_size_m, first)
    qs = collision_free_poses(probe, poses, seed)
    probe.close()
    s = s.replace(markers=list(s.markers) + extra)
    if first + len(extra) > dictionary_size(s.marker_dictionary):
        s = s.replace(marker_dictionary="DICT_4X4_100")  # its first 50 are DICT_4X4_50's
    world = World(s, markers=True, renderer="auto")
    cam = PinholeCamera.from_scenario(s.cameras[0])
    K = cam.K_rendered(world.renderer_name)
    noisy = PixelNoise(noise, np.random.default_rng(seed))
    rate = s.cameras[0].rate_hz
    rows = []
    try:
        for k, q in enumerate(qs):
            world.set_joint_positions(q)
            noisy.rng = np.random.default_rng([seed, k])  # a pose's frames: not the earlier's
            tracker = MarkerTracker(s.marker_dictionary, {m.id: m.size_m for m in s.markers}, K)
            pipe = pipeline_from_params(s, PipelineParams())
            t_wall, e, frame = 0.0, None, 0
            while t_wall <= within_s and e is None:
                img = noisy(world.render(cam))
                t0 = time.process_time()
                det = tracker.detect(img)
                corners = {i: d.corners for i, d in det.items()}
                views = {"cam0": View(K, corners, size=(cam.width, cam.height))}
                e = pipe.add_frame(frame / rate, views)
                t_wall += max(time.process_time() - t0, 1.0 / rate)
                frame = int(np.ceil(t_wall * rate))  # the newest frame when this one is done
            err = float(np.degrees(np.abs(e.q - q)).max()) if e is not None else None
            reasons = [t for lv, t in pipe.pop_log() if "cold start" in t]
            rows.append(
                {
                    "pose": k,
                    "q_deg": np.degrees(q).round(1).tolist(),
                    "estimated": e is not None,
                    "time_s": round(t_wall, 3),
                    "max_error_deg": None if err is None else round(err, 3),
                    "plates_seen": len(det),
                    "why_not": None if e is not None else (reasons[-1] if reasons else "no view"),
                    # decided by plates a twin fitting as well would show but the view lacks
                    "ruled_out": any("ruled out" in t for t in reasons),
                }
            )
            print(
                f"cold start pose {k + 1}/{len(qs)}: "
                + (
                    f"{err:.2f} deg in {t_wall:.2f} s"
                    if err is not None
                    else f"not converged ({rows[-1]['why_not']})"
                ),
                flush=True,
            )
    finally:
        world.close()
    ok = [
        r for r in rows if r["estimated"] and r["max_error_deg"] <= 1.0 and r["time_s"] <= within_s
    ]
    wrong = [r for r in rows if r["estimated"] and r["max_error_deg"] > 1.0]
    times = [r["time_s"] for r in rows if r["estimated"]]
    return {
        "robot": robot,
        "layout": str(markers) if markers else "default",
        "plates": sum(m.link not in fixed for m in s.markers),
        "poses": len(rows),
        "base_plates": sum(m.link in fixed for m in s.markers),
        "base_plate_size_m": base_plate_size_m,
        "within_s": within_s,
        "converged_pct": round(100.0 * len(ok) / max(len(rows), 1), 1),
        "wrong_converged": len(wrong),
        "decided_by_absence": sum(r["ruled_out"] for r in ok),
        "time_s_p50": round(float(np.median(times)), 3) if times else None,
        "time_s_max": round(float(np.max(times)), 3) if times else None,
        "rows": rows,
    }


# ---------------------------------------------------------------- the live graph
class Listener:
    """What a node hears of a run on the hardware interface: the stand-in's state (``gt``:
    stamp ns -> (q, qd)), estimates, frame stamps, the driver's commands, the graph's commands,
    the bridge's accepted count, contact and ground-truth events, ticks (there should be none).
    """

    def __init__(self, node, names: list[str], driver_topic: str):
        from diagnostic_msgs.msg import DiagnosticArray
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import CameraInfo, JointState
        from std_msgs.msg import Float64MultiArray, String

        from visarm_ros import topics
        from visarm_ros.codecs import decode_diagnostics, decode_event, joint_vector
        from visarm_ros.convert import stamp_ns

        self.node, self.names = node, names
        self.gt, self.est, self.frames, self.driver, self.cmds = {}, {}, [], [], []
        self.gt_events, self.contacts, self.ticks = [], [], 0
        self.diag: dict[str, tuple] = {}  # node -> its latest diagnostics (level, msg, values)
        self.bridge_status: list[
            tuple
        ] = []  # the bridge's diagnostics: (monotonic [s], msg, values)

        def on_gt(m):
            q, qd = joint_vector(m, names), joint_vector(m, names, "velocity")
            self.gt[stamp_ns(m.header.stamp)] = (q, qd)

        def on_diag(m):
            for name, lvl, msg, values in decode_diagnostics(m):
                self.diag[name] = (lvl, msg, values)
                if name == "arm_bridge" and "accepted_commands" in values:
                    self.bridge_status.append((time.monotonic(), msg, values))

        def on_tick(_m):
            self.ticks += 1

        def sub(cls, topic, cb, qos):
            node.create_subscription(cls, topic, cb, qos)

        sub(JointState, topics.GT_JOINTS, on_gt, topics.RELIABLE)
        sub(
            JointState,
            topics.ESTIMATE,
            lambda m: self.est.__setitem__(stamp_ns(m.header.stamp), joint_vector(m, names)),
            topics.RELIABLE,
        )
        sub(
            CameraInfo,
            topics.camera_info_topic("cam0"),
            lambda m: self.frames.append(stamp_ns(m.header.stamp)),
            topics.SENSOR,
        )
        sub(
            Float64MultiArray,
            driver_topic,
            lambda m: self.driver.append((time.monotonic(), np.asarray(m.data))),
            10,
        )
        sub(JointState, topics.JOINT_COMMANDS, lambda m: self.cmds.append(time.monotonic()), 100)
        sub(DiagnosticArray, topics.DIAGNOSTICS, on_diag, topics.RELIABLE)
        sub(String, topics.GT_EVENTS, lambda m: self.gt_events.append(decode_event(m)), 10)
        sub(String, topics.CONTACT_EVENTS, lambda m: self.contacts.append(decode_event(m)), 10)
        sub(Clock, topics.TICK, on_tick, topics.LATCHED)
        sub(Clock, topics.CLOCK_TOPIC, on_tick, topics.CLOCK)

    def census(self) -> str:
        """What was heard so far, for a failure's message: the counts, and every node's latest
        diagnostics (where a stalled pipeline stalled)."""
        lines = [
            f"heard: {len(self.frames)} frames, {len(self.est)} estimates, {len(self.gt)} "
            f"states, {len(self.cmds)} commands, {len(self.driver)} driver commands"
        ]
        for name, (lvl, msg, values) in sorted(self.diag.items()):
            lines.append(f"  {name}: {lvl} {msg} {values}")
        return "\n".join(lines)

    def bridge_count(self, key: str) -> list[tuple[float, int]]:
        """A cumulative count of the bridge's diagnostics over time: (monotonic [s], count)."""
        return [(t, int(v.get(key, 0))) for t, _, v in self.bridge_status]

    @property
    def accepted(self) -> list[tuple[float, int]]:
        """The commands the bridge accepted (cumulative, over time)."""
        return self.bridge_count("accepted_commands")

    @property
    def bridge_sent(self) -> list[tuple[float, int]]:
        """The commands the bridge sent its driver (cumulative, over time)."""
        return self.bridge_count("sent")

    @staticmethod
    def rate(series: list[tuple[float, int]], since: float) -> float:
        """The rate [1/s] a cumulative count of ``series`` grew at since ``since`` (monotonic)."""
        pts = [(t, n) for t, n in series if t >= since]
        if len(pts) < 2 or pts[-1][0] <= pts[0][0]:
            return 0.0
        return (pts[-1][1] - pts[0][1]) / (pts[-1][0] - pts[0][0])

    def commands_since(self, t0: float) -> np.ndarray:
        """The driver's commands received since ``t0`` (monotonic [s])."""
        return np.array([d for t, d in self.driver if t >= t0])

    def worst_rmse_deg(self) -> float | None:
        """The estimates' worst joint RMSE [deg] against the state of the same stamp."""
        keys = [k for k in self.est if k in self.gt]
        if not keys:
            return None
        e = np.array([self.est[k] - self.gt[k][0] for k in keys])
        return float(np.degrees(np.sqrt(np.mean(e**2, axis=0))).max())


class BenchNode:
    """This process's node on a run's domain (its own ROS context), spun by :meth:`spin`."""

    def __init__(self, env: dict):
        import rclpy

        from visarm_ros.executor import LeanExecutor

        for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "RMW_IMPLEMENTATION"):
            os.environ[k] = env[k]
        if "FASTRTPS_DEFAULT_PROFILES_FILE" in env:
            os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = env["FASTRTPS_DEFAULT_PROFILES_FILE"]
        self.rclpy, self.ctx = rclpy, rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=int(env["ROS_DOMAIN_ID"]))
        self.node = rclpy.create_node("visarm_bench_hardware", context=self.ctx)
        self.ex = LeanExecutor(context=self.ctx)
        self.ex.add_node(self.node)

    def spin(self, seconds: float, until=None, sup=None) -> bool:
        """Spin ``seconds`` [s] of wall time (or until ``until()``); False when a node died."""
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            if until is not None and until():
                return True
            if sup is not None and sup.poll() is not None:
                return False
            self.ex.spin_once(timeout_sec=0.02)
        return until is None

    def close(self) -> None:
        self.ex.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.ctx)


def _scenario(robot: str, camera_hz: float) -> dict:
    """The real-time scenario: the robot's default cell and camera (at ``camera_hz``),
    closed-loop kinematic control of a multi-joint sinusoid, a long duration (the stand-in runs
    until stopped)."""
    from visarm_core.scenario import as_dict, validate_scenario

    d = {
        "name": "hardware_bench",
        "robot": robot,
        "duration_s": 600.0,
        "seed": 5,
        "trajectory": {
            "type": "sinusoid",
            "amplitude_deg": [20, 10, 0, 15, 0, 0, 0],
            "period_s": [8, 6, 8, 5, 8, 8, 8],
        },
        # the real-time pipeline's latency on this machine is 0.1-0.3 s: estimates that old
        # still steer (the default 0.1 s holds the arm whenever the pipeline is late)
        "controller": {"mode": "kinematic", "stale_timeout_s": 0.5},
    }
    cam = as_dict(validate_scenario(d).cameras[0])
    d["cameras"] = [{**cam, "rate_hz": float(camera_hz)}]
    return d


def lockstep_reference(scen: Path, duration_s: float, out: Path) -> float | None:
    """Worst joint estimation RMSE [deg] of the scenario in lockstep (``visarm run``)."""
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "visarm_bringup",
            "run",
            str(scen),
            "--duration",
            str(duration_s),
            "--metrics",
            str(out),
            "--quiet",
        ],
        capture_output=True,
        text=True,
    )
    if r.returncode != 0:
        raise RuntimeError(f"visarm run failed:\n{r.stdout[-1500:]}{r.stderr[-1500:]}")
    rmse = json.loads(out.read_text())["estimation"]["joint_rmse_deg"]
    return float(max(rmse)) if rmse else None


def live_bench(robot: str, camera_hz: float, measure_s: float, tmp: Path) -> dict:
    """The real-time, watchdog and refused figures of the module docstring."""
    import yaml
    from sensor_msgs.msg import JointState

    from visarm_bringup.launch import load_nodeset, nodeset_path, prepare, start_nodes
    from visarm_bringup.supervisor import Supervisor
    from visarm_core.authority import load_authority
    from visarm_core.robots import get_robot
    from visarm_core.scenario import validate_scenario
    from visarm_ros import topics
    from visarm_ros.codecs import sign_command
    from visarm_ros.convert import joint_state

    d = _scenario(robot, camera_hz)
    s = validate_scenario(d)
    scen = tmp / "hardware_bench.yaml"
    scen.write_text(yaml.safe_dump(d))
    spec = get_robot(robot)
    names = list(spec.joint_names)
    nodes = [n for n in load_nodeset(nodeset_path("hardware_sim")) if n["name"] != "recorder"]
    run = prepare("bench", s, nodes, None, None, False, "continue", False)
    sup = Supervisor(run.env, quiet=True, log_file=run.run_dir / "nodes.log")
    bn = BenchNode(run.env)
    listener = Listener(bn.node, names, "/forward_position_controller/commands")
    authority = load_authority(str(run.scenario_file.parent / "command.key"))
    out: dict = {"camera_hz": camera_hz, "logs": str(run.run_dir / "nodes.log")}
    try:
        start_nodes(sup, nodes, run.params_file)
        if not bn.spin(240, lambda: len(listener.est) >= 30, sup):
            raise RuntimeError(f"no estimates (logs: {run.run_dir / 'nodes.log'})")
        first = min(listener.est)
        t0 = time.monotonic()
        bn.spin(measure_s)
        frames = [f for f in listener.frames if f >= first]
        est = [f for f in frames if f in listener.est]
        rate = Listener.rate(listener.accepted, t0)
        out["realtime"] = {
            "measured_s": measure_s,
            "frames": len(frames),
            "frames_estimated_pct": round(100.0 * len(est) / max(len(frames), 1), 1),
            "worst_joint_rmse_deg": listener.worst_rmse_deg(),
            # the scenario's time [s] of the newest estimate (stamps are on the wall clock's
            # epoch: from the first state heard, the start within discovery's delay):
            # lockstep's reference runs as far, the same stretch of the motion
            "estimated_until_s": round((max(listener.est) - min(listener.gt)) * 1e-9, 3),
            "commands_at_bridge_hz": round(rate, 1),
            "commands_sent_hz": round(
                len([t for t in listener.cmds if t >= t0]) / (time.monotonic() - t0), 1
            ),
            "command_rate_pct": round(100.0 * rate / s.controller.rate_hz, 1),
        }
        print(f"real time: {out['realtime']}", flush=True)
        # the watchdog: the controller dies, the bridge holds its last target
        ctl = next(c for c in sup.children if c.name == "controller")
        os.kill(ctl.proc.pid, signal.SIGKILL)
        ctl.proc.wait(10)
        sup.children.remove(ctl)
        t_kill = time.monotonic()
        bn.spin(2.0)
        last_cmd = max(t for t in listener.cmds if t <= t_kill + 0.5)
        outs = [(t, q) for t, q in listener.driver if t >= last_cmd - 0.05]
        changes = [t for (t, q), (_, p) in zip(outs[1:], outs[:-1]) if np.abs(q - p).max() > 0]
        out["watchdog"] = {
            "watchdog_timeout_s": WATCHDOG_S,
            "hold_after_s": round(max(max(changes) - last_cmd, 0.0), 3) if changes else 0.0,
        }
        print(f"watchdog: {out['watchdog']}", flush=True)
        # refused: a fuzzed command set against the held arm
        pub = bn.node.create_publisher(JointState, topics.JOINT_COMMANDS, 100)
        bn.spin(1.0, lambda: pub.get_subscription_count() > 0)
        k_fuzz = max(listener.gt)
        q_held = listener.gt[k_fuzz][0].copy()
        n = len(names)
        fuzz = []
        for k in range(20):
            fuzz += [
                ("nan", np.r_[np.nan, q_held[1:]], True),
                ("inf", np.r_[q_held[:-1], np.inf], True),
                ("wrong_length", q_held[: n - 1], True),
                ("out_of_limits", spec.upper + 0.2, True),
                ("huge_jump", q_held + 1.0, True),
                ("second_publisher", q_held + 0.05, False),
            ]
        t_fuzz = time.monotonic()
        sent = {}
        for i, (kind, q, signed) in enumerate(fuzz):
            stamp = 1e6 + i * 0.01
            m = joint_state(names, stamp, position=q)
            pub.publish(sign_command(m, authority) if signed else m)
            sent[kind] = sent.get(kind, 0) + 1
            bn.spin(0.01)
        bn.spin(1.0)
        gt_after = [q for k, (q, _) in listener.gt.items() if k > k_fuzz]
        moved = max(float(np.degrees(np.abs(q - q_held)).max()) for q in gt_after)
        drv = [q for t, q in listener.driver if t >= t_fuzz]
        drv_moved = max((float(np.degrees(np.abs(q - drv[0])).max()) for q in drv), default=0.0)
        out["refused"] = {
            "commands": sent,
            "motion_deg": round(max(moved, drv_moved), 4),
            "arm_motion_deg": round(moved, 4),
            "bridge_output_change_deg": round(drv_moved, 4),
        }
        print(f"refused: {out['refused']}", flush=True)
    finally:
        bn.close()
        sup.stop_all()
        if run.lock:
            run.lock.release()
    out["scenario_file"] = str(scen)
    return out


def run_hardware_bench(
    quick: bool,
    json_path: Path | None,
    md_path: Path | None,
    robot: str = "iiwa",
    poses: int = 50,
    seed: int = 0,
    base_plates: int = 4,
    base_plate_size_m: float = 0.12,
    layouts: tuple = (),
    within_s: float = 0.5,
    pixel_noise: float = 2.0,
    camera_hz: float = 30.0,
    measure_s: float = 30.0,
    lockstep_s: float = 10.0,
    live_runs: int = 3,
) -> dict:
    """The figures of the module docstring; ``quick``: 8 poses, one real-time run of 10 s, 4 s
    of lockstep; ``layouts``: layout files whose cold start is measured beside the default's;
    ``live_runs``: real-time runs (each with its watchdog and refused commands), the worst of
    them reported (a real-time run is not deterministic: its figures spread from run to run)."""
    t0 = time.monotonic()
    report = {
        "date": time.strftime("%Y-%m-%d %H:%M"),
        "quick": quick,
        "machine": {"cpus": os.cpu_count()},
    }
    n = 8 if quick else poses
    args = (robot, n, seed, base_plates, within_s, pixel_noise, base_plate_size_m)
    report["cold_start"] = cold_start_bench(*args)
    report["cold_start_layouts"] = [cold_start_bench(*args, markers=m) for m in layouts]
    runs, refs = [], {}
    with tempfile.TemporaryDirectory(prefix="visarm_bench_hardware_") as tmp:
        tmp = Path(tmp)
        for k in range(1 if quick else live_runs):
            (tmp / str(k)).mkdir()
            live = live_bench(robot, camera_hz, 10.0 if quick else measure_s, tmp / str(k))
            # the same scenario in lockstep up to the same time: the motion the real-time
            # estimates saw, not only its start (the error differs along the motion)
            rt = live["realtime"]
            ref_s = max(4.0 if quick else lockstep_s, float(np.ceil(rt["estimated_until_s"])))
            if ref_s not in refs:  # deterministic: one run per span
                refs[ref_s] = lockstep_reference(
                    Path(live["scenario_file"]), ref_s, tmp / f"lockstep_{ref_s:g}.json"
                )
            ref = refs[ref_s]
            rt["lockstep_worst_joint_rmse_deg"], rt["lockstep_s"] = ref, ref_s
            rt["worst_joint_ratio"] = (
                round(rt["worst_joint_rmse_deg"] / ref, 2)
                if ref and rt["worst_joint_rmse_deg"]
                else None
            )
            print(f"real-time run {k + 1}: ratio {rt['worst_joint_ratio']}x", flush=True)
            runs.append(live)
    report.update(worst_of(runs))
    report["wall_s"] = round(time.monotonic() - t0, 1)
    return write_report(report, markdown(report), json_path, md_path)


def worst_of(runs: list[dict]) -> dict:
    """The live runs' figures, each the worst over the runs (the fewest frames estimated and
    commands, the largest error ratio, hold and motion), with every run's beside them
    (``runs``) and the ratio's median."""
    rts = [r["realtime"] for r in runs]
    ratios = [x["worst_joint_ratio"] for x in rts if x["worst_joint_ratio"] is not None]
    worst = max(rts, key=lambda x: x["worst_joint_ratio"] or float("inf"))
    realtime = {
        **worst,
        "frames_estimated_pct": min(x["frames_estimated_pct"] for x in rts),
        "command_rate_pct": min(x["command_rate_pct"] for x in rts),
        "commands_at_bridge_hz": min(x["commands_at_bridge_hz"] for x in rts),
        "worst_joint_ratio_median": float(np.median(ratios)) if ratios else None,
        "runs": rts,
    }
    watchdog = max((r["watchdog"] for r in runs), key=lambda w: w["hold_after_s"])
    refused = max((r["refused"] for r in runs), key=lambda f: f["motion_deg"])
    return {
        "camera_hz": runs[0]["camera_hz"],
        "realtime": realtime,
        "watchdog": {**watchdog, "runs": [r["watchdog"]["hold_after_s"] for r in runs]},
        "refused": {**refused, "runs": [r["refused"]["motion_deg"] for r in runs]},
        "logs": [r["logs"] for r in runs],
    }


def _why(text: str) -> str:
    """The kind of a cold start's failure, for the summary."""
    for needle, kind in (
        ("ambiguous", "ambiguous (two poses fit the view)"),
        ("not observable", "a joint not observable in the view"),
        ("known only to", "a joint known too loosely from the view"),
        ("no fit", "no start reached a fit"),
        ("base plate", "no base plate seen"),
        ("marker", "too few plates seen"),
    ):
        if needle in text:
            return kind
    return "no estimate"


def _not_converged(cs: dict) -> str:
    """Why the cold starts that did not converge did not, counted."""
    why: dict = {}
    for x in cs["rows"]:
        if not x["estimated"]:
            key = _why(x["why_not"] or "")
        elif x["time_s"] > cs["within_s"] and x["max_error_deg"] <= 1.0:
            key = f"an estimate after {cs['within_s']} s"
        else:
            continue
        why[key] = why.get(key, 0) + 1
    return ", ".join(f"{k}: {v}" for k, v in sorted(why.items())) or "none"


def markdown(r: dict) -> str:
    """The report's tables."""
    cs, rt, wd, rf = r["cold_start"], r["realtime"], r["watchdog"], r["refused"]
    each = rt.get("runs", [])
    n_runs = f", the worst of {len(each)} runs" if len(each) > 1 else ""
    ratios = ", ".join(f"{x['worst_joint_ratio']}x" for x in each)
    spread = (
        f" (every run: {ratios}; median {rt['worst_joint_ratio_median']}x)"
        if len(each) > 1
        else ""
    )
    lines = [
        f"# visarm bench hardware ({r['date']}{', quick' if r['quick'] else ''})",
        "",
        f"{r['machine']['cpus']} CPUs, {r['wall_s']} s.",
        "",
        "| figure | value | target |",
        "|---|---|---|",
        f"| cold start: converged within 1 deg, within {cs['within_s']} s | "
        f"{cs['converged_pct']} % of {cs['poses']} poses | >= 95 % |",
        f"| cold start: wrong answers reported as converged | {cs['wrong_converged']} | 0 |",
        f"| cold start: time to the estimate p50 / max | {cs['time_s_p50']} / "
        f"{cs['time_s_max']} s | <= {cs['within_s']} s |",
        f"| real time ({r['camera_hz']:g} Hz camera): frames estimated{n_runs} | "
        f"{rt['frames_estimated_pct']} % (of {rt['frames']} in the worst-ratio run) | >= 98 % |",
        f"| real time: worst joint RMSE / lockstep (the first {rt.get('lockstep_s', '?')} s of "
        f"the scenario){n_runs} | {rt['worst_joint_rmse_deg']:.3f} / "
        f"{rt['lockstep_worst_joint_rmse_deg']:.3f} deg = {rt['worst_joint_ratio']}x{spread} "
        "| <= 1.5x |",
        f"| commands at the bridge{n_runs} | {rt['commands_at_bridge_hz']} Hz = "
        f"{rt['command_rate_pct']} % of rate_hz | >= 95 % |",
        f"| watchdog: hold after the last command{n_runs} | {wd['hold_after_s']} s | <= "
        f"{wd['watchdog_timeout_s']} s + one tick |",
        f"| refused commands: motion{n_runs} | {rf['motion_deg']} deg over "
        f"{sum(rf['commands'].values())} | 0 |",
        "",
        f"Cold start: {cs['robot']}, the default layout ({cs.get('plates', '?')} plates) plus "
        f"{cs['base_plates']} plates of {cs.get('base_plate_size_m', '?')} m on the floor "
        "around the base, one camera, poses uniform within the limits (collision-free). "
        f"Decided by the plates a twin fitting as well would show but the view lacks: "
        f"{cs.get('decided_by_absence', '?')} of the converged. Not "
        f"converged: {_not_converged(cs)}.",
        "",
    ]
    if r.get("cold_start_layouts"):
        lines += [
            "The same cold start with other layouts:",
            "",
            "| layout | plates | base plates | converged | of them decided by absent plates | "
            "wrong | time p50 / max [s] | not converged |",
            "|---|---|---|---|---|---|---|---|",
        ]
        lines += [
            f"| {c['layout']} | {c['plates']} | {c['base_plates']} | {c['converged_pct']} % | "
            f"{c.get('decided_by_absence', '?')} | {c['wrong_converged']} "
            f"| {c['time_s_p50']} / {c['time_s_max']} | {_not_converged(c)} |"
            for c in r["cold_start_layouts"]
        ]
        lines.append("")
    return "\n".join(lines)
