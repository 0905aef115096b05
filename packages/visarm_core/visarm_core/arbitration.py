"""The controller's arbitration, ROS-free: which command the arm gets at each tick.

The task (open loop, kinematic or torque control on the estimates), or the constraint explorer
when it holds the command stream; after an exploration the task resumes gently (``RESUME_SPEED``
of the velocity limits for ``RESUME_S``) and the constraints found are projected out of every
later position step (:func:`visarm_core.constraints.project_step`). Every position command goes
through one step-and-limit clip.

Projection: a constraint ``L`` (joint space ``Lq = L``, Cartesian ``Lq = L J(q)``) changes a
step ``dq`` into ``P dq``, ``P = I - Lq^+ Lq``, whenever ``dq`` would violate it — unilateral:
only when it pushes into the constraint, so moving away from a surface is free. The surface is
where the exploration ended (its hold pose): a step approaching it stops on it and slides (a
circle cut by a table gets a flat side); once off it the commands are free again until they
would cross it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .constraints import project_step
from .kinematic_control import KinematicController
from .model import RobotModel
from .scenario import ControllerConfig
from .sync import DueBuffer
from .torque_control import TORQUE_MODES, TorqueController

GAP_RECOVERY = {"joint": np.radians(0.1), "cartesian": 0.001}  # [rad], [m] per tick
RESUME_S = 2.0  # [s] after an exploration, the task is approached this long ...
RESUME_SPEED = 0.2  # ... at this fraction of the velocity limits


def clip_step(
    q: np.ndarray, q_last: np.ndarray, step: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> np.ndarray:
    """``q`` [rad] at most ``step`` from ``q_last`` per joint, within ``lower``..``upper``."""
    return np.clip(np.clip(q, q_last - step, q_last + step), lower, upper)


@dataclass
class TickCommand:
    """One tick's output: the command (``kind`` ``position`` [rad] or ``effort`` [N m]), the
    reference to publish (``q_des`` [rad], ``qd_des`` [rad/s]; ``probing`` while the explorer
    moves the arm) and state changes to log as ``(level, text)``."""

    kind: str
    values: np.ndarray
    q_des: np.ndarray
    qd_des: np.ndarray
    probing: bool
    events: list[tuple[str, str]] = field(default_factory=list)


class TaskStart:
    """When the task starts on the controller's own clock (outside lockstep): at once in open
    loop; in a closed-loop mode at the first estimate — the cameras have calibrated at home and
    the arm has not moved, since no command goes out before (the arm's driver holds it). While
    it waits longer than ``timeout_s`` [s] an error says so every ``timeout_s``; the arm keeps
    holding, it is never commanded blind.
    """

    def __init__(self, closed_loop: bool, timeout_s: float):
        self.closed_loop, self.timeout_s = closed_loop, float(timeout_s)
        self.epoch: float | None = None  # the task's time 0 on the controller's clock [s]
        self._t_wait: float | None = None
        self._told_at: float | None = None

    def poll(self, t: float, have_estimate: bool) -> tuple[bool, list[tuple[str, str]]]:
        """Whether the task runs at ``t`` [s] (the first True sets :attr:`epoch` = ``t``)."""
        if self.epoch is not None:
            return True, []
        if self._t_wait is None:
            self._t_wait = self._told_at = t
        if have_estimate or not self.closed_loop:
            self.epoch = t
            waited = f" after {t - self._t_wait:.1f} s at home" if self.closed_loop else ""
            return True, [("info", f"task started{waited}")]
        if t - self._told_at >= self.timeout_s:
            self._told_at = t
            return False, [
                (
                    "error",
                    f"no estimate after {t - self._t_wait:.0f} s: the arm is held, the task "
                    "waits (are the cameras calibrated? see the state_estimator's diagnostics)",
                )
            ]
        return False, []


class CommandArbiter:
    """Task, explorer takeover, constraint projection, resume slew, step clip.

    Args:
        model: the arm; traj: the task's reference (``sample(t) -> (q, qd)``); cfg: the
        scenario's ``controller`` section (``mode``, ``rate_hz``, ...); q_home: the home [rad];
        latency_s: lockstep's modelled pipeline latency [s]: an estimate at image time ``t``
        is used from the tick at ``t + latency_s`` (0: as soon as it is set).
    """

    def __init__(
        self,
        model: RobotModel,
        traj,
        cfg: ControllerConfig,
        q_home: np.ndarray,
        latency_s: float = 0.0,
    ):
        self.model, self.spec, self.traj = model, model.spec, traj
        self.mode, self.cfg = cfg.mode, cfg
        self.dt = 1.0 / cfg.rate_hz
        self.q_last = np.array(q_home, float)  # last position command (or estimate) [rad]
        self.kin = KinematicController(model, traj, cfg, self.q_last)
        self.torque = (
            TorqueController(model, traj, cfg, self.q_last) if self.mode in TORQUE_MODES else None
        )
        self.constraints: list[tuple] = []  # (space, kind, L, a point on the surface)
        self.estimates = DueBuffer(latency_s) if latency_s > 0 else None
        self.exploring = False
        self.resume_until = -1.0  # [s]

    @property
    def closed_loop(self) -> bool:
        """Whether the task uses the estimates."""
        return self.mode != "open_loop"

    def describe(self) -> str:
        """One line: the mode, its space and the scenario's constraint."""
        c = self.cfg
        space = f" ({c.space} space)" if self.mode == "kinematic" else ""
        normal = f", constraint normal {c.constraint_normal}" if c.constraint_normal else ""
        return f"mode {self.mode}{space}{normal}"

    def status(self) -> tuple[str, str, dict]:
        """``(level ok|warn, message, values)`` of the command stream, for the diagnostics: warn
        while a closed-loop mode holds (no estimate yet, a stale one, a joint not seen)."""
        values = {
            "mode": self.mode,
            "exploring": self.exploring,
            "constraints": len(self.constraints),
        }
        if self.exploring:
            return "ok", "the constraint explorer holds the commands", values
        if not self.closed_loop:
            return "ok", "open loop: the reference", values
        ctl = self.torque or self.kin
        if ctl.t_est is None:
            return "warn", "holding: no estimate yet", values
        if ctl.holding:
            why = "a joint is not seen" if ctl.blind else "the estimate is stale"
            return "warn", f"holding: {why} (last estimate t={ctl.t_est:.3f} s)", values
        return "ok", "tracking on the estimates", values

    def set_estimate(self, t: float, q, qd, observable=None) -> None:
        """The newest estimate at image time ``t`` [s] (q [rad], qd [rad/s]); with a latency,
        in force from the tick at ``t + latency_s``."""
        if self.estimates is not None:
            self.estimates.add(t, (t, q, qd, observable))
        else:
            (self.torque or self.kin).set_estimate(t, q, qd, observable)

    def add_constraint(self, space: str, kind: str, L: np.ndarray) -> None:
        """A constraint found by the explorer; its surface is where the arm is now (the explorer
        ends at its hold pose)."""
        x = self.q_last if space == "joint" else self.model.ee_position(self.q_last)
        self.constraints.append((space, kind, L, x))
        if self.torque is not None:
            self.torque.add_constraint(space, kind, L)

    def tick(self, t: float, q_explore: np.ndarray | None = None) -> TickCommand:
        """The command for tick ``t`` [s]; ``q_explore`` [rad]: the explorer's, while it
        explores (None: the task's)."""
        for e in self.estimates.due(t) if self.estimates is not None else ():
            (self.torque or self.kin).set_estimate(*e)
        q_des, qd_des = self.traj.sample(t)
        if q_explore is not None:
            events = []
            if not self.exploring:
                events.append(
                    ("info", f"t={t:.3f} s: constraint explorer takes over the commands")
                )
            self.exploring = True
            step = self.spec.velocity_limit * self.dt
            q_cmd = clip_step(q_explore, self.q_last, step, self.spec.lower, self.spec.upper)
            # the desired motion is the explorer's (the contact detector compares to it)
            qd_explore = (q_explore - self.q_last) / self.dt
            self.kin.q_cmd = q_cmd.copy()
            self.q_last = q_cmd
            return TickCommand("position", q_cmd, q_explore, qd_explore, True, events)
        events = []
        if self.exploring:
            self.exploring = False
            self.resume_until = t + RESUME_S
            extra = " with the estimated constraint(s) projected out" if self.constraints else ""
            events.append(("info", f"t={t:.3f} s: task resumed{extra}"))
        kind, values, adjust, event = self._task(t)
        if event:
            events.append(("warn" if "hold" in event else "info", event))
        # what the controller gave up for the constraints (and the gentle resume) is not desired
        # motion: a known surface must not look like a new contact
        return TickCommand(kind, values, q_des + adjust, qd_des, False, events)

    def _task(self, t: float) -> tuple[str, np.ndarray, np.ndarray, str | None]:
        """The task's command, how far the constraints and the resume limit moved a position
        command from the task's own [rad], and a state change."""
        zero = np.zeros(self.spec.n)
        if self.torque is not None:
            kind, vals, event = self.torque.command(t)
            # effort: where the arm was seen (the explorer starts there)
            self.q_last = self.torque.q_est.copy() if kind == "effort" else vals
            return kind, vals, zero, event
        event = None
        if self.mode == "open_loop":
            q_raw = self._open_loop(t)
        else:
            q_raw, event = self.kin.command(t)
        q_cmd = q_raw
        if t < self.resume_until:
            step = RESUME_SPEED * self.spec.velocity_limit * self.dt
            q_cmd = np.clip(q_cmd, self.q_last - step, self.q_last + step)
        q_cmd = self._project(q_cmd)
        if self.mode == "kinematic":
            self.kin.q_cmd = q_cmd.copy()
        self.q_last = q_cmd
        return "position", q_cmd, q_cmd - q_raw, event

    def _open_loop(self, t: float) -> np.ndarray:
        """The reference one tick ahead, within joint and velocity limits [rad]."""
        q = self.traj.sample(t + self.dt)[0]
        step = self.spec.velocity_limit * self.dt
        return clip_step(q, self.q_last, step, self.spec.lower, self.spec.upper)

    def _project(self, q_cmd: np.ndarray) -> np.ndarray:
        """The command step respecting the constraints in force."""
        if not self.constraints:
            return q_cmd
        dq = q_cmd - self.q_last
        for space, kind, L, x0 in self.constraints:
            if kind == "none" or not L.size:
                continue
            if space == "joint":
                Lq, x = L, self.q_last
            else:
                Lq = L @ self.model.frame_jacobian(self.q_last, self.spec.ee_link)[:3]
                x = self.model.ee_position(self.q_last)
            # how far the command is from the surface: a step reaches it, then slides (off it:
            # free); a command found inside is brought back by at most GAP_RECOVERY per tick
            gap = np.maximum(L @ (x - x0), -GAP_RECOVERY[space])
            dq = project_step(dq, Lq, kind == "unilateral", gap=gap)
        return self.q_last + dq
