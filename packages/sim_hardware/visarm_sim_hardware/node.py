"""sim_hardware — stands in for the encoderless arm.

Runs :class:`visarm_core.sim_arm.SimRun` (PyBullet physics) in control ticks, takes commands
on ``/arm/joint_commands`` (only the graph's own controller's, signed with the run's key; the
mode is the scenario's) and publishes ``/clock``, the lockstep tick and the ground truth
(``/sim/ground_truth/...``: for the renderer, recorder and metrics only, never the pipeline).
"""

from __future__ import annotations

from geometry_msgs.msg import PoseStamped
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from visarm_core.sim_arm import SimRun
from visarm_ros import topics
from visarm_ros.codecs import command_signed, diagnostics, event, ground_truth
from visarm_ros.convert import parse_joint_command, stamp_ns, steady_clock, to_time
from visarm_ros.lockstep import LockstepCoordinator
from visarm_ros.node_base import VisarmNode
from visarm_ros.node_main import run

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
        self.started, self.last_seen_ns = False, -1  # the stamp of the last command, valid or not
        self.pub_clock = self.create_publisher(Clock, topics.CLOCK_TOPIC, topics.CLOCK)
        self.pub_tick = self.create_publisher(Clock, topics.TICK, topics.LATCHED)
        self.pub_gt = self.create_publisher(JointState, topics.GT_JOINTS, topics.RELIABLE)
        self.pub_base = self.create_publisher(PoseStamped, topics.GT_BASE, topics.RELIABLE)
        self.pub_events = self.create_publisher(String, topics.GT_EVENTS, topics.RELIABLE)
        self.create_subscription(
            JointState, topics.JOINT_COMMANDS, self.on_command, topics.RELIABLE
        )
        coord = LockstepCoordinator(
            self, p.participants if p.lockstep else [], p.observers, p.lockstep and self.advance
        )
        self.lockstep, self.start_gate = (coord, None) if p.lockstep else (None, coord)
        self.create_timer(p.resend_s, self.resend, clock=steady_clock())
        period = self.sim.tick_dt / p.real_time_factor if p.real_time_factor > 0 else 0.0
        self.create_timer(period if not p.lockstep else 0.05, self.advance, clock=steady_clock())
        mode = "lockstep with " + ", ".join(p.participants) if p.lockstep else "free-running"
        self.get_logger().info(f"{self.sim.describe()}, {mode}")

    def on_command(self, msg: JointState) -> None:
        """Authenticate, validate and apply a command; a refused one never moves the arm."""
        if self.authority is None or not command_signed(msg, self.authority):
            # not the graph's controller: refused, counted, reported (and no answer to a tick)
            self.log_events(self.sim.refuse_foreign())
            if self.sim.foreign == 1:  # then with the periodic diagnostics
                self.publish_diagnostics()
            return
        self.last_seen_ns = max(self.last_seen_ns, stamp_ns(msg.header.stamp))
        sp = self.arm.spec
        try:
            parsed = parse_joint_command(msg, self.names, sp.lower, sp.upper, sp.torque_limit)
        except ValueError as e:
            parsed = e
        events, ok = self.sim.command(parsed)
        self.log_events(events)
        if not ok:
            self.publish_diagnostics()
        if self.lockstep:
            self.advance()

    def _ready_to_step(self) -> bool:
        tick_ns, src = stamp_ns(to_time(self.arm.t)), self.p.command_source
        return self.lockstep is None or (
            self.started and self.lockstep.ready_to_step(tick_ns, src, self.last_seen_ns)
        )

    def advance(self) -> None:
        """Publish the first tick, or step once every participant is done."""
        if self.finished.done():
            return
        if not self.started:
            gate = self.lockstep or self.start_gate
            go, events = gate.may_start(None if self.lockstep else self.p.start_timeout_s)
            self.log_events(events)
            if not go:
                return
            self.started = True
            self.sim.start()
            self.publish_tick()
            return
        while self._ready_to_step():
            if self.sim.over and self.p.end_action == "exit":
                self.publish_diagnostics()
                self.get_logger().info(self.sim.summary())
                self.finished.set_result(0)
                return
            self.log_events(self.sim.step())
            self.publish_tick()
            if self.lockstep is None:
                return

    def publish_state(self) -> None:
        """Ground truth of the current time (base pose first: the renderer pairs them)."""
        q, qd, _ = self.arm.state()
        a = self.arm
        base, joints = ground_truth(self.names, a.t, a.base_pose(), q, qd, a.tau_applied)
        self.pub_base.publish(base)
        self.pub_gt.publish(joints)

    def publish_tick(self) -> None:
        """Ground truth, events, /clock and the lockstep tick for the current time."""
        stamp = to_time(self.arm.t)
        self.publish_state()
        for ev in self.arm.pop_events():
            self.pub_events.publish(event({"t": ev.t, "kind": ev.kind, **ev.detail}))
            self.get_logger().info(f"event at {ev.t:.3f} s: {ev.kind} {ev.detail}")
        self.pub_clock.publish(Clock(clock=stamp))
        self.pub_tick.publish(Clock(clock=stamp))
        if self.sim.diagnostics_due:
            self.publish_diagnostics()
        self.log_events(self.sim.progress())

    def resend(self) -> None:
        """Re-publish the tick (lockstep: a lost message must not stall); name who is late."""
        if self.started and self.lockstep is not None and not self.finished.done():
            self.publish_state()
            self.pub_tick.publish(Clock(clock=to_time(self.arm.t)))
        elif not self.started:
            self.log_events((self.lockstep or self.start_gate).overdue())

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
