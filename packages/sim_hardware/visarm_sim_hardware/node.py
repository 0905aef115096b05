"""sim_hardware — stands in for the encoderless arm.

Runs :class:`visarm_core.sim_arm.SimRun` (PyBullet physics) in control ticks and publishes the
ground truth (``/sim/ground_truth/...``: for the renderer, recorder and metrics only, never the
pipeline). ``command_interface`` ``visarm``: commands on ``/arm/joint_commands`` (only the
graph's own controller's, signed with the run's key), ``/clock`` and the lockstep tick, stamps
in sim time from 0; ``ros2_control``: a real driver's stand-in (:mod:`.driver`).
"""

from __future__ import annotations

from geometry_msgs.msg import PoseStamped
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from visarm_core.sim_arm import SimRun
from visarm_ros import topics
from visarm_ros.codecs import diagnostics, event, ground_truth
from visarm_ros.convert import time_from_ns
from visarm_ros.node_base import VisarmNode
from visarm_ros.node_main import run

from .driver import DriverMode
from .graph import GraphMode
from .params import SimHardwareParams


class SimHardwareNode(VisarmNode):
    """PyBullet arm behind a JointState command interface."""

    def __init__(self):
        super().__init__("sim_hardware", SimHardwareParams)
        p = self.p
        self.sim = SimRun(self.scenario, p)
        self.arm, self.names = self.sim.arm, list(self.sim.arm.spec.joint_names)
        self.finished = Future()
        self.authority = self.command_authority(p.command_key_file, required=False)
        self.started = False
        self.pub_clock = self.create_publisher(Clock, topics.CLOCK_TOPIC, topics.CLOCK)
        self.pub_tick = self.create_publisher(Clock, topics.TICK, topics.LATCHED)
        self.pub_gt = self.create_publisher(JointState, topics.GT_JOINTS, topics.RELIABLE)
        self.pub_base = self.create_publisher(PoseStamped, topics.GT_BASE, topics.RELIABLE)
        self.pub_events = self.create_publisher(String, topics.GT_EVENTS, topics.RELIABLE)
        self.wall0_ns = 0  # the stamps' epoch [ns]
        self.driver = p.command_interface == "ros2_control"
        self.inputs = (DriverMode if self.driver else GraphMode)(self, p)

    def apply(self, parsed) -> None:
        """A parsed command (or the ValueError refusing it) to the arm."""
        events, ok = self.sim.command(parsed)
        self.log_events(events)
        if not ok:
            self.publish_diagnostics()

    def tick(self) -> bool:
        """One tick and its outputs; False (the run finished) when the scenario is over and
        ``end_action`` is exit."""
        if self.sim.over and self.p.end_action == "exit":
            self.publish_diagnostics()
            self.get_logger().info(self.sim.summary())
            self.finished.set_result(0)
            return False
        self.log_events(self.sim.step())
        self.publish_tick()
        return True

    def stamp(self):
        """The current time's stamp: sim time, on the wall clock's epoch in ros2_control mode."""
        return time_from_ns(self.wall0_ns + int(round(self.arm.t * 1e9)))

    def publish_state(self) -> None:
        """Ground truth of the current time (base pose first: the renderer pairs them)."""
        (q, qd, _), a = self.arm.state(), self.arm
        base, joints = ground_truth(self.names, a.t, a.base_pose(), q, qd, a.tau_applied)
        base.header.stamp = joints.header.stamp = self.stamp()
        self.pub_base.publish(base)
        self.pub_gt.publish(joints)

    def publish_tick(self) -> None:
        """Ground truth, events, /clock and the lockstep tick for the current time."""
        stamp = self.stamp()
        self.publish_state()
        for ev in self.arm.pop_events():
            t = ev.t + self.wall0_ns * 1e-9
            self.pub_events.publish(event({"t": t, "kind": ev.kind, **ev.detail}))
            self.get_logger().info(f"event at {ev.t:.3f} s: {ev.kind} {ev.detail}")
        if not self.driver:
            self.pub_clock.publish(Clock(clock=stamp))
            self.pub_tick.publish(Clock(clock=stamp))
        if self.sim.diagnostics_due:
            self.publish_diagnostics()
        self.log_events(self.sim.progress())

    def publish_diagnostics(self) -> None:
        message, level, values = self.sim.status()
        self.pub_diag.publish(
            diagnostics("sim_hardware", message, values, self.arm.t, self.sim.robot, level)
        )

    def close(self) -> None:
        self.arm.close()


def main(argv=None) -> int:
    """Entry point: ``python -m visarm_sim_hardware --ros-args -p scenario:=FILE``."""
    return run(SimHardwareNode, argv)
