"""controller — sends joint commands to the arm, one per control tick.

Modes (the scenario's ``controller.mode``): ``open_loop`` (the reference as position commands),
``kinematic`` (closed loop on the camera estimates, position-commanded; before the first or on a
stale estimate it holds the last good one) and the torque modes. Every tick it publishes the
reference (``/controller/reference``; the explorer's command while it explores, flagged
probing) and a command (``/arm/joint_commands``) stamped with the tick time. With
``explorer: true`` it waits each tick for ``/constraint_explorer/command``: while the explorer
explores its command is sent instead; the constraints it publishes are projected out of later
command steps. Core: :class:`visarm_core.arbitration.CommandArbiter` (task / takeover /
projection / resume), :mod:`visarm_core.kinematic_control`, :mod:`visarm_core.torque_control`.
"""

from __future__ import annotations

import numpy as np
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from visarm_core.arbitration import CommandArbiter
from visarm_core.model import RobotModel
from visarm_core.robots import deg_to_q
from visarm_core.trajectory import make_trajectory
from visarm_ros import topics
from visarm_ros.codecs import (
    decode_estimate,
    decode_explorer_command,
    joint_command,
    reference,
)
from visarm_ros.convert import from_time, parse_constraint, stamp_ns
from visarm_ros.node_base import VisarmNode
from visarm_ros.node_main import run

from .params import ControllerParams


class ControllerNode(VisarmNode):
    """Reference (+ estimates) -> commands, at the simulator's tick."""

    def __init__(self):
        super().__init__("controller", ControllerParams)
        cfg = self.scenario.controller
        self.authority = self.command_authority(self.p.command_key_file, required=True)
        self.model = RobotModel(self.spec)
        home = deg_to_q(self.spec, self.scenario.home_deg)
        self.arb = CommandArbiter(
            self.model, make_trajectory(self.scenario, self.model), cfg, home
        )
        self.last_tick, self.status_source = -1, self.arb.status
        self.n_refs = 0  # references published (announced in lockstep acks)
        self.pending = None  # tick waiting for the estimator / the explorer (lockstep)
        self.explorer_cmds: dict[int, JointState] = {}  # tick ns -> the explorer's command for it
        self.pub_cmd = self.create_publisher(JointState, topics.JOINT_COMMANDS, topics.RELIABLE)
        self.pub_ref = self.create_publisher(JointState, topics.REFERENCE, topics.RELIABLE)
        subs = [self.create_subscription(Clock, topics.TICK, self.on_tick, topics.LATCHED)]
        if self.arb.closed_loop:
            subs.append(
                self.create_subscription(
                    JointState, topics.ESTIMATE, self.on_estimate, topics.RELIABLE
                )
            )
        if self.p.explorer:
            subs.append(
                self.create_subscription(
                    JointState, topics.EXPLORER_COMMAND, self.on_explorer_command, topics.RELIABLE
                )
            )
            self.create_subscription(
                Float64MultiArray, topics.EXPLORER_CONSTRAINT, self.on_constraint, topics.LATCHED
            )
        self.lockstep = self.participant(wait_for=subs)
        self.gate = None
        if self.arb.closed_loop:
            self.gate = self.upstream_gate([self.p.upstream], lambda stamp: self.try_step())
        trajectory = self.scenario.trajectory.type
        self.get_logger().info(f"{self.arb.describe()}, trajectory {trajectory}")

    def on_estimate(self, msg: JointState) -> None:
        e = self.decoded(lambda m: decode_estimate(m, self.names, velocity=True), msg, "estimate")
        if e is not None:
            self.arb.set_estimate(e.t, e.q, e.qd, e.observable)
        if self.gate:
            self.gate.processed(self.gate.upstream[0])

    def on_explorer_command(self, msg: JointState) -> None:
        ns = stamp_ns(msg.header.stamp)
        if ns > self.last_tick:
            self.explorer_cmds[ns] = msg
        self.try_step()

    def on_constraint(self, msg: Float64MultiArray) -> None:
        try:
            space, kind, L, _ = parse_constraint(msg)
        except ValueError as e:
            self.get_logger().warn(f"constraint ignored: {e}")
            space, kind, L = "joint", "none", np.zeros((0, self.spec.n))
        self.arb.add_constraint(space, kind, L)
        self.get_logger().info(f"{space} constraint in force: {kind}, {L.shape[0]} row(s)")
        self.try_step()

    def _explorer_command(self, ns: int):
        """(ready, joint command or None) of the explorer for tick ``ns``."""
        msg = self.explorer_cmds.get(ns)
        if msg is None:
            return False, None
        c = self.decoded(lambda m: decode_explorer_command(m, self.names), msg, "explorer command")
        if c is None:
            return True, None
        if c.constraints_published > len(self.arb.constraints):
            return False, None  # a constraint it published is not in yet
        return True, c.q

    def on_tick(self, msg: Clock) -> None:
        ns = stamp_ns(msg.clock)
        if ns <= self.last_tick:  # a re-sent tick: answer again, compute nothing new
            self.lockstep.done(msg.clock, msg.clock, outputs=self.n_refs)
            return
        self.pending = msg.clock
        self.try_step()

    def try_step(self) -> None:
        if self.pending is None:
            return
        ns = stamp_ns(self.pending)
        if self.gate is not None and self.gate.last_ready < ns:
            return  # the estimate for this tick is not in yet
        q_explore = None
        if self.p.explorer:
            ready, q_explore = self._explorer_command(ns)
            if not ready:
                return  # the explorer's command for this tick is not in yet
            self.explorer_cmds = {k: v for k, v in self.explorer_cmds.items() if k > ns}
        stamp, self.pending, self.last_tick = self.pending, None, ns
        t = from_time(stamp)
        out = self.arb.tick(t, q_explore)
        self.log_events(out.events)
        self.pub_ref.publish(reference(self.names, t, out.q_des, out.qd_des, out.probing))
        self.n_refs += 1
        self.pub_cmd.publish(
            joint_command(self.names, stamp, out.kind, out.values, self.authority)
        )
        self.lockstep.done(stamp, stamp, outputs=self.n_refs)


def main(argv=None) -> int:
    """Entry point: ``python -m visarm_controller --ros-args -p scenario:=FILE``."""
    return run(ControllerNode, argv)
