"""sim_hardware's ``visarm`` mode: the simulator as the graph's clock.

Commands on ``/arm/joint_commands``, only the graph's own controller's (signed with the run's
key; others are refused, counted, reported). In lockstep it publishes tick ``k + 1`` once every
participant is done with tick ``k`` and the controller's command for it is in
(:class:`visarm_ros.lockstep.LockstepCoordinator`), re-sending a tick not acknowledged within
``resend_s``; free-running it ticks every ``tick_dt / real_time_factor`` of wall time, once the
run's nodes are up (or after ``start_timeout_s``). Stamps are sim time from 0.
"""

from __future__ import annotations

from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from visarm_ros import topics
from visarm_ros.codecs import command_signed
from visarm_ros.convert import stamp_ns, steady_clock, to_time
from visarm_ros.lockstep import LockstepCoordinator


class GraphMode:
    """Wires a :class:`SimHardwareNode` as the graph's simulated arm and clock."""

    def __init__(self, node, p):
        self.node, self.p = node, p
        node.create_subscription(
            JointState, topics.JOINT_COMMANDS, self.on_command, topics.RELIABLE
        )
        coord = LockstepCoordinator(
            node, p.participants if p.lockstep else [], p.observers, p.lockstep and self.advance
        )
        self.lockstep, self.start_gate = (coord, None) if p.lockstep else (None, coord)
        self.last_seen_ns = -1  # the stamp of the last command, valid or not
        self._resend_tick = -1  # the tick the last resend timer found [ns]
        node.create_timer(p.resend_s, self.resend, clock=steady_clock())
        period = node.sim.tick_dt / p.real_time_factor if p.real_time_factor > 0 else 0.0
        node.create_timer(period if not p.lockstep else 0.05, self.advance, clock=steady_clock())
        mode = "lockstep with " + ", ".join(p.participants) if p.lockstep else "free-running"
        node.get_logger().info(f"{node.sim.describe()}, {mode}")

    def on_command(self, msg: JointState) -> None:
        """Authenticate, validate and apply a command; a refused one never moves the arm."""
        node = self.node
        if node.authority is None or not command_signed(msg, node.authority):
            # not the graph's controller: refused, counted, reported (and no answer to a tick)
            node.log_events(node.sim.refuse_foreign())
            if node.sim.foreign == 1:  # then with the periodic diagnostics
                node.publish_diagnostics()
            return
        ns = stamp_ns(msg.header.stamp)
        if self.lockstep and ns <= self.last_seen_ns:
            return  # the controller's re-send of a command already applied
        self.last_seen_ns = max(self.last_seen_ns, ns)
        node.apply(node.parse_command(msg))
        if self.lockstep:
            self.advance()

    def _tick_ns(self) -> int:
        """The current tick's stamp [ns]."""
        return stamp_ns(to_time(self.node.arm.t))

    def _ready_to_step(self) -> bool:
        src = self.p.command_source
        return self.lockstep is None or (
            self.node.started
            and self.lockstep.ready_to_step(self._tick_ns(), src, self.last_seen_ns)
        )

    def advance(self) -> None:
        """Publish the first tick, or step once every participant is done."""
        node = self.node
        if node.finished.done():
            return
        if not node.started:
            gate = self.lockstep or self.start_gate
            go, events = gate.may_start(None if self.lockstep else self.p.start_timeout_s)
            node.log_events(events)
            if not go:
                return
            node.started = True
            node.sim.start()
            node.publish_tick()
            return
        while self._ready_to_step() and node.tick():
            if self.lockstep is None:
                return

    def resend(self) -> None:
        """Re-publish a tick that has waited since the last call (every ``resend_s``: lockstep
        must not stall on a lost message), not one the run has just moved to; name who is
        late."""
        node = self.node
        if node.started and self.lockstep is not None and not node.finished.done():
            tick = self._tick_ns()
            if tick == self._resend_tick:
                node.publish_state()
                node.pub_tick.publish(Clock(clock=node.stamp()))
            self._resend_tick = tick
            node.log_events(self.lockstep.stalled(tick, self.p.command_source, self.last_seen_ns))
        elif not node.started:
            node.log_events((self.lockstep or self.start_gate).overdue())
