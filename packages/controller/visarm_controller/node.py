"""controller — sends joint commands to the arm, one per control tick.

Modes (``controller.mode`` in the scenario):

* ``open_loop`` — the reference is sent straight as position commands
  (no estimates: the arm's own servo does the tracking).

Every tick (``/sim/lockstep/tick``) the node publishes the reference at
the tick time on ``/controller/reference`` (q_des [rad], qd_des [rad/s]) and
a command on ``/arm/joint_commands`` stamped with the tick time, clipped
to the joint limits and to the velocity limit over one tick.

Parameters: ``scenario`` (path), ``lockstep`` (true).
"""
from __future__ import annotations

import numpy as np
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from visarm_core.robots import get_robot
from visarm_core.scenario import load_scenario
from visarm_core.trajectory import make_trajectory
from visarm_ros import topics
from visarm_ros.convert import from_time, joint_state, stamp_ns
from visarm_ros.lockstep import LockstepParticipant
from visarm_ros.node_main import ConfigError, run


class ControllerNode(Node):
    """Reference -> commands, at the simulator's tick."""

    def __init__(self):
        super().__init__("controller")
        p = {k: self.declare_parameter(k, v).value for k, v in {"scenario": "", "lockstep": True}.items()}
        if not p["scenario"]:
            raise ConfigError("parameter 'scenario' (path of a scenario YAML) is required")
        self.scenario = load_scenario(p["scenario"])
        self.spec = get_robot(self.scenario["robot"])
        self.mode = self.scenario["controller"]["mode"]
        self.traj = make_trajectory(self.scenario)
        self.names = list(self.spec.joint_names)
        self.dt = 1.0 / self.scenario["controller"]["rate_hz"]
        self.q_prev = np.radians(self.scenario["home_deg"])
        self.last_tick = -1
        self.pub_cmd = self.create_publisher(JointState, topics.JOINT_COMMANDS, topics.RELIABLE)
        self.pub_ref = self.create_publisher(JointState, topics.REFERENCE, topics.RELIABLE)
        sub = self.create_subscription(Clock, topics.TICK, self.on_tick, topics.LATCHED)
        self.lockstep = LockstepParticipant(self, enabled=p["lockstep"], wait_for=[sub])
        self.get_logger().info(f"mode {self.mode}, trajectory {self.scenario['trajectory']['type']}")

    def on_tick(self, msg: Clock) -> None:
        ns = stamp_ns(msg.clock)
        if ns <= self.last_tick:  # a re-sent tick: answer again, compute nothing new
            self.lockstep.done(msg.clock, msg.clock)
            return
        self.last_tick = ns
        t = from_time(msg.clock)
        q_des, qd_des = self.traj.sample(t)
        self.pub_ref.publish(joint_state(self.names, t, q_des, qd_des, frame_id="reference"))
        q_cmd = self.open_loop(t)
        cmd = joint_state(self.names, t, position=q_cmd)
        cmd.header.stamp = msg.clock
        self.pub_cmd.publish(cmd)
        self.lockstep.done(msg.clock, msg.clock)

    def open_loop(self, t: float) -> np.ndarray:
        """Reference one tick ahead, within joint and velocity limits [rad]."""
        q = self.traj.sample(t + self.dt)[0]
        step = self.spec.velocity_limit * self.dt
        q = np.clip(q, self.q_prev - step, self.q_prev + step)
        q = np.clip(q, self.spec.lower, self.spec.upper)
        self.q_prev = q
        return q


def main(argv=None) -> int:
    """Entry point: ``python -m visarm_controller --ros-args -p scenario:=FILE``."""
    return run(ControllerNode, argv)
