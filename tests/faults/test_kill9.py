"""A node killed with SIGKILL in the middle of a run (seeded random moments; every node at 5
moments with ``VISARM_FAULTS_FULL=1``, as ``make test-faults`` runs it): ``visarm run``
names it, stops the rest, exits 1 and still writes the metrics of what was recorded, marked
incomplete; the bag — cut short when the recorder is the one killed — gives back >= 99 % of what
a record-by-record pass finds through ``visarm bag recover``, readable by the standard
readers."""

from __future__ import annotations

import json
import os
import random
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.conftest import ROOT
from tests.faults.test_bag_recover import _standard, _streamed, recorded_run, recover_into
from visarm_bringup.launch import describe, load_nodeset, nodeset_path, process_of, processes


def _node_pid(module: str, run_dir: str, timeout_s: float = 60.0) -> int:
    """The pid of the run's ``python -m module`` process (its params file is in ``run_dir``)."""
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        for d in Path("/proc").iterdir():
            if not d.name.isdigit():
                continue
            try:
                cmd = (d / "cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            args = [a.decode(errors="replace") for a in cmd]
            if module in args and any(run_dir in a for a in args):
                return int(d.name)
        time.sleep(0.2)
    raise AssertionError(f"no {module} process of {run_dir}")


NODES = (
    "sim_hardware",
    "camera_sim",
    "marker_tracker",
    "state_estimator",
    "contact_detector",
    "constraint_explorer",
    "controller",
    "recorder",
)
#: ``make test-faults`` (CI runs it too): every node at 5 seeded moments; ``make test``: three
FULL = os.environ.get("VISARM_FAULTS_FULL") == "1"
CASES = (
    [(n, seed) for n in NODES for seed in range(1, 6)]
    if FULL
    else [("state_estimator", 1), ("recorder", 2), ("sim_hardware", 3)]
)


@pytest.mark.parametrize("node, seed", CASES, ids=[f"{n}-{s}" for n, s in CASES])
def test_a_killed_node_loses_nothing_recorded(tmp_path, node, seed):
    bag, metrics = tmp_path / "run.mcap", tmp_path / "m.json"
    p = subprocess.Popen(
        recorded_run(bag, metrics),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    try:
        run_dir = None
        while run_dir is None:  # the banner (a library may print a line before it)
            line = p.stdout.readline()
            assert line, "visarm run ended before its first line"
            m = re.search(r"logs in (\S+)", line)
            run_dir = m.group(1) if m else None
        pid = _node_pid(f"visarm_{node}", run_dir)
        log = Path(run_dir) / "nodes.log"
        t_end = time.monotonic() + 120
        # once the run is under way (the first progress line), at a seeded random moment
        while time.monotonic() < t_end and "progress: sim time" not in (
            log.read_text() if log.exists() else ""
        ):
            time.sleep(0.2)
        time.sleep(random.Random(f"{node}{seed}").uniform(0.2, 3.0))
        os.kill(pid, signal.SIGKILL)
        out, err = p.communicate(timeout=180)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 1, (out, err)
    # a node that shares a process (the node set's process:) dies with it: the run names that
    nodes = load_nodeset(nodeset_path(None), lockstep=True)  # as visarm run groups them
    proc = process_of(nodes, node)
    assert f"{describe(nodes, proc)} exited with code -9" in err, err
    assert "Traceback" not in err, err
    got = json.loads(metrics.read_text())
    want = {"node": proc, "exit_code": -9}
    if proc != node:
        want["nodes"] = [m["name"] for m in dict(processes(nodes))[proc]]
    assert got["incomplete"] and got["failed_node"] == want, got
    streamed = _streamed(bag)
    assert streamed > 100
    fixed = tmp_path / "fixed.mcap"
    r = recover_into(bag, fixed)
    assert r.returncode == 0, r.stdout + r.stderr
    assert _standard(fixed) >= 0.99 * streamed, (_standard(fixed), streamed)
    if node == "recorder" and not FULL:  # the bag as the kill left it: replayed as it is,
        r = subprocess.run(  # its damage said (exit 2) after the readable part's results
            [sys.executable, "-m", "visarm_bringup", "replay", bag],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert r.returncode == 2 and "frames estimated" in r.stdout, r.stdout + r.stderr
        assert "replaying the readable part" in r.stderr and "Traceback" not in r.stderr
