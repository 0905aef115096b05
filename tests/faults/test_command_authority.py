"""Only the graph's own controller moves the arm: a process on the same domain streaming
in-limit position commands, effort commands, forged signatures and altered replays of the
controller's own commands during a real run (real DDS, separate processes) — 200 streams,
several hundred commands a second together — moves it 0 deg, and the run still completes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState

from tests.conftest import ROOT
from visarm_bringup.supervisor import DomainLock
from visarm_core.bag import read_bag
from visarm_ros import topics
from visarm_ros.convert import from_time, joint_state, to_time

NAMES = [f"lbr_iiwa_joint_{i}" for i in range(1, 8)]
HOME = np.radians([0, 20, 0, -60, 0, 50, 0])


STREAMS = 200  # foreign publishers, each its own stream (its own DDS writer and gid)
BURST, PERIOD_S = 8, 0.002  # all of them together: a flood of several hundred per second


def _intruder(domain: int, stop: threading.Event, sent: dict) -> None:
    """Stream foreign commands of four kinds from :data:`STREAMS` publishers, round robin,
    :data:`BURST` every :data:`PERIOD_S` until ``stop``."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node("intruder", context=ctx)
    pubs = [
        node.create_publisher(JointState, topics.JOINT_COMMANDS, topics.RELIABLE)
        for _ in range(STREAMS)
    ]
    seen = []

    def replay(m):  # the controller's own command, altered, re-sent with its signature
        if m.header.frame_id.startswith("cmd:") and len(m.position) and len(seen) < 500:
            seen.append(m)

    node.create_subscription(JointState, topics.JOINT_COMMANDS, replay, topics.RELIABLE)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    k = 0
    sent["t0"] = time.monotonic()
    while not stop.is_set():
        ex.spin_once(timeout_sec=0.0)
        time.sleep(PERIOD_S)
        for _ in range(BURST):
            t = 0.01 * k
            kind = (k // STREAMS) % 4  # every stream sends every kind in turn
            if kind == 0:  # in limits, 23 deg off on q1
                msg = joint_state(NAMES, t, position=HOME + np.r_[0.4, np.zeros(6)])
            elif kind == 1:  # zero torque: the arm would sag
                msg = joint_state(NAMES, t, effort=np.zeros(7))
            elif kind == 2:  # a forged signature
                msg = joint_state(NAMES, t, position=HOME + 0.3, frame_id="cmd:" + "0" * 32)
            elif seen:
                msg = seen.pop(0)
                msg.position = list(np.asarray(msg.position) + 0.3)
            else:
                msg = None
            if msg is not None:
                msg.header.stamp = to_time(1e3 + t)  # far ahead: they must not end a tick
                pubs[k % STREAMS].publish(msg)
                sent["n"] += 1
                sent.setdefault("streams", set()).add(k % STREAMS)
            k += 1
    sent["s"] = time.monotonic() - sent["t0"]
    node.destroy_node()
    rclpy.shutdown(context=ctx)


@pytest.fixture(scope="module")
def attacked(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("authority")
    lock = DomainLock()
    env = {**os.environ, "ROS_DOMAIN_ID": str(lock.domain_id)}
    stop, sent = threading.Event(), {"n": 0}
    th = threading.Thread(target=_intruder, args=(lock.domain_id, stop, sent), daemon=True)
    th.start()
    try:
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "visarm_bringup",
                "run",
                str(ROOT / "config/scenarios/push.yaml"),
                "--duration",
                "2",
                "--record",
                str(tmp / "b.mcap"),
                "--no-images",
                "--metrics",
                str(tmp / "m.json"),
                "--quiet",
            ],
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )
    finally:
        stop.set()
        th.join(timeout=10)
        lock.release()
    return r, json.loads((tmp / "m.json").read_text()) if r.returncode == 0 else None, tmp, sent


def test_foreign_commands_are_refused_and_reported(attacked):
    r, m, _, sent = attacked
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert len(sent["streams"]) == STREAMS and sent["n"] / sent["s"] > 400, (sent["n"], sent["s"])
    # the flood reached the simulator and was refused: how much of it depends on how long the
    # run's wall time overlaps the flood and on the commands' depth-1 queue (670 of 1,564
    # recorded in one fast clean-clone run, 184 in a faster one, where floors of 1,000 and 200
    # failed), so the floor only says the flood arrived; that none of it was taken is the
    # accepted count below, and that it moved nothing the next test
    assert m["sim"]["foreign_commands"] > 50, m["sim"]
    assert m["sim"]["accepted_commands"] == m["sim"]["ticks"]  # the controller's, one a tick
    assert m["sim"]["rejected_commands"] == 0
    assert "from another process REFUSED" in r.stdout


def test_foreign_commands_move_the_arm_zero_degrees(attacked):
    r, _, tmp, _ = attacked
    gt, cmd = {}, {}
    for msg in read_bag(tmp / "b.mcap", [topics.GT_JOINTS, topics.JOINT_COMMANDS]):
        t = round(from_time(msg.msg.header.stamp), 3)
        if msg.topic == topics.GT_JOINTS:
            gt.setdefault(t, np.asarray(msg.msg.position))
        elif t < 100 and msg.msg.header.frame_id.startswith("cmd:"):
            cmd.setdefault(t, np.asarray(msg.msg.position))  # the controller's (first per tick)
    # open loop at home with pushes: the arm stays within a few degrees of its commands; the
    # intruder's position commands were 17-23 deg away, its effort ones would let it sag
    dev = max(np.max(np.abs(gt[t] - cmd[t])) for t in cmd if t in gt and t > 0.5)
    assert np.degrees(dev) < 3.0, np.degrees(dev)
