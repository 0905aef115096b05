"""The ``visarm`` command line.

    visarm run SCENARIO.yaml [--duration S] [--record BAG.mcap [--no-images]] [--metrics
    OUT.json] [--seed N] visarm up [SCENARIO.yaml] [--nodes a,b,...] [--params FILE]
    [--lockstep] visarm check SCENARIO.yaml ...      validate scenario files visarm topics
    print the topic table visarm bench estimation|contact|constraints|task|control [--quick]
    the benchmarks visarm replay BAG.mcap [--method M] [--set NAME=VALUE] [--metrics OUT.json]
    [--plots DIR] visarm play BAG.mcap [--rate R] [--loop] [--start-offset S] [--topics a,b]
    [--remap old:=new] visarm markers suggest ROBOT --scenario S.yaml --count N --out L.yaml
    [--cameras shell] visarm markers check L.yaml --scenario S.yaml      predicted per-joint
    error, home views (PNG) visarm markers print L.yaml --out plates.pdf       printable plates
    at true scale

Exit codes: 0 success, 1 a node failed or the run timed out, 2 bad input
(scenario, arguments), 130 interrupted.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path

import yaml

from visarm_core.paths import default_scenario
from visarm_core.robots import RobotError
from visarm_core.scenario import ScenarioError, dump_scenario, load_scenario

from .markers_cli import MarkersUsageError
from .params import ParamsError, load_params, node_params, write_params
from .supervisor import Supervisor, ros_environment

NODESETS = Path(__file__).parent / "nodesets"


class UsageError(Exception):
    """A user mistake: printed as one line, exit code 2."""


def load_nodeset(path: Path) -> list[dict]:
    """Nodes of a node-set YAML (``nodes: [{name, module, lockstep, sim_time}]``)."""
    try:
        with open(path) as f:
            d = yaml.safe_load(f) or {}
    except FileNotFoundError:
        raise UsageError(f"{path}: node-set file not found") from None
    nodes = d.get("nodes")
    if not isinstance(nodes, list) or not nodes:
        raise UsageError(f"{path}: expected 'nodes:' with a list of nodes")
    for i, n in enumerate(nodes):
        if not isinstance(n, dict) or not {"name", "module"} <= set(n):
            raise UsageError(f"{path}: nodes[{i}]: needs 'name' and 'module'")
        unknown = set(n) - {"name", "module", "lockstep", "sim_time"}
        if unknown:
            raise UsageError(f"{path}: nodes[{i}]: unknown key(s) {sorted(unknown)}")
    return nodes


def plan(
    nodes: list[dict],
    scenario_path: Path,
    base_params: dict,
    lockstep: bool,
    end_action: str,
    bag: Path | None,
    images: bool,
) -> dict:
    """Per-node parameters of one bring-up."""
    names = [n["name"] for n in nodes]
    participants = [n["name"] for n in nodes if n.get("lockstep") and lockstep]
    params = {}
    for n in nodes:
        p = node_params(base_params, n["name"])
        p["scenario"] = str(scenario_path)
        p["use_sim_time"] = bool(n.get("sim_time", True))
        if n["name"] == "sim_hardware":
            p.update(
                lockstep=lockstep,
                end_action=end_action,
                participants=participants or [""],
                observers=[x for x in ("recorder",) if x in names and lockstep] or [""],
            )
        elif n["name"] == "controller":
            p.update(lockstep=n["name"] in participants, explorer="constraint_explorer" in names)
        elif (
            n["name"] == "recorder"
        ):  # the bag keeps the run's parameters (params.yaml beside the scenario)
            p.update(
                path=str(bag),
                images=images,
                params_file=str(Path(scenario_path).parent / "params.yaml"),
            )
        else:
            p["lockstep"] = n["name"] in participants
        params[n["name"]] = p
    return params


def start_nodes(sup: Supervisor, nodes: list[dict], params_file: Path) -> None:
    for n in nodes:
        sup.start(
            n["name"],
            [
                sys.executable,
                "-m",
                n["module"],
                "--ros-args",
                "-r",
                f"__node:={n['name']}",
                "--params-file",
                str(params_file),
            ],
        )


def _install_signal_stop() -> threading.Event:
    stop = threading.Event()

    def handler(signum, frame):
        stop.set()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    return stop


def cmd_run(a) -> int:
    overrides = {}
    if a.duration is not None:
        overrides["duration_s"] = a.duration
    if a.seed is not None:
        overrides["seed"] = a.seed
    scenario = load_scenario(a.scenario, overrides)
    nodes = load_nodeset(Path(a.nodeset) if a.nodeset else NODESETS / "default.yaml")
    for w in view_warnings(scenario, a.scenario):
        print(f"warning: {w}", file=sys.stderr, flush=True)
    run_dir = Path(tempfile.mkdtemp(prefix=f"visarm_run_{scenario['name']}_"))
    scen_file = run_dir / "scenario.yaml"
    dump_scenario(scenario, scen_file)
    bag = Path(a.record).resolve() if a.record else run_dir / "run.mcap"
    if a.record and bag.exists():
        bag.unlink()
    params = plan(
        nodes,
        scen_file,
        load_params(Path(a.params) if a.params else None),
        lockstep=True,
        end_action="exit",
        bag=bag,
        images=bool(a.record) and not a.no_images,
    )
    if a.renderer:
        params.setdefault("camera_sim", {})["renderer"] = a.renderer
    params_file = run_dir / "params.yaml"
    write_params(params, params_file)
    env, lock = ros_environment()
    print(
        f"visarm run: scenario '{scenario['name']}' ({scenario['robot']}, "
        f"{scenario['duration_s']} s, "
        f"seed {scenario['seed']}), ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}, logs in {run_dir}",
        flush=True,
    )
    stop = _install_signal_stop()
    sup = Supervisor(env, quiet=a.quiet, log_file=run_dir / "nodes.log")
    t0 = time.monotonic()
    code = 0
    try:
        start_nodes(sup, nodes, params_file)
        timeout = a.timeout if a.timeout else max(300.0, 30.0 * scenario["duration_s"])
        rc = sup.wait_for_exit("sim_hardware", timeout=timeout, stop=stop)
        if rc is not None and teardown_hang("sim_hardware", rc):
            print(
                "warning: sim_hardware's DDS teardown hung after the scenario ended; its "
                "watchdog ended it",
                file=sys.stderr,
            )
            rc = 0
        if rc == 0:
            time.sleep(a.drain)  # let the recorder receive the last messages in flight
        if stop.is_set():
            print("visarm run: interrupted, stopping nodes", flush=True)
            code = 130
        elif rc is None and sup.failed:
            name, c = sup.failed[0]
            print(
                f"error: node '{name}' exited with code {c} before the scenario ended (log: "
                f"{run_dir / 'nodes.log'})",
                file=sys.stderr,
                flush=True,
            )
            code = 1
        elif rc is None:
            print(
                f"error: scenario did not finish within {timeout:.0f} s wall time", file=sys.stderr
            )
            code = 1
        elif rc != 0:
            print(f"error: node 'sim_hardware' exited with code {rc}", file=sys.stderr)
            code = 1
    finally:
        codes = sup.stop_all()
        if lock:
            lock.release()
    wall = time.monotonic() - t0
    bad = {
        n: c
        for n, c in codes.items()
        if c not in (0, None) and not (code and n != "sim_hardware" and c < 0)
    }
    if code == 0:
        hung = {n: c for n, c in bad.items() if teardown_hang(n, c)}
        for n, c in hung.items():
            how = "its teardown watchdog ended it" if c == -signal.SIGALRM else "killed"
            print(
                f"warning: {n} hung after the scenario was complete ({how}; stacks in "
                f"{run_dir / 'nodes.log'}); "
                "its outputs were recorded",
                file=sys.stderr,
            )
        bad = {n: c for n, c in bad.items() if n not in hung}
    if code == 0 and bad:
        print(
            "error: node(s) did not exit cleanly: "
            + ", ".join(f"{n} (exit {c})" for n, c in bad.items()),
            file=sys.stderr,
        )
        code = 1
    if code != 0:
        return code
    from .metrics_io import metrics_from_bag

    m = metrics_from_bag(bag, scenario)
    m["wall_time_s"] = round(wall, 2)
    m["real_time_factor"] = round(scenario["duration_s"] / wall, 3)
    if a.metrics:
        Path(a.metrics).parent.mkdir(parents=True, exist_ok=True)
        Path(a.metrics).write_text(json.dumps(m, indent=2) + "\n")
    print(summary(m, bag if a.record else None, a.metrics), flush=True)
    return 0


def summary(m: dict, bag, metrics_path) -> str:
    tr = m["tracking"]
    lines = [
        f"visarm run: '{m['scenario']}' done: {m['duration_s']} s simulated in "
        f"{m['wall_time_s']} s "
        f"(real-time factor {m['real_time_factor']})",
        "  tracking joint RMSE [deg]: "
        + " ".join(f"{x:.3f}" for x in tr["joint_rmse_deg"])
        + (
            f", final end-effector error {1000 * tr['ee_final_error_m']:.1f} mm"
            if tr.get("ee_final_error_m") is not None
            else ""
        ),
    ]
    es = m.get("estimation", {})
    if es.get("joint_rmse_deg"):
        lines.append(
            "  estimation joint RMSE [deg]: "
            + " ".join(f"{x:.3f}" for x in es["joint_rmse_deg"])
            + f" ({es['frames_with_estimate']}/{es['frames']} frames, latency p50 "
            f"{es['latency_ms']['p50']} ms)"
        )
    if es.get("frames") and not es.get("frames_with_estimate"):
        lines.append(
            "  WARNING: no estimate at all: the cameras never calibrated or never saw "
            "enough markers "
            "(see the warnings above; `visarm markers check` shows what each camera "
            "sees)"
        )
    elif es.get("lost_s", 0) > 0.2:
        lines.append(
            f"  WARNING: estimates lost for {es['lost_s']:.1f} s in total, longest gap "
            f"{es['longest_gap_s']:.1f} s from t = {es['longest_gap_from_s']:.1f} s "
            "(the controller held)"
        )
    for name, c in m["cameras"].items():
        lines.append(
            f"  camera {name}: {c['frames']}/{c['frames_expected']} frames, "
            f"{c['rate_hz_measured']} Hz (sim time)"
        )
    lines.append(
        f"  commands: {m['sim']['accepted_commands']} accepted, "
        f"{m['sim']['rejected_commands']} rejected; "
        f"events: {len(m['events'])}"
    )
    c = m.get("contacts")
    if c and (c["events_s"] or c["detections_s"]):
        lines.append(
            f"  contacts: {c['detected']}/{len(c['events_s'])} detected, "
            f"{c['false_positives']} false "
            f"positive(s), median latency {c['latency_ms_median']} ms"
        )
    if bag:
        lines.append(f"  bag: {bag}")
    if metrics_path:
        lines.append(f"  metrics: {metrics_path}")
    return "\n".join(lines)


def cmd_up(a) -> int:
    scen_path = Path(a.scenario) if a.scenario else default_scenario()
    scenario = load_scenario(scen_path)
    nodes = load_nodeset(Path(a.nodeset) if a.nodeset else NODESETS / "default.yaml")
    if a.nodes:
        want = [x.strip() for x in a.nodes.split(",") if x.strip()]
        known = [n["name"] for n in nodes]
        unknown = [w for w in want if w not in known]
        if unknown:
            raise UsageError(f"unknown node(s) {unknown} (node set has: {', '.join(known)})")
        nodes = [n for n in nodes if n["name"] in want]
    elif not a.record:
        nodes = [n for n in nodes if n["name"] != "recorder"]
    run_dir = Path(tempfile.mkdtemp(prefix=f"visarm_up_{scenario['name']}_"))
    scen_file = run_dir / "scenario.yaml"
    dump_scenario(scenario, scen_file)
    bag = Path(a.record).resolve() if a.record else run_dir / "up.mcap"
    params = plan(
        nodes,
        scen_file,
        load_params(Path(a.params) if a.params else None),
        lockstep=a.lockstep,
        end_action="continue",
        bag=bag,
        images=True,
    )
    params_file = run_dir / "params.yaml"
    write_params(params, params_file)
    env, lock = ros_environment()
    print(
        f"visarm up: {', '.join(n['name'] for n in nodes)} on scenario '{scenario['name']}', "
        f"ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']} ({'lockstep' if a.lockstep else 'real time'}), "
        f"logs in {run_dir}; Ctrl-C to stop",
        flush=True,
    )
    stop = _install_signal_stop()
    sup = Supervisor(env, quiet=a.quiet, log_file=run_dir / "nodes.log")
    code = 0
    try:
        start_nodes(sup, nodes, params_file)
        dead = sup.wait_any(stop)
        if dead is not None:
            print(
                f"error: node '{dead.name}' exited with code {dead.proc.returncode}; stopping "
                "the rest",
                file=sys.stderr,
                flush=True,
            )
            code = 1
    finally:
        sup.stop_all()
        if lock:
            lock.release()
    print("visarm up: all nodes stopped", flush=True)
    return code


def view_warnings(s: dict, source: str) -> list[str]:
    """What each camera will see, predicted before a run: one line per problem, with the fix."""
    from visarm_core.layout import predict_layout, view_problems

    if not s["markers"]:
        return ["the scenario has no markers: no camera can calibrate"]
    pred, _ = predict_layout(s)
    return view_problems(s, pred, source)


def cmd_check(a) -> int:
    bad = 0
    for p in a.scenarios:
        s = load_scenario(p)
        problems = view_warnings(s, p)
        print(
            f"{p}: {'ok' if not problems else 'valid, with warnings'} ({s['name']}, "
            f"{s['robot']}, "
            f"{s['duration_s']} s, {len(s['cameras'])} camera(s), {len(s['markers'])} markers)"
        )
        for w in problems:
            print(f"  warning: {w}")
        bad += bool(problems)
    return 0


def cmd_topics(a) -> int:
    from visarm_ros.topics import markdown_table

    print(markdown_table())
    return 0


def teardown_hang(name: str, code: int) -> bool:
    """Did ``name`` hang only after its work was done? -SIGALRM: its teardown watchdog ended it
    (armed once its outputs are written, see visarm_ros.node_main) — any node. -SIGKILL while
    the supervisor stopped a *completed* run: a pipeline node that ignored SIGINT and SIGTERM;
    its outputs were already recorded (not the recorder: its bag would be incomplete; not the
    simulator: it ends by itself)."""
    if code == -signal.SIGALRM:
        return True
    return name not in ("recorder", "sim_hardware") and code == -signal.SIGKILL


def cmd_bench(a) -> int:
    from .bench import RESULTS

    stem = f"{a.what}_quick" if a.quick else a.what
    out = (
        Path(a.json) if a.json else RESULTS / f"{stem}.json",
        Path(a.report) if a.report else RESULTS / f"{stem}.md",
    )
    if a.what == "estimation":
        from .bench import run_estimation_bench

        run_estimation_bench(a.quick, *out, closed=not a.no_closed_loop)
    elif a.what == "constraints":
        from .bench_constraints import run_constraints_bench

        run_constraints_bench(a.quick, *out)
    elif a.what == "contact":
        from .bench_contact import run_contact_bench

        run_contact_bench(a.quick, *out)
    elif a.what == "task":
        from .bench_constraints import run_task_bench

        run_task_bench(a.quick, *out)
    elif a.what == "control":
        from .bench_control import run_control_bench

        run_control_bench(a.quick, *out)
    elif a.what == "push_placements":
        from .bench_contact import run_push_placements

        run_push_placements(2 if a.quick else (a.placements or 5), *out)
    elif a.what == "placements":
        from .bench import run_placement_bench

        a.placements = a.placements or 20
        if a.placements < 1:
            raise UsageError(f"--placements must be >= 1, got {a.placements}")
        try:
            ncams = tuple(int(x) for x in a.cameras.split(","))
        except ValueError:
            raise UsageError(f"--cameras expects e.g. 1,2, got '{a.cameras}'") from None
        run_placement_bench(
            [r for r in a.robots.split(",") if r],
            a.placements,
            a.quick,
            *out,
            ncams=ncams,
            seed=a.placement_seed,
        )
    else:
        raise UsageError(f"unknown benchmark '{a.what}'")
    return 0


def cmd_replay(a) -> int:
    from visarm_core.bag import BagError

    from .replay import plot, replay

    overrides = {}
    for item in a.set or []:
        name, eq, value = item.partition("=")
        if not eq or not name:
            raise UsageError(f"--set expects NAME=VALUE, got '{item}'")
        overrides[name] = value
    if a.method:
        overrides["state_estimator.method"] = a.method
    if a.corner_offset is not None:
        overrides["corner_offset_px"] = a.corner_offset
    try:
        metrics, series = replay(Path(a.bag), a.scenario, overrides)
    except BagError as e:
        raise UsageError(str(e)) from None
    if a.metrics:
        Path(a.metrics).write_text(json.dumps(metrics, indent=2) + "\n")
    if a.plots and len(series["t"]):
        for p in plot(series, Path(a.plots)):
            print(f"  plot: {p}")
    e = metrics["estimation"]
    print(
        f"visarm replay: {metrics['scenario']} ({metrics['method']}): "
        f"{e['frames_with_estimate']}/{e['frames']} "
        "frames estimated; joint RMSE [deg]: " + " ".join(f"{x:.3f}" for x in e["joint_rmse_deg"])
    )
    c = metrics.get("contacts")
    if c:
        print(
            f"  contacts: {c['detected']}/{c['detected'] + c['missed']} events detected, "
            f"{c['false_positives']} false positive(s), detections at "
            + (", ".join(f"{t:.2f}" for t in c["detections_s"]) or "-")
            + " s (live run: "
            + (", ".join(f"{t:.2f}" for t in c["live_detections_s"]) or "-")
            + ")"
        )
    if metrics.get("bag_damage"):
        print(f"error: {metrics['bag_damage']}", file=sys.stderr)
        return 2
    return 0


def cmd_play(a) -> int:
    import rclpy

    from visarm_core.bag import BagError

    from .play import play

    remap = {}
    for r in a.remap or []:
        if ":=" not in r:
            raise UsageError(f"--remap expects old:=new, got '{r}'")
        old, new = r.split(":=", 1)
        remap[old] = new
    env, lock = ros_environment()
    import os

    for k in (
        "ROS_DOMAIN_ID",
        "ROS_AUTOMATIC_DISCOVERY_RANGE",
        "RMW_IMPLEMENTATION",
        "FASTRTPS_DEFAULT_PROFILES_FILE",
    ):
        os.environ[k] = env[k]
    print(
        f"visarm play: {a.bag} on ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']} at rate {a.rate}",
        flush=True,
    )
    stop = _install_signal_stop()
    rclpy.init(args=[], signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    try:
        play(
            Path(a.bag),
            a.rate,
            a.loop,
            a.start_offset,
            [t for t in (a.topics or "").split(",") if t] or None,
            remap,
            stop,
            wait_s=a.wait,
        )
    except BagError as e:
        raise UsageError(str(e)) from None
    finally:
        rclpy.try_shutdown()
        if lock:
            lock.release()
    return 130 if stop.is_set() else 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="visarm", description="visarm: camera-based control of arms without joint encoders"
    )
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser(
        "run", help="bring up the node set, run a scenario to its end, stop cleanly"
    )
    r.add_argument("scenario")
    r.add_argument("--duration", type=float, help="override duration_s [s]")
    r.add_argument("--seed", type=int, help="override the scenario seed")
    r.add_argument(
        "--record", metavar="BAG.mcap", help="record every topic (images and ground truth) to MCAP"
    )
    r.add_argument(
        "--no-images",
        action="store_true",
        help="record without the camera streams (small bags: estimates, contacts, ground truth)",
    )
    r.add_argument("--metrics", metavar="OUT.json", help="write the run metrics as JSON")
    r.add_argument(
        "--params", metavar="FILE", help="node parameter file (default config/params/default.yaml)"
    )
    r.add_argument(
        "--nodeset", metavar="FILE", help="node-set file (default: bringup nodesets/default.yaml)"
    )
    r.add_argument("--renderer", choices=("auto", "egl", "tiny"), help="camera renderer")
    r.add_argument("--timeout", type=float, help="wall-time limit [s]")
    r.add_argument(
        "--drain", type=float, default=0.5, help="wait after the scenario ends before stopping [s]"
    )
    r.add_argument("--quiet", action="store_true", help="only warnings and errors from the nodes")
    r.set_defaults(func=cmd_run)
    u = sub.add_parser("up", help="bring up (a subset of) the node set until Ctrl-C")
    u.add_argument("scenario", nargs="?")
    u.add_argument("--nodes", help="comma-separated subset, e.g. sim_hardware,camera_sim")
    u.add_argument("--params", metavar="FILE")
    u.add_argument("--nodeset", metavar="FILE")
    u.add_argument("--record", metavar="BAG.mcap", help="also run the recorder")
    u.add_argument("--lockstep", action="store_true", help="lockstep instead of real time")
    u.add_argument("--quiet", action="store_true")
    u.set_defaults(func=cmd_up)
    c = sub.add_parser("check", help="validate scenario files")
    c.add_argument("scenarios", nargs="+")
    c.set_defaults(func=cmd_check)
    rp = sub.add_parser("replay", help="run tracker + estimator offline on a recorded bag")
    rp.add_argument("bag")
    rp.add_argument("--scenario", help="scenario file (default: the one stored in the bag)")
    rp.add_argument(
        "--method",
        choices=("reprojection", "full", "chained"),
        help="estimator (default: the live run's)",
    )
    rp.add_argument(
        "--corner-offset",
        type=float,
        help="tracker corner bias correction [px] (default: the live run's)",
    )
    rp.add_argument(
        "--set",
        action="append",
        metavar="NAME=VALUE",
        help="override a state_estimator / contact_detector / marker_tracker "
        "parameter "
        "(e.g. --set k_contact=8 --set huber_px=3); repeatable",
    )
    rp.add_argument("--metrics", metavar="OUT.json")
    rp.add_argument("--plots", metavar="DIR", help="write PNG plots here")
    rp.set_defaults(func=cmd_replay)
    pl = sub.add_parser("play", help="republish a bag onto live topics (with /clock)")
    pl.add_argument("bag")
    pl.add_argument("--rate", type=float, default=1.0)
    pl.add_argument("--loop", action="store_true")
    pl.add_argument("--start-offset", type=float, default=0.0, metavar="S")
    pl.add_argument("--topics", help="comma-separated topics to play (default: all)")
    pl.add_argument("--remap", action="append", metavar="OLD:=NEW")
    pl.add_argument(
        "--wait",
        type=float,
        default=1.0,
        metavar="S",
        help="wait up to S seconds for every topic to have a subscriber before playing",
    )
    pl.set_defaults(func=cmd_play)
    b = sub.add_parser("bench", help="benchmarks (figures and ratios against baselines)")
    b.add_argument(
        "what",
        choices=(
            "estimation",
            "contact",
            "constraints",
            "task",
            "control",
            "placements",
            "push_placements",
        ),
    )
    b.add_argument(
        "--quick",
        action="store_true",
        help="smoke run (estimation: 3 short "
        "trajectories; "
        "contact: one 25 s push trial; "
        "constraints: 2 plane trials; "
        "control: wall slide only; task: the "
        "adapted run only)",
    )
    b.add_argument("--json", metavar="OUT.json", help="default bringup/results/<bench>.json")
    b.add_argument("--report", metavar="OUT.md", help="default bringup/results/<bench>.md")
    b.add_argument("--no-closed-loop", action="store_true", help="skip the closed-loop runs")
    b.add_argument(
        "--robots", default="iiwa,panda", help="placements: robots (default iiwa,panda)"
    )
    b.add_argument(
        "--placements",
        type=int,
        default=None,
        help="placements: random camera poses (default 20; push_placements: 5)",
    )
    b.add_argument(
        "--cameras", default="1,2", help="placements: cameras per placement (default 1,2)"
    )
    b.add_argument(
        "--placement-seed",
        type=int,
        default=7000,
        help="placements: placement i is drawn from this seed + i (default 7000)",
    )
    b.set_defaults(func=cmd_bench)
    t = sub.add_parser("topics", help="print the topic table")
    t.set_defaults(func=cmd_topics)
    from .markers_cli import add_parser as add_markers

    add_markers(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    a = build_parser().parse_args(argv)
    try:
        return a.func(a)
    except (ScenarioError, UsageError, ParamsError, MarkersUsageError, RobotError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
