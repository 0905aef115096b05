"""``visarm run SCENARIO.yaml``: bring up the node set, run the scenario to its end, stop
cleanly, print (and write) the run's metrics.
"""

from __future__ import annotations

import json
import signal
import sys
import time
from pathlib import Path

from visarm_core.scenario import Scenario, load_scenario

from ..errors import UsageError
from ..launch import (
    add_graph_arguments,
    describe,
    graph_options,
    load_nodeset,
    local_nodes,
    nodeset_path,
    prepare,
    process_of,
    processes,
    start_nodes,
    stopped_last,
    teardown_hang,
)
from .check import view_warnings


def add_parser(sub) -> None:
    """The ``visarm run`` subcommand's arguments."""
    p = sub.add_parser(
        "run", help="bring up the node set, run a scenario to its end, stop cleanly"
    )
    p.add_argument("scenario")
    p.add_argument("--duration", type=float, help="override duration_s [s]")
    p.add_argument("--seed", type=int, help="override the scenario seed")
    p.add_argument(
        "--record", metavar="BAG.mcap", help="record every topic (images and ground truth) to MCAP"
    )
    p.add_argument(
        "--no-images",
        action="store_true",
        help="record without the camera streams (small bags: estimates, contacts, ground truth)",
    )
    p.add_argument("--metrics", metavar="OUT.json", help="write the run metrics as JSON")
    p.add_argument(
        "--params", metavar="FILE", help="node parameter file (default config/params/default.yaml)"
    )
    p.add_argument(
        "--nodeset",
        metavar="NAME|FILE",
        help="a shipped node set (default, hardware, hardware_sim) or a node-set file",
    )
    p.add_argument(
        "--nodes",
        help="this machine's part of the graph (the rest on others: --network lan), e.g. "
        "sim_hardware,camera_sim,marker_tracker; it must have sim_hardware (the recorder joins)",
    )
    p.add_argument("--renderer", choices=("auto", "egl", "tiny"), help="camera renderer")
    p.add_argument("--timeout", type=float, help="wall-time limit [s]")
    # in lockstep every node is done with the last tick when the simulator ends; what is left
    # is in flight to the recorder, which writes what is queued for it as it stops (0.0 gave
    # the same metrics as 0.5 on the default, wipe_table and push_protocol scenarios)
    p.add_argument(
        "--drain", type=float, default=0.1, help="wait after the scenario ends before stopping [s]"
    )
    p.add_argument("--quiet", action="store_true", help="only warnings and errors from the nodes")
    add_graph_arguments(p)
    p.set_defaults(func=main)


def main(a) -> int:
    overrides = {}
    if a.duration is not None:
        overrides["duration_s"] = a.duration
    if a.seed is not None:
        overrides["seed"] = a.seed
    if overrides:  # the file as written first: --duration / --seed never hide an invalid value
        load_scenario(a.scenario)
    scenario = load_scenario(a.scenario, overrides)
    nodeset = load_nodeset(nodeset_path(a.nodeset), lockstep=True)
    nodes = local_nodes(nodeset, a.nodes, record=True)  # the metrics come from the bag
    if not any(n["name"] == "sim_hardware" for n in nodes):
        raise UsageError(
            "visarm run runs the scenario to the simulator's end: its --nodes must include "
            "sim_hardware (run the rest of the graph with visarm up --lockstep elsewhere)"
        )
    for w in view_warnings(scenario, a.scenario):
        print(f"warning: {w}", file=sys.stderr, flush=True)
    if a.record and Path(a.record).resolve().exists():
        Path(a.record).resolve().unlink()
    run = prepare(
        "run",
        scenario,
        nodes,
        a.params,
        a.record,
        lockstep=True,
        end_action="exit",
        images=bool(a.record) and not a.no_images,
        overrides={"camera_sim": {"renderer": a.renderer}} if a.renderer else None,
        **graph_options(a, nodeset, nodes),
    )
    run_dir, bag, params_file, lock = run.run_dir, run.bag, run.params_file, run.lock
    stop, sup = run.supervise(
        f"visarm run: scenario '{scenario.name}' ({scenario.robot}, {scenario.duration_s} s, "
        f"seed {scenario.seed})",
        a.quiet,
    )
    t0 = time.monotonic()
    code, failed = 0, None
    sim = process_of(nodes, "sim_hardware")
    members = {p: [m["name"] for m in ms] for p, ms in processes(nodes)}

    def failure(proc: str, exit_code: int) -> dict:
        """The metrics' ``failed_node``: the process, and its nodes when it holds several."""
        f = {"node": proc, "exit_code": exit_code}
        return f if members[proc] == [proc] else {**f, "nodes": members[proc]}

    try:
        start_nodes(sup, nodes, params_file, run.namespace)
        timeout = a.timeout if a.timeout else max(300.0, 30.0 * scenario.duration_s)
        rc = sup.wait_for_exit(sim, timeout=timeout, stop=stop)
        if rc is not None and teardown_hang(sim, rc, members[sim]):
            print(
                f"warning: {describe(nodes, sim)}: its DDS teardown hung after the scenario "
                "ended; its watchdog ended it",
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
            failed = failure(name, c)
            print(
                f"error: {describe(nodes, name)} exited with code {c} before the scenario "
                f"ended (log: {run_dir / 'nodes.log'})",
                file=sys.stderr,
                flush=True,
            )
            code = 1
        elif rc is None:
            said = log_tail(run_dir / "nodes.log")
            sup.dump_stacks()  # what each node was doing, for the log
            print(
                f"error: scenario did not finish within {timeout:.0f} s wall time (every "
                f"node's stack in {run_dir / 'nodes.log'}); the nodes' last lines:\n{said}",
                file=sys.stderr,
            )
            code = 1
        elif rc != 0:
            failed = failure(sim, rc)
            print(f"error: {describe(nodes, sim)} exited with code {rc}", file=sys.stderr)
            code = 1
    finally:
        codes = sup.stop_all(last=stopped_last(nodes))
        if lock:
            lock.release()
    wall = time.monotonic() - t0
    bad = {
        n: c for n, c in codes.items() if c not in (0, None) and not (code and n != sim and c < 0)
    }
    if code == 0:
        hung = {n: c for n, c in bad.items() if teardown_hang(n, c, members[n])}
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
        if failed and a.metrics:
            incomplete_metrics(bag, scenario, failed, Path(a.metrics))
        return code
    from ..metrics_io import metrics_from_bag

    m = metrics_from_bag(bag, scenario)
    m["wall_time_s"] = round(wall, 2)
    m["real_time_factor"] = round(scenario.duration_s / wall, 3)
    m["cpu_s"] = sup.cpu_seconds()  # per process (a node's or a shared one), start-up included
    if a.metrics:
        Path(a.metrics).parent.mkdir(parents=True, exist_ok=True)
        Path(a.metrics).write_text(json.dumps(m, indent=2) + "\n")
    print(summary(m, bag if a.record else None, a.metrics), flush=True)
    return 0


def log_tail(path: Path, lines: int = 60) -> str:
    """The last ``lines`` lines of a log, indented (empty when there is none)."""
    try:
        text = path.read_text(errors="replace").splitlines()[-lines:]
    except OSError:
        return ""
    return "\n".join("  " + t for t in text)


def incomplete_metrics(bag: Path, scenario: Scenario, failed: dict, out: Path) -> None:
    """The metrics of what was recorded before ``failed['node']`` failed, marked incomplete
    (the bag recovered first when the recorder did not close it)."""
    import tempfile

    from visarm_core.bag import BagError, recover

    from ..metrics_io import metrics_from_bag

    m = {"scenario": scenario.name, "incomplete": True, "failed_node": failed}
    try:
        with tempfile.TemporaryDirectory() as tmp:
            try:
                m.update(metrics_from_bag(bag, scenario))
            except BagError:
                fixed = Path(tmp) / "recovered.mcap"
                recover(bag, fixed)
                m.update(metrics_from_bag(fixed, scenario))
    except Exception as e:  # nothing usable was recorded: the marker and the reason remain
        m["error"] = f"{type(e).__name__}: {e}"
    m["incomplete"], m["failed_node"] = True, failed
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(m, indent=2) + "\n")
    print(f"visarm run: incomplete metrics (failed node '{failed['node']}') in {out}")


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
        f"{m['sim']['rejected_commands']} rejected"
        + (
            f", {m['sim']['foreign_commands']} from another process REFUSED"
            if m["sim"].get("foreign_commands")
            else ""
        )
        + "; "
        f"events: {len(m['events'])}"
    )
    c = m.get("contacts")
    if c and (c["events_s"] or c["detections_s"]):
        lines.append(
            f"  contacts: {c['detected']}/{len(c['events_s'])} detected, "
            f"{c['false_positives']} false "
            f"positive(s), median latency {c['latency_ms_median']} ms"
        )
    for name, h in sorted(m.get("health", {}).items()):
        reports = (
            f" (warn {h['warn']}, error {h['error']} report(s))" if h["warn"] or h["error"] else ""
        )
        lines.append(f"  health {name:<19} {h['level']:<5} {h['message']}{reports}")
    if m.get("cpu_s"):
        lines.append(
            f"  CPU [s] per process ({sum(m['cpu_s'].values()):.1f} in all, start-up included): "
            + ", ".join(f"{n} {v:.1f}" for n, v in sorted(m["cpu_s"].items(), key=lambda x: -x[1]))
        )
    if bag:
        lines.append(f"  bag: {bag}")
    if metrics_path:
        lines.append(f"  metrics: {metrics_path}")
    return "\n".join(lines)
