"""A real arm_bridge process drives a ros2_control-style controller topic: the graph's signed
commands go out in the driver's joint order; unsigned, malformed and out-of-limit ones change
nothing; no command -> the last target held; ~/stop latches until ~/resume."""

from __future__ import annotations

import time

import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from tests.integration.graph import Graph
from visarm_ros import topics
from visarm_ros.codecs import sign_command
from visarm_ros.convert import joint_state, to_time

pytestmark = pytest.mark.integration
SCENARIO = {"name": "bridge", "robot": "iiwa", "duration_s": 60.0}
NAMES = [f"lbr_iiwa_joint_{i}" for i in range(1, 8)]
ORDER = NAMES[::-1]  # the driver's own joint order


def test_the_bridge_sends_only_the_graphs_valid_commands(tmp_path):
    g = Graph(
        tmp_path,
        SCENARIO,
        {"arm_bridge": {"lockstep": False, "joint_order": ORDER, "watchdog_timeout_s": 0.3}},
    )
    got = []
    g.node.create_subscription(
        Float64MultiArray,
        "/forward_position_controller/commands",
        lambda m: got.append((time.monotonic(), list(m.data))),
        1,
    )
    pub = g.node.create_publisher(JointState, topics.JOINT_COMMANDS, topics.RELIABLE)
    stop = g.node.create_client(Trigger, "/arm_bridge/stop")
    resume = g.node.create_client(Trigger, "/arm_bridge/resume")
    g.start()
    t = [0.0]

    def send(q, signed=True, **kw):
        t[0] += 0.01
        m = joint_state(NAMES, t[0], position=q, **kw)
        m.header.stamp = to_time(t[0])
        pub.publish(sign_command(m, g.authority) if signed else m)

    def latest(after_s=0.3):
        t_end = time.monotonic() + after_s
        g.spin_until(lambda: time.monotonic() > t_end, after_s + 5)
        return np.asarray(got[-1][1])

    def call(client):
        g.spin_until(lambda: client.service_is_ready(), 30, "the bridge's services")
        f = client.call_async(Trigger.Request())
        g.spin_until(f.done, 10, "the service answer")
        return f.result()

    try:
        g.spin_until(lambda: pub.get_subscription_count() > 0, 60, "the bridge")
        q0 = np.radians([0, 20, 0, -60, 0, 50, 0])
        for _ in range(20):
            send(q0)
            g.executor.spin_once(timeout_sec=0.01)
        out = latest()
        assert np.allclose(out, q0[::-1]), out  # in the driver's order
        # refused: unsigned, NaN, wrong length, out of limits, an effort command
        send(q0 + 0.3, signed=False)
        send(np.r_[np.nan, q0[1:]])
        send(q0[:6])
        send(q0 + np.r_[10.0, np.zeros(6)])
        pub.publish(sign_command(joint_state(NAMES, 5.0, effort=np.zeros(7)), g.authority))
        out = latest(0.5)  # and the watchdog has run out: the last target is held
        assert np.allclose(out, q0[::-1]), out
        r = call(stop)
        assert r.success and "stopped" in r.message
        for _ in range(10):
            send(q0 + 0.01)
        assert np.allclose(latest(), q0[::-1])  # stopped: refused
        assert call(resume).success
        for _ in range(10):
            send(q0 + 0.01)
            g.executor.spin_once(timeout_sec=0.01)
        assert np.allclose(latest(), (q0 + 0.01)[::-1])
        logs = g.logs()
    finally:
        codes = g.stop()
    assert codes.get("arm_bridge") in (0, None), logs[-3000:]
    assert "refused 1 command(s) not signed" in logs and "rejected command #" in logs, logs
    assert "Traceback" not in logs and "holding" in logs, logs[-3000:]
