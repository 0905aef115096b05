"""sim_hardware — stands in for the encoderless arm.

Runs :class:`visarm_core.sim_arm.SimArm` (PyBullet physics) in control
ticks, takes ``JointState`` commands on ``/arm/joint_commands`` and
publishes ``/clock`` and the ground truth (``/sim/ground_truth/...``, for
the camera simulator, recorder and metrics only — never for the pipeline).

Parameters: ``scenario`` (path), ``physics_rate_hz`` (1000), ``tick_rate_hz``
(100), ``lockstep`` (true), ``participants`` (node names the lockstep waits
for), ``command_source`` (participant whose output is the command),
``watchdog_timeout_s`` (0.2), ``end_action`` (``exit`` | ``continue``),
``real_time_factor`` (pace when not in lockstep; 0 = as fast as possible).
"""

from __future__ import annotations

import json
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from visarm_core.authority import load_authority
from visarm_core.sim_arm import CommandWatchdog, SimArm
from visarm_core.torque_control import TORQUE_MODES
from visarm_ros import topics
from visarm_ros.codecs import command_signed, diagnostics
from visarm_ros.convert import (
    CommandError,
    joint_state,
    parse_joint_command,
    pose_stamped,
    stamp_ns,
    steady_clock,
    to_time,
)
from visarm_ros.lockstep import LockstepCoordinator
from visarm_ros.node_base import VisarmNode
from visarm_ros.node_main import ConfigError, run

from .params import SimHardwareParams


class SimHardwareNode(VisarmNode):
    """PyBullet arm behind a JointState command interface."""

    def __init__(self):
        super().__init__("sim_hardware", SimHardwareParams)
        p = self.p
        self.arm = SimArm(self.scenario, 1.0 / p.physics_rate_hz, p.servo_gain, p.accel_limit)
        self.names = list(self.arm.spec.joint_names)
        self.tick_dt = 1.0 / p.tick_rate_hz
        self.k = 0
        self.finished = Future()
        self.guard = CommandWatchdog(self.arm, p.watchdog_timeout_s)
        # who may command, and how: the run's key; effort only for a torque-controlled scenario
        # (its holds are position commands), never switched by a message
        try:
            self.authority = load_authority(p.command_key_file)
        except ValueError as e:
            raise ConfigError(str(e)) from None
        torque = self.scenario["controller"]["mode"] in TORQUE_MODES
        self.modes = ("effort", "position") if torque else ("position",)
        self.foreign = 0
        if self.authority is None:
            self.get_logger().error(
                "no command_key_file: every command is refused (visarm run/up set one per run)"
            )
        self._last_reject_log = -1e9
        self._wall0 = None
        self._created, self._warned = time.monotonic(), False
        self.last_seen_ns = -1  # stamp of the last command received, valid or not
        # publishers / subscribers
        self.pub_clock = self.create_publisher(Clock, topics.CLOCK_TOPIC, topics.CLOCK)
        self.pub_tick = self.create_publisher(Clock, topics.TICK, topics.LATCHED)
        self.pub_gt = self.create_publisher(JointState, topics.GT_JOINTS, topics.RELIABLE)
        self.pub_base = self.create_publisher(
            type(pose_stamped(np.eye(4), 0, "")), topics.GT_BASE, topics.RELIABLE
        )
        self.pub_events = self.create_publisher(String, topics.GT_EVENTS, topics.RELIABLE)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.RELIABLE)
        self.create_subscription(
            JointState, topics.JOINT_COMMANDS, self.on_command, topics.RELIABLE
        )
        self.lockstep = None
        if p.lockstep:
            self.lockstep = LockstepCoordinator(
                self, p.participants, p.observers, on_ack=self.advance
            )
            self.create_timer(p.resend_s, self.resend, clock=steady_clock())
        period = self.tick_dt / p.real_time_factor if p.real_time_factor > 0 else 0.0
        self.create_timer(period if not p.lockstep else 0.05, self.advance, clock=steady_clock())
        self.started = False
        mode = "lockstep with " + ", ".join(p.participants) if p.lockstep else "free-running"
        self.get_logger().info(
            f"scenario '{self.scenario['name']}' ({self.scenario['robot']}, "
            f"{self.scenario['duration_s']} s), {mode}"
        )

    # ------------------------------------------------------------ commands
    def on_command(self, msg: JointState) -> None:
        """Authenticate, validate and apply a command; a refused one never moves the arm."""
        if self.authority is None or not command_signed(msg, self.authority):
            # not the graph's controller: refused, counted, reported (and it does not count as
            # the controller's answer to a tick either)
            self.foreign += 1
            if self.foreign == 1 or self.foreign % 1000 == 0:
                self.get_logger().error(
                    f"refused {self.foreign} command(s) not signed by this graph's controller "
                    "(another process on the domain?)"
                )
            if self.foreign == 1:  # then with the periodic diagnostics (a flood is no amplifier)
                self.publish_diagnostics()
            return
        self.last_seen_ns = max(self.last_seen_ns, stamp_ns(msg.header.stamp))
        try:
            mode, vals = parse_joint_command(
                msg,
                self.names,
                self.arm.spec.lower,
                self.arm.spec.upper,
                self.arm.spec.torque_limit,
            )
            if mode not in self.modes:
                raise CommandError(
                    f"{mode} commands refused: this arm is configured for {self.modes[0]} control"
                )
        except CommandError as e:
            self.guard.reject()
            now = time.monotonic()
            if now - self._last_reject_log > 1.0:
                self.get_logger().warn(f"rejected command #{self.guard.rejected}: {e}")
                self._last_reject_log = now
            self.publish_diagnostics()
            if self.lockstep:
                self.advance()
            return
        event = self.guard.accept(mode, vals)
        if event:
            self.get_logger().info(event)
        if self.lockstep:
            self.advance()

    # ------------------------------------------------------------ ticking
    def _ready_to_step(self) -> bool:
        if self.lockstep is None:
            return True
        if not self.started:
            return False
        tick_ns = stamp_ns(to_time(self.arm.t))
        if not self.lockstep.all_done(tick_ns):
            return False
        src = self.p.command_source
        want = self.lockstep.output_ns.get(src, -1)
        return src not in self.lockstep.done_ns or want < 0 or self.last_seen_ns >= want

    def advance(self) -> None:
        """Publish the first tick, or step once every participant is done."""
        if self.finished.done():
            return
        if not self.started:
            if self.lockstep is not None and not self.lockstep.all_ready():
                return
            self.started = True
            self._wall0 = time.monotonic()
            self.publish_tick()
            return
        while self._ready_to_step():
            if self.arm.t >= self.scenario["duration_s"] - 1e-9 and self.p.end_action == "exit":
                self.finish()
                return
            event = self.guard.step(self.tick_dt)
            if event:
                self.get_logger().warn(event)
            self.k += 1
            self.publish_tick()
            if self.lockstep is None:
                return

    def publish_state(self) -> None:
        """Ground truth of the current time (base pose first, then joints)."""
        t = self.arm.t
        q, qd, _ = self.arm.state()
        self.pub_base.publish(
            pose_stamped(self.arm.base_pose(), t, "world")
        )  # effort: the torques applied
        self.pub_gt.publish(
            joint_state(self.names, t, q, qd, self.arm.tau_applied, frame_id="ground_truth")
        )

    def publish_tick(self) -> None:
        """Ground truth, events, /clock and the lockstep tick for the current time."""
        t = self.arm.t
        stamp = to_time(t)
        self.publish_state()
        for ev in self.arm.pop_events():
            self.pub_events.publish(
                String(data=json.dumps({"t": ev.t, "kind": ev.kind, **ev.detail}))
            )
            self.get_logger().info(f"event at {ev.t:.3f} s: {ev.kind} {ev.detail}")
        self.pub_clock.publish(Clock(clock=stamp))
        self.pub_tick.publish(Clock(clock=stamp))
        if self.k % int(round(1.0 / self.tick_dt)) == 0:
            self.publish_diagnostics()
        every = max(1, int(round(self.scenario["duration_s"] / 10 / self.tick_dt)))
        if self.k % every == 0 and self.k:
            self.get_logger().info(
                f"progress: sim time {t:.1f} / "
                f"{self.scenario['duration_s']:.1f} s, "
                f"real-time factor {self.real_time_factor():.2f}"
            )

    def resend(self) -> None:
        """Re-publish the current tick (a lost message must not stall lockstep)."""
        if self.started and not self.finished.done():
            self.publish_state()
            self.pub_tick.publish(Clock(clock=to_time(self.arm.t)))
        elif not self.started and self.lockstep is not None:
            waiting = self.lockstep.missing()
            if waiting and (time.monotonic() - self._created) > 5.0 and not self._warned:
                self._warned = True
                self.get_logger().warn(f"waiting for lockstep participants: {', '.join(waiting)}")

    def real_time_factor(self) -> float:
        """Simulated seconds per wall second since the first tick."""
        if self._wall0 is None:
            return 0.0
        return self.arm.t / max(time.monotonic() - self._wall0, 1e-9)

    def publish_diagnostics(self) -> None:
        values = {
            "foreign_commands": self.foreign,
            "sim_time_s": f"{self.arm.t:.3f}",
            "real_time_factor": f"{self.real_time_factor():.3f}",
            "accepted_commands": self.guard.accepted,
            "rejected_commands": self.guard.rejected,
            "mode": self.arm.mode,
            "ticks": self.k,
        }
        message = "watchdog hold" if self.guard.holding else "running"
        level = "ok"
        if self.foreign:
            message, level = f"{self.foreign} foreign command(s) refused; {message}", "error"
        self.pub_diag.publish(
            diagnostics("sim_hardware", message, values, self.arm.t, self.scenario["robot"], level)
        )

    def finish(self) -> None:
        """End of scenario: final diagnostics, summary line, complete ``finished``."""
        self.publish_diagnostics()
        self.get_logger().info(
            f"scenario done: {self.arm.t:.2f} s simulated in "
            f"{time.monotonic() - self._wall0:.2f} s wall "
            f"(real-time factor {self.real_time_factor():.2f}), {self.guard.accepted} commands "
            "accepted, "
            f"{self.guard.rejected} rejected"
        )
        self.finished.set_result(0)

    def close(self) -> None:
        self.arm.close()


def main(argv=None) -> int:
    """Entry point: ``python -m visarm_sim_hardware --ros-args -p scenario:=FILE``."""
    return run(SimHardwareNode, argv)
