"""``visarm up [SCENARIO.yaml]``: bring up (a subset of) the node set until Ctrl-C."""

from __future__ import annotations

import sys
from pathlib import Path

from visarm_core.paths import default_scenario
from visarm_core.scenario import load_scenario

from ..launch import (
    add_graph_arguments,
    describe,
    graph_options,
    load_nodeset,
    local_nodes,
    nodeset_path,
    prepare,
    start_nodes,
    stopped_last,
)


def add_parser(sub) -> None:
    """The ``visarm up`` subcommand's arguments."""
    p = sub.add_parser("up", help="bring up (a subset of) the node set until Ctrl-C")
    p.add_argument("scenario", nargs="?")
    p.add_argument("--nodes", help="comma-separated subset, e.g. sim_hardware,camera_sim")
    p.add_argument("--params", metavar="FILE")
    p.add_argument(
        "--nodeset",
        metavar="NAME|FILE",
        help="a shipped node set (default; hardware: a real arm, no simulator; hardware_sim: "
        "the hardware node set against a ros2_control stand-in) or a node-set file",
    )
    p.add_argument("--record", metavar="BAG.mcap", help="also run the recorder")
    p.add_argument("--lockstep", action="store_true", help="lockstep instead of real time")
    p.add_argument("--quiet", action="store_true")
    add_graph_arguments(p)
    p.set_defaults(func=main)


def main(a) -> int:
    scen_path = Path(a.scenario) if a.scenario else default_scenario()
    scenario = load_scenario(scen_path)
    nodeset = load_nodeset(nodeset_path(a.nodeset), lockstep=a.lockstep)
    real_arm = not any(n["name"] == "sim_hardware" for n in nodeset)  # the whole node set's
    nodes = local_nodes(nodeset, a.nodes, bool(a.record))
    run = prepare(
        "up",
        scenario,
        nodes,
        a.params,
        a.record,
        a.lockstep,
        "continue",
        images=True,
        real_arm=real_arm,
        **graph_options(a, nodeset, nodes),
    )
    params_file, lock = run.params_file, run.lock
    stop, sup = run.supervise(
        f"visarm up: {', '.join(n['name'] for n in nodes)} on scenario '{scenario.name}' "
        f"({'lockstep' if a.lockstep else 'real time'})",
        a.quiet,
        "; Ctrl-C to stop",
    )
    code = 0
    try:
        start_nodes(sup, nodes, params_file, run.namespace)
        dead = sup.wait_any(stop)
        if dead is not None:
            print(
                f"error: {describe(nodes, dead.name)} exited with code {dead.proc.returncode}; "
                "stopping the rest",
                file=sys.stderr,
                flush=True,
            )
            code = 1
    finally:
        sup.stop_all(last=stopped_last(nodes))
        if lock:
            lock.release()
    print("visarm up: all nodes stopped", flush=True)
    return code
