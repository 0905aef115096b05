"""What the arm_bridge sends a real arm's controller, ROS-free.

The bridge stands between the graph's controller and a ros2_control-style driver
(forward_command_controller, joint_trajectory_controller). It owns the safety that
sim_hardware owns for the simulated arm — the same :class:`visarm_core.watchdog.CommandWatchdog`
(modes fixed by configuration, the per-command step limit, the hold when commands stop) on a
:class:`BridgeArm`, the arm as the bridge knows it: an arm without encoders, so only what was
last commanded. Holding means re-sending the last position target (position interface) or
zero effort (effort interface); before the first valid command nothing is sent (the driver
keeps its own hold). A latched stop (:meth:`ArmBridge.stop`) refuses every command until
:meth:`ArmBridge.resume`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .params import param
from .robots import RobotSpec
from .watchdog import CommandWatchdog


@dataclass(frozen=True)
class Ros2ControlParams:
    """Which ros2_control controller takes the arm's commands, and how (the bridge sends them
    there; sim_hardware's ros2_control mode listens there as a real driver would)."""

    controller: str = param(
        "forward_position_controller", "the ros2_control controller the commands go to"
    )
    interface: str = param(
        "position",
        "the command interface: position or effort (Float64MultiArray on /<controller>/commands),"
        " trajectory (JointTrajectory on /<controller>/joint_trajectory)",
        choices=("position", "effort", "trajectory"),
    )
    joint_order: list = param([], "the driver's joint order (empty: the robot file's)")


def driver_order(joint_order, names) -> list[str]:
    """The driver's joint order (``joint_order``, empty: the robot's ``names``); ValueError
    when it is not a permutation of ``names``."""
    order = list(joint_order) or list(names)
    if sorted(order) != sorted(names):
        raise ValueError(f"joint_order {order} is not a permutation of {list(names)}")
    return order


@dataclass(frozen=True)
class ArmBridgeParams(Ros2ControlParams):
    """The bridge's parameters (declared by the arm_bridge node)."""

    rate_hz: float = param(100.0, "how often the command is sent", "Hz", low=1.0, high=2000.0)
    watchdog_timeout_s: float = param(
        0.2, "no command this long: hold the last position (or zero effort)", "s", low=0.001
    )
    command_key_file: str = param(
        "", "file holding the run's secret: commands not signed with it are refused (none: all)"
    )
    jump_refuse_steps: float = param(
        10.0,
        "a position target more than this many velocity-limit steps from the last is a fault:"
        " refused (0: limited only)",
        low=0.0,
    )


class BridgeArm:
    """The arm as the bridge knows it (the interface :class:`CommandWatchdog` drives): the last
    position target [rad] or effort [N m], and a clock [s] the bridge advances."""

    def __init__(self, n: int):
        self.t, self.mode = 0.0, "position"
        self.q_cmd: np.ndarray | None = None  # none before the first position command
        self.tau_cmd = np.zeros(n)
        self.n = n

    def command_position(self, q: np.ndarray) -> None:
        self.mode, self.q_cmd = "position", np.asarray(q, float).copy()

    def command_effort(self, tau: np.ndarray) -> None:
        self.mode, self.tau_cmd = "effort", np.asarray(tau, float).copy()

    def hold(self) -> None:
        """Hold: the last position target stays; an effort command goes to zero."""
        self.tau_cmd = np.zeros(self.n)

    def state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What the bridge knows of the arm: its last target (no joint readings)."""
        q = self.q_cmd if self.q_cmd is not None else np.zeros(self.n)
        return q, np.zeros(self.n), self.tau_cmd

    def step(self, dt: float) -> None:
        self.t += dt


class ArmBridge:
    """Commands in (validated elsewhere: names, lengths, NaN / inf, limits), what to send out.

    Args:
        spec: the robot (velocity limits for the step limit); p: :class:`ArmBridgeParams`.
    """

    def __init__(self, spec: RobotSpec, p: ArmBridgeParams):
        self.p, self.arm = p, BridgeArm(spec.n)
        mode = "effort" if p.interface == "effort" else "position"
        step = np.asarray(spec.velocity_limit, float) / p.rate_hz if mode == "position" else None
        self.guard = CommandWatchdog(
            self.arm, p.watchdog_timeout_s, (mode,), step, p.jump_refuse_steps or None
        )
        self.stopped, self.sent = False, 0

    def accept(self, mode: str, values: np.ndarray) -> list[tuple[str, str]]:
        """A validated command; ValueError (refused, the arm unmoved) when stopped or for a mode
        the interface does not take."""
        if self.stopped:
            raise ValueError("stopped (~/stop): commands refused until ~/resume")
        if mode == "position" and self.arm.q_cmd is None and mode in self.guard.modes:
            self.arm.q_cmd = np.asarray(values, float).copy()  # the first: nothing to step from
        return self.guard.accept(mode, values)

    def command(self, parsed: tuple[str, np.ndarray] | ValueError) -> tuple[list, bool]:
        """A parsed command (or the ValueError that refused it): (events, accepted), as
        :meth:`CommandWatchdog.command` counts and reports it."""
        return self.guard.command(parsed, self.accept)

    def stop(self) -> str:
        """Latch a stop: hold now, refuse every command until :meth:`resume`."""
        self.stopped = True
        self.arm.hold()
        self.guard.holding = True
        return "stopped: holding, commands refused until ~/resume"

    def resume(self) -> str:
        self.stopped = False
        return "resumed: commands accepted again"

    def tick(self, dt: float) -> tuple[str, np.ndarray | None, list[tuple[str, str]]]:
        """Advance ``dt`` [s]: ``(kind, values, events)`` to send now (kind ``position`` or
        ``effort``; values None: nothing to send yet)."""
        event = self.guard.step(dt)
        events = [("warn", event)] if event else []
        if self.guard.modes[0] == "effort":
            out = self.arm.tau_cmd if self.guard.accepted else None
            return "effort", None if out is None else out.copy(), events
        q = self.arm.q_cmd
        if q is not None:
            self.sent += 1
        return "position", None if q is None else q.copy(), events

    def status(self) -> tuple[str, str, dict]:
        """``(level, message, values)`` for the diagnostics."""
        s = {**self.guard.status(), "stopped": self.stopped, "sent": self.sent}
        s["foreign_commands"] = self.guard.foreign
        if self.guard.foreign:
            return "error", f"{self.guard.foreign} foreign command(s) refused", s
        if self.stopped:
            return "warn", "stopped (~/stop)", s
        if self.guard.accepted == 0:
            return "ok", "waiting for the first command", s
        if self.guard.holding:
            return "warn", f"no command for {self.p.watchdog_timeout_s} s: holding", s
        return "ok", f"commanding {self.p.controller} ({self.p.interface})", s
