"""A killed DDS participant's shared memory is freed, a live one's is never touched (real Fast
DDS in a separate process, its segment in /dev/shm)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from visarm_ros import dds_shm

CHILD = """
import time
import rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("shm_probe")
pub = node.create_publisher(String, "/shm_probe", 10)
node.create_subscription(String, "/shm_probe", lambda m: None, 10)
for _ in range(20):
    pub.publish(String(data="x" * 1000))
    rclpy.spin_once(node, timeout_sec=0.02)
print("ready", flush=True)
time.sleep(120)
"""

pytestmark = pytest.mark.skipif(not dds_shm.SHM_DIR.is_dir(), reason="no /dev/shm")


def _segments() -> set[str]:
    return {n[:-3] for n in os.listdir(dds_shm.SHM_DIR) if dds_shm._SEGMENT_LOCK.match(n)}


def test_killed_participant_segment_is_removed_live_one_kept():
    before = _segments()
    p = subprocess.Popen([sys.executable, "-c", CHILD], stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "ready"
        mine = _segments() - before
        assert mine, "the participant made no shared-memory segment"
        dds_shm.clean_stale(min_age_s=0.0)
        assert mine <= _segments(), "a live participant's segment was removed"
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait()
    assert mine <= _segments()  # a killed process leaves it behind ...
    t_end = time.monotonic() + 5
    while mine & _segments() and time.monotonic() < t_end:  # the kernel drops the lock at exit
        cleaned = dds_shm.clean_stale(min_age_s=0.0)
    assert not mine & _segments(), "the killed participant's segment is still there"
    assert cleaned.segments >= len(mine) and cleaned.bytes > 0
