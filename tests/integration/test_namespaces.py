"""Names that compose: two graphs under two namespaces on one domain, at the same time, each
give exactly the metrics of the same run alone on a domain of its own (no crosstalk: not one
tick, frame, estimate or command of the other graph reaches them)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from visarm_bringup.supervisor import DomainLock
from visarm_core.bag import bag_topics

from .graph import ROOT

#: what only the wall clock decides (the machine's load), not the run
WALL_CLOCK = ("wall_time_s", "real_time_factor", "cpu_s", "health")


def _deterministic(metrics: dict) -> dict:
    out = {k: v for k, v in metrics.items() if k not in WALL_CLOCK}
    out["estimation"] = {k: v for k, v in out["estimation"].items() if k != "latency_ms"}
    out["sim"] = {k: v for k, v in out["sim"].items() if k != "sim_real_time_factor"}
    return out


def test_two_namespaced_graphs_on_one_domain_run_as_if_alone(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}
    shared = DomainLock()  # a domain no other run on this machine takes meanwhile
    runs = {  # name: (scenario, extra arguments)
        "left": ("sample", ["--namespace", "arm_left", "--domain", shared.domain_id]),
        "right": ("wave_q1", ["--namespace", "/arm_right", "--domain", shared.domain_id]),
        "left_alone": ("sample", []),
        "right_alone": ("wave_q1", []),
    }
    procs = {}
    try:
        for name, (scenario, extra) in runs.items():
            cmd = [sys.executable, "-m", "visarm_bringup", "run"]
            cmd += [f"config/scenarios/{scenario}.yaml", "--duration", 2, "--quiet"]
            cmd += ["--record", tmp_path / f"{name}.mcap", "--no-images", "--timeout", 400]
            cmd += ["--metrics", tmp_path / f"{name}.json", *extra]
            procs[name] = subprocess.Popen(
                list(map(str, cmd)),
                cwd=ROOT,
                env=env,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                text=True,
            )
        out = {name: p.communicate(timeout=460)[0] for name, p in procs.items()}
    finally:
        for p in procs.values():
            p.kill()
        shared.release()
    for name, p in procs.items():
        assert p.returncode == 0, (name, out[name][-3000:])
    assert f"ROS_DOMAIN_ID={shared.domain_id}, namespace /arm_left" in out["left"]
    m = {name: json.loads((tmp_path / f"{name}.json").read_text()) for name in runs}
    for name in ("left", "right"):
        assert m[name]["sim"]["foreign_commands"] == 0
        assert _deterministic(m[name]) == _deterministic(m[f"{name}_alone"]), name
        # the bag has the graph's own names: a namespaced run's bag is any run's bag
        assert bag_topics(tmp_path / f"{name}.mcap") == bag_topics(tmp_path / f"{name}_alone.mcap")
    assert m["left"]["estimation"] != m["right"]["estimation"]  # two different runs
