"""controller — sends joint commands to the arm, one per control tick.

Modes (the scenario's ``controller.mode``): ``open_loop`` (the reference as position commands),
``kinematic`` (closed loop on the camera estimates, position-commanded; before the first or on a
stale estimate it holds the last good one) and the torque modes. Every tick it publishes the
reference (``/controller/reference``; the explorer's command while it explores, flagged
probing) and a command (``/arm/joint_commands``) stamped with the tick time. In lockstep the
ticks are the simulator's, and with ``explorer: true`` it waits each tick for
``/constraint_explorer/command``; outside lockstep it ticks on its own steady timer at the
scenario's ``controller.rate_hz`` on its ROS clock (a real arm's wall clock), starts the task at
the first estimate (:class:`visarm_core.arbitration.TaskStart`) and follows the explorer's
newest command while it is fresh. While the explorer explores its command is sent instead; the
constraints it publishes are projected out of later command steps. Core: :class:`visarm_core.
arbitration.CommandArbiter`, :mod:`visarm_core.kinematic_control`, :mod:`.torque_control`.
"""

from __future__ import annotations

import numpy as np
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from visarm_core.arbitration import CommandArbiter, TaskStart
from visarm_core.model import RobotModel
from visarm_core.robots import deg_to_q
from visarm_core.trajectory import Delayed, make_trajectory
from visarm_ros import topics
from visarm_ros.codecs import decode_estimate, joint_command, reference
from visarm_ros.convert import from_time, parse_constraint, stamp_ns, steady_clock
from visarm_ros.node_base import VisarmNode
from visarm_ros.node_main import run

from .explorer_link import ExplorerLink
from .params import ControllerParams


class ControllerNode(VisarmNode):
    """Reference (+ estimates) -> commands, at the simulator's tick or on its own timer."""

    def __init__(self):
        super().__init__("controller", ControllerParams)
        cfg = self.scenario.controller
        self.authority = self.command_authority(self.p.command_key_file, required=True)
        self.model = RobotModel(self.spec)
        home = deg_to_q(self.spec, self.scenario.home_deg)
        # t0 = 0: the task's time is the tick time (lockstep); else set at the task's start
        self.traj = Delayed(make_trajectory(self.scenario, self.model), 0.0, home)
        self.arb = CommandArbiter(self.model, self.traj, cfg, home, self.latency_s)
        self.start = TaskStart(self.arb.closed_loop, self.p.start_timeout_s)
        self.last_tick, self.last_cmd, self.status_source = -1, None, self.arb.status
        self.n_refs, self.have_estimate = 0, False  # references published (lockstep acks)
        self.pending = None  # tick waiting for the estimator / the explorer (lockstep)
        self.explorer = ExplorerLink(self, self.arb, cfg.stale_timeout_s)
        self.pub_cmd = self.create_publisher(JointState, topics.JOINT_COMMANDS, topics.RELIABLE)
        self.pub_ref = self.create_publisher(JointState, topics.REFERENCE, topics.RELIABLE)
        subs = []
        if self.p.lockstep:
            subs.append(self.create_subscription(Clock, topics.TICK, self.on_tick, topics.LATCHED))
        else:
            self.create_timer(1.0 / cfg.rate_hz, self.on_timer, clock=steady_clock())
        if self.arb.closed_loop:
            subs.append(
                self.create_subscription(
                    JointState, topics.ESTIMATE, self.on_estimate, topics.RELIABLE
                )
            )
        if self.p.explorer:
            subs.append(self.explorer.subscribe(self.try_step))
            self.create_subscription(
                Float64MultiArray, topics.EXPLORER_CONSTRAINT, self.on_constraint, topics.LATCHED
            )
        self.lockstep = self.participant(wait_for=subs)
        self.gate = None
        if self.arb.closed_loop:
            self.gate = self.upstream_gate([self.p.upstream], lambda stamp: self.try_step())
        clock = "simulator's ticks" if self.p.lockstep else f"own timer at {cfg.rate_hz:g} Hz"
        self.get_logger().info(
            f"{self.arb.describe()}, trajectory {self.scenario.trajectory.type}, {clock}"
        )

    def on_estimate(self, msg: JointState) -> None:
        e = self.decoded(lambda m: decode_estimate(m, self.names, velocity=True), msg, "estimate")
        if e is not None:
            self.arb.set_estimate(e.t, e.q, e.qd, e.observable)
            self.have_estimate = True
        if self.gate:
            self.gate.processed(self.gate.upstream[0])

    def on_constraint(self, msg: Float64MultiArray) -> None:
        try:
            space, kind, L, _ = parse_constraint(msg)
        except ValueError as e:
            self.get_logger().warn(f"constraint ignored: {e}")
            space, kind, L = "joint", "none", np.zeros((0, self.spec.n))
        self.arb.add_constraint(space, kind, L)
        self.get_logger().info(f"{space} constraint in force: {kind}, {L.shape[0]} row(s)")
        self.try_step()

    def on_tick(self, msg: Clock) -> None:
        ns = stamp_ns(msg.clock)
        if ns <= self.last_tick:  # a re-sent tick: answer again (the command too: a flood of
            if ns == self.last_tick and self.last_cmd is not None:  # foreign ones may have
                self.pub_cmd.publish(self.last_cmd)  # crowded it out), compute nothing new
            self.lockstep.done(msg.clock, msg.clock, outputs=self.n_refs)
            return
        self.pending = msg.clock
        self.try_step()

    def try_step(self) -> None:
        """Lockstep: the pending tick's command once its estimate and explorer command are in."""
        if self.pending is None:
            return
        ns = stamp_ns(self.pending)
        if self.gate is not None and self.gate.last_ready < ns:
            return  # the estimate for this tick is not in yet
        ready, q_explore = self.explorer.for_tick(ns) if self.p.explorer else (True, None)
        if not ready:
            return  # the explorer's command for this tick is not in yet
        stamp, self.pending, self.last_tick = self.pending, None, ns
        self.send(stamp, q_explore)
        self.lockstep.done(stamp, stamp, outputs=self.n_refs)

    def on_timer(self) -> None:
        """Outside lockstep: this period's command on the node's clock, once the task runs."""
        stamp = self.get_clock().now().to_msg()
        t = from_time(stamp)
        starting = self.start.epoch is None
        go, events = self.start.poll(t, self.have_estimate)
        self.log_events(events)
        if not go:
            return  # no command: the arm's driver holds it
        if starting:  # the task's time 0 is now
            self.traj.start_at(self.start.epoch)
        self.send(stamp, self.explorer.newest(t) if self.p.explorer else None)

    def send(self, stamp, q_explore) -> None:
        """The arbiter's command for ``stamp`` and the reference it followed."""
        t = from_time(stamp)
        out = self.arb.tick(t, q_explore)
        self.log_events(out.events)
        self.pub_ref.publish(reference(self.names, stamp, out.q_des, out.qd_des, out.probing))
        self.n_refs += 1
        self.last_cmd = joint_command(self.names, stamp, out.kind, out.values, self.authority)
        self.pub_cmd.publish(self.last_cmd)


def main(argv=None) -> int:
    """Entry point: ``python -m visarm_controller --ros-args -p scenario:=FILE``."""
    return run(ControllerNode, argv)
