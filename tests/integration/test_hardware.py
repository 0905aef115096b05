"""The hardware node set against stand-ins that know nothing of visarm, in real time: sim_hardware
as a ros2_control driver (commands on /forward_position_controller/commands only, the wall
clock, no tick anywhere) and camera_sim as the camera driver. The graph estimates and controls,
detects a push, refuses a second commander, latches ~/stop, and holds the arm when its
controller dies."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from tests.integration.graph import Graph
from visarm_bench.hardware import Listener
from visarm_ros import topics
from visarm_ros.convert import joint_state

pytestmark = pytest.mark.integration
NAMES = [f"lbr_iiwa_joint_{i}" for i in range(1, 8)]
PUSH_S = 25.0  # [s] of the stand-in's clock: after the slowest start-up and calibration
SCENARIO = {
    "name": "hardware_sim",
    "robot": "iiwa",
    "duration_s": 300.0,
    "seed": 4,
    # a real camera's rate this 2-core machine renders next to everything else in real time (at
    # 15 Hz the renderer gave 9-11 frames a second, every node in real time on two cores)
    "cameras": [
        {"name": "cam0", "position": [1.0, 1.5, 1.1], "look_at": [0.25, 0.0, 0.6], "rate_hz": 10}
    ],
    # the arm holds a pose under closed-loop control: what the mechanisms are checked on, on a
    # machine whose real-time pipeline may be late (a moving reference with a held arm is what
    # issue 17's motion-calibrated contact detector is for)
    "trajectory": {"type": "hold"},
    # the pipeline's latency in real time here is 0.1-0.3 s (renderer, tracker, estimator and
    # the simulator on two cores): estimates that old still steer
    "controller": {"mode": "kinematic", "stale_timeout_s": 0.5},
    "environment": {
        "pushes": [
            {
                "time_s": PUSH_S,
                "link": "lbr_iiwa_link_7",
                "force_n": [0, 400, 0],
                "duration_s": 0.2,
            }
        ]
    },
}


def _wait(g: Graph, seconds: float) -> None:
    t_end = time.monotonic() + seconds
    g.spin_until(lambda: time.monotonic() > t_end, seconds + 10)


def _call(g: Graph, client) -> Trigger.Response:
    g.spin_until(client.service_is_ready, 60, f"service {client.srv_name}")
    f = client.call_async(Trigger.Request())
    g.spin_until(f.done, 10, "the service's answer")
    return f.result()


def test_hardware_node_set_against_a_ros2_control_stand_in(tmp_path):
    g = Graph.from_nodeset(tmp_path, SCENARIO, "hardware_sim")
    seen = Listener(g.node, NAMES, "/forward_position_controller/commands")
    foreign = g.node.create_publisher(JointState, topics.JOINT_COMMANDS, topics.RELIABLE)
    stop = g.node.create_client(Trigger, "/arm_bridge/stop")
    resume = g.node.create_client(Trigger, "/arm_bridge/resume")
    g.start()
    try:
        g.spin_until(lambda: len(seen.est) >= 30, 180, lambda: f"estimates\n{seen.census()}")
        first_est = min(seen.est)
        g.spin_until(lambda: seen.gt_events, 120, lambda: f"the push\n{seen.census()}")
        t_push = float(seen.gt_events[0]["t"])
        _wait(g, 1.5)
        # a push detected within a second of its start
        hits = [c for c in seen.contacts if t_push - 0.05 <= float(c["t"]) <= t_push + 1.0]
        assert hits, (t_push, seen.contacts)
        # every frame since the first estimate estimated (real time on a loaded machine: most)
        frames = [f for f in seen.frames if f >= first_est]
        est = [f for f in frames if f in seen.est]
        assert len(est) >= 0.8 * len(frames), (len(est), len(frames))
        # accurate: against the stand-in's state of the same stamp
        assert len([k for k in est if k in seen.gt]) >= 0.8 * len(est)
        assert seen.worst_rmse_deg() < 1.5, seen.worst_rmse_deg()
        # the driver is commanded steadily, with the controller's commands (the bench measures
        # the rates; here: the mechanism, by the bridge's own counts)
        t0 = time.monotonic()
        _wait(g, 3.0)
        assert seen.rate(seen.bridge_sent, t0) >= 50 and seen.rate(seen.accepted, t0) >= 30
        # no simulator clock anywhere: no tick, no /clock
        assert seen.ticks == 0

        # a second commander: refused, the arm's commands never go its way
        q_bad = np.radians([0, 20, 0, -60, 0, 50, 0]) + 0.5
        t0 = time.monotonic()
        for i in range(100):
            foreign.publish(joint_state(NAMES, 1e9 + i * 0.01, position=q_bad))
            g.executor.spin_once(timeout_sec=0.01)
        _wait(g, 0.5)
        sent = seen.commands_since(t0)
        assert len(sent) and np.all(np.abs(sent - q_bad).min(axis=1) > 0.2)

        # ~/stop latches: the commands freeze while the controller keeps sending, ~/resume
        assert _call(g, stop).success
        _wait(g, 0.3)
        t0 = time.monotonic()
        _wait(g, 1.0)
        held = seen.commands_since(t0)
        assert len(held) >= 5 and np.ptp(held, axis=0).max() < 1e-12
        assert len({a for t, a in seen.accepted if t >= t0}) <= 1  # none accepted meanwhile
        accepted = seen.accepted[-1][1]
        assert _call(g, resume).success
        _wait(g, 2.5)  # the controller's commands accepted again (two diagnostics later)
        assert seen.accepted[-1][1] > accepted + 50, seen.accepted[-3:]

        # the controller dies: the bridge holds its last target, the arm comes to rest
        os.kill(g.child("controller").proc.pid, signal.SIGKILL)
        g.child("controller").proc.wait(10)
        t_kill = time.monotonic()
        t_end = t_kill + 2.5
        while time.monotonic() < t_end:
            g.executor.spin_once(timeout_sec=0.02)
        held = seen.commands_since(t_kill + 0.2 + 0.05)
        assert len(held) >= 5 and np.ptp(held, axis=0).max() < 1e-12
        after = [v for t, _, v in seen.bridge_status if t > t_kill + 0.3]
        assert after and all(v["holding"] == "True" for v in after), after
        newest = sorted(seen.gt)[-20:]
        qd = np.array([seen.gt[k][1] for k in newest])
        assert np.abs(qd).max() < 0.02, qd
    finally:
        codes = g.stop()
    codes.pop("controller", None)
    assert all(c == 0 for c in codes.values()), codes
