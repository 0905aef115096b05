"""Two graphs on one explicit ROS_DOMAIN_ID would command each other's arm: the second refuses to
start, in one line."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

from tests.conftest import ROOT
from visarm_bringup.supervisor import DomainLock, other_graph


def test_a_second_graph_on_the_same_explicit_domain_refuses_to_start():
    lock = DomainLock()
    env = {**os.environ, "ROS_DOMAIN_ID": str(lock.domain_id), "PYTHONUNBUFFERED": "1"}
    first = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "visarm_bringup",
            "up",
            ROOT / "config/scenarios/default.yaml",
            "--nodes",
            "sim_hardware",
            "--quiet",
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        t_end = time.monotonic() + 60
        while "sim_hardware" not in other_graph(env, 1.0):
            assert time.monotonic() < t_end and first.poll() is None, (
                "the first graph never came up"
            )
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "visarm_bringup",
                "run",
                ROOT / "config/scenarios/push.yaml",
                "--duration",
                "1",
            ],
            env=env,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert r.returncode == 2, r.stdout + r.stderr
        err = [x for x in r.stderr.splitlines() if "pybullet build time" not in x]
        assert len(err) == 1 and "another visarm graph runs on ROS_DOMAIN_ID=" in err[0], err
    finally:
        os.killpg(first.pid, signal.SIGINT)
        first.wait(timeout=30)
        lock.release()
