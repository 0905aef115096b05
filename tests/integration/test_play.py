"""`visarm play`: a test subscriber receives the bag's messages, remapped, at the requested
rate."""

import os
import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy
from sensor_msgs.msg import JointState

from visarm_bringup.supervisor import DomainLock
from visarm_core.bag import read_bag
from visarm_ros import topics

from .graph import ROOT

pytestmark = pytest.mark.integration


def test_play_remapped_at_rate():
    lock = DomainLock()
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=lock.domain_id)
    node = rclpy.create_node("visarm_test", context=ctx)
    got = []
    node.create_subscription(
        JointState, "/replayed", lambda m: got.append((time.monotonic(), m)), topics.RELIABLE
    )
    env = {**os.environ, "ROS_DOMAIN_ID": str(lock.domain_id)}
    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "visarm_bringup",
            "play",
            str(ROOT / "bags/sample.mcap"),
            "--rate",
            "2",
            "--topics",
            topics.GT_JOINTS,
            "--remap",
            f"{topics.GT_JOINTS}:=/replayed",
            "--wait",
            "20",
        ],
        env=env,
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    bag_msgs = list(read_bag(ROOT / "bags/sample.mcap", [topics.GT_JOINTS]))
    n_bag = len(bag_msgs)
    t_last = max(m.msg.header.stamp.sec + m.msg.header.stamp.nanosec * 1e-9 for m in bag_msgs)
    ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    try:
        t_end = time.monotonic() + 60
        while time.monotonic() < t_end and (p.poll() is None or len(got) < n_bag):
            ex.spin_once(timeout_sec=0.05)
        for _ in range(20):
            ex.spin_once(timeout_sec=0.02)
        out = p.communicate(timeout=30)[0]
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        lock.release()
    assert p.returncode == 0, out
    assert len(got) == n_bag >= 301, out  # every recorded message, lockstep re-sends included
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for _, m in got]
    assert stamps == sorted(stamps) and abs(stamps[-1] - t_last) < 1e-6
    wall = got[-1][0] - got[0][0]
    assert 0.8 * t_last / 2 < wall < t_last  # sim time at rate 2, with slack for a loaded machine
    assert np.all(np.isfinite(got[0][1].position))


def test_live_estimator_runs_on_a_played_camera_stream():
    """`visarm up --nodes marker_tracker,state_estimator` + `visarm play` of the recorded camera
    stream: the live estimator calibrates from the recorded home views and tracks the recorded
    motion."""
    import signal

    lock = DomainLock()
    env = {**os.environ, "ROS_DOMAIN_ID": str(lock.domain_id)}
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=lock.domain_id)
    node = rclpy.create_node("visarm_test", context=ctx)
    got = {}
    node.create_subscription(
        JointState,
        topics.ESTIMATE,
        lambda m: got.setdefault((m.header.stamp.sec, m.header.stamp.nanosec), m),
        topics.RELIABLE,
    )
    up = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "visarm_bringup",
            "up",
            str(ROOT / "config/scenarios/sample.yaml"),
            "--nodes",
            "marker_tracker,state_estimator",
            "--quiet",
        ],
        env=env,
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    play = None
    try:
        t_end = (
            time.monotonic() + 60
        )  # the live nodes are up: tracker listens to images, estimator publishes
        while time.monotonic() < t_end and not (
            node.count_subscribers("/cameras/cam0/image_raw")
            and node.count_publishers(topics.ESTIMATE)
        ):
            ex.spin_once(timeout_sec=0.1)
        assert up.poll() is None
        play = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "visarm_bringup",
                "play",
                str(ROOT / "bags/sample.mcap"),
                "--topics",
                "/cameras/cam0/image_raw,/cameras/cam0/camera_info",
                "--wait",
                "20",
                # at half speed: the live nodes keep up on a loaded CI machine too (the test is
                # of the mechanism, not of this machine's speed)
                "--rate",
                "0.5",
            ],
            env=env,
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        t_end = time.monotonic() + 90
        while time.monotonic() < t_end and play.poll() is None:
            ex.spin_once(timeout_sec=0.05)
        t_end = time.monotonic() + 3
        while time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.05)
        play_out = play.communicate(timeout=30)[0]
        up.send_signal(signal.SIGINT)
        up_out = up.communicate(timeout=30)[0]
    finally:
        for p in (play, up):
            if p is not None and p.poll() is None:
                p.kill()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        lock.release()
    assert play.returncode == 0, play_out
    assert up.returncode == 0, up_out
    gt = {
        (m.msg.header.stamp.sec, m.msg.header.stamp.nanosec): m.msg
        for m in read_bag(ROOT / "bags/sample.mcap", [topics.GT_JOINTS])
    }
    keys = sorted(k for k in got if k in gt)
    assert len(keys) >= 100, (
        len(got),
        up_out,
    )  # of 141 in the recorded live run (lossy sensor QoS, real time)
    err = np.array([np.asarray(got[k].position) - np.asarray(gt[k].position) for k in keys])
    assert np.all(np.isfinite(err))
    assert np.all(np.degrees(np.sqrt((err**2).mean(0))) < 1.5), np.degrees(
        np.sqrt((err**2).mean(0))
    )
