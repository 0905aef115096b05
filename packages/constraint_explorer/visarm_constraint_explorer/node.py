"""constraint_explorer — explores a contact and publishes the constraint it finds.

Settings: the scenario's ``exploration``. On a contact (``/contact/events``, with
``on_contact``) or a request (``std_srvs/Trigger`` ``/constraint_explorer/explore``) it takes
over the command stream, holds the arm at the last estimate and runs the moves of
:class:`visarm_core.exploration.Explorer` (``space``: ``joint``, ``cartesian`` or ``both``,
joint first), publishes each estimate on ``/constraint_explorer/constraint``
(:func:`visarm_ros.convert.constraint_msg`) and hands back: the controller then projects its
commands onto the allowed motions. Its command stream
(:func:`visarm_ros.codecs.explorer_command`), ``/constraint_explorer/command`` stamped ``t``
for every tick ``t`` (outside lockstep: on a timer while exploring, then one idle command), is
computed from what it knew at the end of the previous tick, so the controller can wait for it
without a cycle; in lockstep it takes each tick's estimates and events once the estimator and
the contact detector are done with the tick (deterministic).
"""

from __future__ import annotations

from dataclasses import dataclass

from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger

from visarm_core.exploration import ExplorationSession
from visarm_core.model import RobotModel
from visarm_core.params import param
from visarm_core.sync import DueBuffer
from visarm_ros import topics
from visarm_ros.codecs import decode_event, explorer_command, joint_vector
from visarm_ros.convert import constraint_msg, from_time, stamp_ns, steady_clock
from visarm_ros.node_base import NodeParams, VisarmNode
from visarm_ros.node_main import log_at, run


@dataclass(frozen=True)
class ConstraintExplorerParams(NodeParams):
    """The node's parameters (what to explore is the scenario's ``exploration``)."""

    start_delay_s: float = param(0.3, "from the trigger to the first move", "s", low=0.0)
    upstream: list = param(
        ["state_estimator", "contact_detector"], "the lockstep participants it waits for"
    )


class ConstraintExplorerNode(VisarmNode):
    """Contact -> exploration (command takeover) -> constraint estimate."""

    def __init__(self):
        super().__init__("constraint_explorer", ConstraintExplorerParams)
        x = self.scenario.exploration
        self.session = ExplorationSession(RobotModel(self.spec), x, self.p.start_delay_s)
        self.status_source = self.session.status
        self.pending_est = DueBuffer(self.latency_s)  # each estimate due at its stamp + latency
        self.pending_ev: list[tuple[float, dict]] = []
        self.last_cmd_tick = -1
        self.pub_cmd = self.create_publisher(JointState, topics.EXPLORER_COMMAND, topics.RELIABLE)
        self.pub_constraint = self.create_publisher(
            Float64MultiArray, topics.EXPLORER_CONSTRAINT, topics.LATCHED
        )
        subs = [
            self.create_subscription(
                JointState, topics.ESTIMATE, self.on_estimate, topics.RELIABLE
            ),
            self.create_subscription(
                String, topics.CONTACT_EVENTS, self.on_event, topics.RELIABLE
            ),
        ]
        self.timer = None
        if self.p.lockstep:
            subs.append(self.create_subscription(Clock, topics.TICK, self.on_tick, topics.LATCHED))
        else:  # the controller's rate, on the node's clock (the controller's), while exploring
            rate = self.scenario.controller.rate_hz
            self.timer = self.create_timer(1.0 / rate, self.on_timer, clock=steady_clock())
            self.timer.cancel()  # idle: no command is the task's command (a wake saved per tick)
        self.create_service(Trigger, topics.EXPLORER_SERVICE, self.on_request)
        self.lockstep = self.participant(wait_for=subs[:1] + subs[2:])
        self.gate = self.upstream_gate(self.p.upstream, self.on_tick_done)
        self.get_logger().info(f"space {x.space}, explores on contact {x.on_contact}")

    # ------------------------------------------------------------ inputs
    def on_estimate(self, msg: JointState) -> None:
        self.pending_est.add(from_time(msg.header.stamp), msg)
        if self.gate:
            self.gate.processed("state_estimator")
        else:
            self.on_tick_done(msg.header.stamp)

    def on_event(self, msg: String) -> None:
        ev = self.decoded(decode_event, msg, "contact event")
        if ev is not None:
            self.pending_ev.append((float(ev["t"]), ev))
        if self.gate and "contact_detector" in self.gate.upstream:
            self.gate.processed("contact_detector")

    def on_request(self, request, response):
        response.success, response.message = self.session.request()
        return response

    # ------------------------------------------------------------ command stream
    def on_tick(self, msg: Clock) -> None:
        ns = stamp_ns(msg.clock)
        t = from_time(msg.clock)
        if ns > self.last_cmd_tick:
            self.last_cmd_tick = ns
            q = self.session.command(t)
            self._cmd = explorer_command(self.names, t, q, self.session.n_published)
        cmd = self._cmd
        cmd.header.stamp = msg.clock
        self.pub_cmd.publish(cmd)
        if self.gate is None:
            self.lockstep.done(msg.clock, msg.clock)

    def on_timer(self) -> None:
        """Outside lockstep: the command for now (after the hand-back's, the timer sleeps)."""
        self.on_tick(Clock(clock=self.get_clock().now().to_msg()))
        if self.session.explorer is None:
            self.timer.cancel()

    # ------------------------------------------------------------ per tick
    def on_tick_done(self, stamp) -> None:
        if stamp is not None:
            t = from_time(stamp)
            ready = self.pending_est.due(t)
            for m in ready:
                q = self.decoded(lambda m: joint_vector(m, self.names), m, "estimate")
                if q is not None:
                    self.session.observe(from_time(m.header.stamp), q)
            events = sorted(e for e in self.pending_ev if e[0] <= t + 1e-9)
            self.pending_ev = [e for e in self.pending_ev if e[0] > t + 1e-9]
            for te, ev in events:
                if self.session.contact(te, ev):
                    self.get_logger().info(
                        f"contact at t={te:.3f} s (joints {ev.get('joints')}): exploring"
                    )
            found, log = self.session.advance(t)
            for c in found:
                self.pub_constraint.publish(constraint_msg(c.space, c.kind, c.L, c.confidence))
            for level, text in log:
                log_at(self.get_logger(), level, text)
            if self.timer and self.timer.is_canceled() and self.session.explorer is not None:
                self.timer.reset()
        if self.gate is not None:
            self.lockstep.done(stamp, stamp)


def main(argv=None) -> int:
    """Entry point: ``python -m visarm_constraint_explorer --ros-args -p scenario:=FILE``."""
    return run(ConstraintExplorerNode, argv)
