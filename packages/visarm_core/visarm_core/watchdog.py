"""The command stream's guard, ROS-free: what an arm does with the commands it is sent.

One guard for every arm visarm commands (the simulated one and the arm_bridge's real one):
the modes fixed by configuration, the per-command step limit, refusals counted and reported,
the hold when commands stop.
"""

from __future__ import annotations

import time

import numpy as np


class CommandWatchdog:
    """What the arm does with its command stream, ROS-free: accepted commands move it, rejected
    ones are only counted (they never move it), and when no command came for ``timeout_s`` [s]
    of sim time it holds position until commands return. It holds at home until the first.

    Args:
        arm: the arm it drives (``command_position``, ``command_effort``, ``hold``, ``state``,
            ``t``, ``q_cmd``, ``mode``, ``step``: the simulated arm, or the
            bridge's :class:`visarm_core.arm_bridge.BridgeArm`); timeout_s: the watchdog
            timeout [s].
        modes: the control modes this arm takes (``position``, ``effort``): fixed by the
            configuration, never switched by a message.
        step_limit: the most a position command may move each joint's target from the last
            one [rad] (the velocity limits times the command period; None: no limit). A
            command jumping further is limited to it (as ros2_control's joint limiters clamp),
            counted and reported. After effort commands the step counts from where the arm is.
        refuse_steps: a position command more than this many step limits away from the last
            target is not a trajectory but a fault (a corrupted target): refused, the arm unmoved
            (None: limited like any other).
    """

    def __init__(
        self,
        arm,
        timeout_s: float,
        modes: tuple[str, ...] = ("position",),
        step_limit: np.ndarray | None = None,
        refuse_steps: float | None = None,
    ):
        self.arm, self.timeout_s, self.modes = arm, float(timeout_s), tuple(modes)
        self.refuse_steps = refuse_steps
        self.step_limit = None if step_limit is None else np.asarray(step_limit, float)
        self.accepted = self.rejected = self.limited = self.foreign = 0
        self.last_cmd_t = 0.0  # sim time of the last valid command [s]
        self.holding = True
        self._last_reject_log = -1e9

    def accept(self, mode: str, values: np.ndarray) -> list[tuple[str, str]]:
        """Apply a validated command (``position`` [rad] or ``effort`` [N m]); its state changes
        as ``(level, text)``. ValueError (the arm unmoved; the caller counts it with
        :meth:`reject`) for a mode this arm does not take."""
        if mode not in self.modes:
            raise ValueError(
                f"{mode} commands refused: this arm is configured for {self.modes[0]} control"
            )
        events = []
        if mode == "position" and self.step_limit is not None:
            values, event = self._limit_step(np.asarray(values, float))
            events += [("warn", event)] if event else []
        self.accepted += 1
        (self.arm.command_position if mode == "position" else self.arm.command_effort)(values)
        self.last_cmd_t = self.arm.t
        if self.holding and self.accepted > 1:
            events.append(("info", "commands back: watchdog hold released"))
        self.holding = False
        return events

    def _limit_step(self, q: np.ndarray) -> tuple[np.ndarray, str | None]:
        """``q`` at most :attr:`step_limit` from the last position target (from the arm's
        position after effort commands), and the first and every 1000th limiting reported."""
        ref = self.arm.q_cmd if self.arm.mode == "position" else self.arm.state()[0]
        jump = np.abs(q - ref) / self.step_limit
        if self.refuse_steps and jump.max() > self.refuse_steps:
            j = int(np.argmax(jump))
            raise ValueError(
                f"q{j + 1} jumped {abs(q[j] - ref[j]):.3f} rad in one command, over "
                f"{self.refuse_steps:g}x the velocity limit's step ({self.step_limit[j]:.4f}):"
                " refused"
            )
        out = np.clip(q, ref - self.step_limit, ref + self.step_limit)
        if np.array_equal(out, q):
            return q, None
        self.limited += 1
        if self.limited != 1 and self.limited % 1000:
            return out, None
        j = int(np.argmax(np.abs(q - ref) - self.step_limit))
        return out, (
            f"position command #{self.limited} jumped q{j + 1} by {abs(q[j] - ref[j]):.4f} rad in "
            f"one command (the velocity limit allows {self.step_limit[j]:.4f}): limited to that"
        )

    def command(
        self, parsed: tuple[str, np.ndarray] | ValueError, accept=None
    ) -> tuple[list, bool]:
        """Apply a parsed command ``(mode, values)`` (with ``accept``, default :meth:`accept`),
        or count it refused when parsing gave a ValueError or ``accept`` raised one (the arm
        unmoved); (events, accepted)."""
        try:
            if isinstance(parsed, ValueError):
                raise parsed
            return (accept or self.accept)(*parsed), True
        except ValueError as e:  # a malformed command, or a mode this arm does not take
            return self.reject(e), False

    def reject(self, reason: Exception | None = None) -> list[tuple[str, str]]:
        """Count a refused command (the arm keeps what it was doing); one line a second at
        most."""
        self.rejected += 1
        now = time.monotonic()
        if reason is None or now - self._last_reject_log <= 1.0:
            return []
        self._last_reject_log = now
        return [("warn", f"rejected command #{self.rejected}: {reason}")]

    def refuse_foreign(self) -> list[tuple[str, str]]:
        """Count a command not from the graph's controller (the first, then every 1000th
        reported: a flood is no amplifier)."""
        self.foreign += 1
        if self.foreign == 1 or self.foreign % 1000 == 0:
            return [
                (
                    "error",
                    f"refused {self.foreign} command(s) not signed by this graph's controller "
                    "(another process on the domain?)",
                )
            ]
        return []

    def status(self) -> dict:
        """What the diagnostics report of the command stream."""
        return {
            "accepted_commands": self.accepted,
            "rejected_commands": self.rejected,
            "limited_commands": self.limited,
            "mode": self.arm.mode,
            "holding": self.holding,
        }

    def step(self, dt: float) -> str | None:
        """Advance the arm ``dt`` [s], holding first if the commands stopped; a state change."""
        event = None
        if not self.holding and self.arm.t - self.last_cmd_t > self.timeout_s:
            self.arm.hold()
            self.holding = True
            event = f"no command for {self.timeout_s} s: holding position"
        self.arm.step(dt)
        return event
