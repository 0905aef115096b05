"""Online constraint exploration (METHOD.md section 3), ROS-free.

From a hold pose the :class:`Explorer` commands one small exploratory move
per direction — out, settle, back, rest — in joint space (``x = q``) or
Cartesian space (``x`` = end-effector position, moves through the position
Jacobian at the hold pose), and records per move the commanded displacement
and the displacement *observed in the estimates* (mean of the estimates at
the end of the settle phase minus the mean at the end of the previous rest:
a constant estimation bias cancels). :meth:`Explorer.result` runs
:func:`visarm_core.constraints.estimate_constraint` on them.

It only turns estimates into position commands: the caller (the
constraint_explorer node, the benchmark) feeds estimates and sends commands.
Units: q [rad], x [m], t [s].
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .constraints import ConstraintEstimate, estimate_constraint, exploration_directions
from .model import RobotModel
from .scenario import ExplorationSettings


@dataclass
class ExplorationConfig:
    """Exploration settings.

    Attributes:
        space: ``joint`` | ``cartesian``.
        amplitude: move size ([rad] joint space, [m] Cartesian).
        move_s / settle_s / rest_s: duration of the out (and back) ramp, the wait at the
            far end before observing, and the wait at the hold pose between moves [s]. The
            estimates must have settled by then: an estimate still overshooting the stop biases
            every displacement along the move (a filter with ``accel_std`` 0.5 was 1-2 mm off
            after 0.3 s, tilting explored planes by 2-4 deg).
        directions: explicit unit directions (m x d); default :func:`joint_directions` /
            the 8 x 8 sphere of :func:`exploration_directions`.
        average: estimates averaged at each end of a move.
        joints: joint space: the joints the moves span (None: all); the constraint is estimated
            in their subspace (it cannot be identified outside it) and embedded back.
    """

    space: str = "cartesian"
    amplitude: float = 0.05
    move_s: float = 0.3
    settle_s: float = 0.25
    rest_s: float = 0.25
    directions: np.ndarray | None = None
    average: int = 3
    joints: tuple[int, ...] | None = None


def moves_within(x: ExplorationSettings, count: int) -> int:
    """How many of ``count`` moves fit the budget ``x.max_s`` [s] (one rest, then each move's
    out, settle, back and rest); at least 2."""
    period = 2 * x.move_s + x.settle_s + x.rest_s
    return max(2, min(count, int((x.max_s - x.rest_s + 1e-9) // period)))


def spread_order(dirs: np.ndarray) -> np.ndarray:
    """``dirs`` (unit rows) reordered so that every prefix is spread out: each next direction the
    farthest (largest least angle) from those before, starting from the first."""
    dirs = np.asarray(dirs, float)
    order, left = [0], list(range(1, len(dirs)))
    while left:
        cos = dirs[left] @ dirs[order].T
        k = int(np.argmin(cos.max(axis=1)))
        order.append(left.pop(k))
    return dirs[order]


def joint_moves(x: ExplorationSettings, n: int, implicated: list[int] | None) -> tuple:
    """Joint-space directions and the joints they span: +- each implicated joint (0-based, most
    implicated first) and their pairwise mixes when few are (:attr:`implicated_only`, at most
    ``max_implicated``); otherwise +- every joint, the implicated first, then the random mixed
    ones. Truncated to the budget."""
    eye = np.eye(n)
    imp = [j for j in dict.fromkeys(implicated or []) if 0 <= j < n]
    if x.implicated_only and 1 <= len(imp) <= x.max_implicated:
        dirs = [s * eye[j] for j in imp for s in (1.0, -1.0)]
        for a_i, a in enumerate(imp):
            for b in imp[a_i + 1 :]:
                for d in (eye[a] + eye[b], eye[a] - eye[b]):
                    dirs += [d / np.sqrt(2), -d / np.sqrt(2)]
        joints = tuple(sorted(imp))
    else:
        first = imp + [j for j in range(n) if j not in imp]
        dirs = [s * eye[j] for j in first for s in (1.0, -1.0)]
        dirs += list(joint_directions(n, int(x.joint_mixed_moves))[2 * n :])
        joints = None
    return np.array(dirs[: moves_within(x, len(dirs))]), joints


def exploration_config(
    x: ExplorationSettings, n: int, space: str, implicated: list[int] | None = None
) -> ExplorationConfig:
    """The :class:`ExplorationConfig` of a scenario's ``exploration`` section ``x`` for one
    ``space`` (``joint`` | ``cartesian``) of an ``n``-joint arm; ``implicated``: the joints
    (0-based, most implicated first) of the contact that triggered it. Within the budget
    ``x.max_s``: joint space explores the implicated joints (:func:`joint_moves`); Cartesian
    space the grid's directions, spread-ordered first when they do not all fit."""
    timing = {"move_s": x.move_s, "settle_s": x.settle_s, "rest_s": x.rest_s}
    if space == "joint":
        dirs, joints = joint_moves(x, n, implicated)
        return ExplorationConfig(
            space="joint",
            amplitude=float(np.radians(x.joint_amplitude_deg)),
            average=5,
            directions=dirs,
            joints=joints,
            **timing,
        )
    g = int(x.cartesian_grid)
    dirs = exploration_directions(3, g, g)
    k = moves_within(x, len(dirs))
    return ExplorationConfig(
        space="cartesian",
        amplitude=x.cartesian_amplitude_m,
        directions=dirs if k == len(dirs) else spread_order(dirs)[:k],
        **timing,
    )


def joint_directions(n: int, n_mixed: int = 14, seed: int = 0) -> np.ndarray:
    """Joint-space exploration: +- every joint, plus ``n_mixed`` random mixed unit directions."""
    eye = np.eye(n)
    rng = np.random.default_rng(seed)
    mixed = rng.normal(size=(n_mixed, n))
    return np.vstack([eye, -eye, mixed / np.linalg.norm(mixed, axis=1, keepdims=True)])


@dataclass
class _Move:
    direction: np.ndarray
    x_start: list = field(default_factory=list)
    x_end: list = field(default_factory=list)


class Explorer:
    """Exploratory moves from ``q_hold`` and the constraint they reveal.

    Args:
        model: the robot's kinematics; q_hold: hold pose [rad] (the last good estimate);
        t0: start time [s]; config: :class:`ExplorationConfig`.
    """

    def __init__(
        self,
        model: RobotModel,
        q_hold: np.ndarray,
        t0: float,
        config: ExplorationConfig | None = None,
    ):
        self.cfg = c = config or ExplorationConfig()
        if c.space not in ("joint", "cartesian"):
            raise ValueError(f"space must be joint or cartesian, got '{c.space}'")
        self.model, self.q_hold, self.t0 = model, np.asarray(q_hold, float).copy(), float(t0)
        n = model.n
        dirs = (
            c.directions
            if c.directions is not None
            else (joint_directions(n) if c.space == "joint" else exploration_directions(3, 8, 8))
        )
        self.moves = [_Move(np.asarray(d, float) / np.linalg.norm(d)) for d in np.atleast_2d(dirs)]
        if c.space == "cartesian":  # position moves, minimal-norm joint motion (orientation free)
            self._Jpinv = np.linalg.pinv(model.frame_jacobian(self.q_hold, model.spec.ee_link)[:3])
        self.period = 2 * c.move_s + c.settle_s + c.rest_s

    @property
    def duration_s(self) -> float:
        """Total exploration time [s] (one rest first, then every move)."""
        return self.cfg.rest_s + len(self.moves) * self.period

    def x_of(self, q: np.ndarray) -> np.ndarray:
        """The explored coordinates of ``q``: q itself or the end-effector position [m]."""
        return np.asarray(q, float) if self.cfg.space == "joint" else self.model.ee_position(q)

    def _phase(self, t: float) -> tuple[int, str, float]:
        """(move index, phase, fraction of the phase) at ``t``; index -1 = initial rest."""
        c = self.cfg
        tau = t - self.t0 - c.rest_s
        if tau < 0:
            return -1, "rest", 0.0
        k = int(tau // self.period)
        if k >= len(self.moves):
            return len(self.moves), "done", 1.0
        r = tau - k * self.period
        for name, d in (
            ("out", c.move_s),
            ("settle", c.settle_s),
            ("back", c.move_s),
            ("rest", c.rest_s),
        ):
            if r < d:
                return k, name, r / d
            r -= d
        return k, "rest", 1.0

    def finished(self, t: float) -> bool:
        """Whether every move is over at ``t`` [s]."""
        return self._phase(t)[1] == "done"

    def command(self, t: float) -> np.ndarray:
        """Joint position command [rad] at ``t`` (the hold pose outside the moves and once
        done)."""
        k, phase, f = self._phase(t)
        if phase in ("rest", "done") or k < 0:
            return self.q_hold.copy()
        s = {"out": f, "settle": 1.0, "back": 1.0 - f}[phase]
        return self.q_hold + s * (self._far(k) - self.q_hold)

    def observe(self, t: float, q_est: np.ndarray) -> None:
        """Feed one estimate [rad] at ``t``: the last ones of each rest / settle phase are kept."""
        k, phase, _ = self._phase(t)
        x = self.x_of(q_est)
        n = self.cfg.average
        if phase == "rest" and k + 1 < len(self.moves):  # the start of the next move
            buf = self.moves[k + 1].x_start
            buf.append(x)
            del buf[:-n]
        elif phase == "settle":
            buf = self.moves[k].x_end
            buf.append(x)
            del buf[:-n]

    def _far(self, k: int) -> np.ndarray:
        """Joint command [rad] at the far end of move ``k``."""
        dx = self.cfg.amplitude * self.moves[k].direction
        return self.q_hold + (dx if self.cfg.space == "joint" else self._Jpinv @ dx)

    def displacements(self) -> tuple[np.ndarray, np.ndarray]:
        """Expected (free-motion, through the exact kinematics) and observed displacements (m x d)
        of the moves observed at both ends."""
        cmd, obs = [], []
        x_hold = self.x_of(self.q_hold)
        for k, m in enumerate(self.moves):
            if m.x_start and m.x_end:
                cmd.append(self.x_of(self._far(k)) - x_hold)
                obs.append(np.mean(m.x_end, 0) - np.mean(m.x_start, 0))
        d = self.model.n if self.cfg.space == "joint" else 3
        return np.array(cmd).reshape(-1, d), np.array(obs).reshape(-1, d)

    def result(self, **kw) -> ConstraintEstimate:
        """The constraint from the observed moves (``kw``: :func:`estimate_constraint` options).

        Cartesian moves refine with ``moment="observed"``: the arm's joint servos make a blocked
        move's deficit leave the surface normal (see :func:`estimate_constraint`)."""
        cmd, obs = self.displacements()
        if len(cmd) < 2:
            raise ValueError(f"only {len(cmd)} exploratory moves were observed")
        if self.cfg.space == "cartesian":
            kw.setdefault("moment", "observed")
        J = self.cfg.joints
        if self.cfg.space == "cartesian" or J is None:
            return estimate_constraint(cmd, obs, **kw)
        est = estimate_constraint(cmd[:, J], obs[:, J], **kw)
        L = np.zeros((est.L.shape[0], cmd.shape[1]))
        L[:, J] = est.L
        return replace(est, L=L)


@dataclass
class FoundConstraint:
    """What one exploration found: ``kind`` (``none`` when it gave no estimate), ``L`` [rows x
    n joint space or 3 Cartesian], its confidence, and a line to log."""

    space: str
    kind: str
    L: np.ndarray
    confidence: float
    text: str


class ExplorationSession:
    """The constraint explorer's state machine, ROS-free: when to explore (a contact, when
    ``on_contact``; a request), the explorations of each space in turn from the hold pose,
    their constraints, and the cool-down before a new contact may trigger again.

    Args:
        model: the arm; x: the scenario's ``exploration`` section; start_delay_s: from the
        trigger to the first move [s].
    """

    def __init__(self, model: RobotModel, x: ExplorationSettings, start_delay_s: float):
        self.model, self.x, self.start_delay_s = model, x, float(start_delay_s)
        self.q_last: np.ndarray | None = None  # last estimate [rad]
        self.explorer: Explorer | None = None
        self.todo: list[str] = []  # spaces still to explore in this exploration
        self.requested = False
        self.cooldown_until = -np.inf
        self.n_published = 0
        self.implicated: list[int] = []  # joints (0-based) of the triggering contact

    def observe(self, t: float, q: np.ndarray) -> None:
        """An estimate ``q`` [rad] at ``t`` [s]."""
        self.q_last = np.asarray(q, float)
        if self.explorer is not None:
            self.explorer.observe(t, self.q_last)

    def status(self) -> tuple[str, str, dict]:
        """``(level, message, values)`` for the diagnostics: exploring or waiting."""
        values = {"constraints_published": self.n_published, "space": self.x.space}
        return "ok", "exploring" if self.explorer is not None else "waiting", values

    def contact(self, t: float, event: dict) -> bool:
        """A contact event at ``t`` [s]: True when it triggers an exploration."""
        if (
            self.x.on_contact
            and not event.get("extends")
            and self.explorer is None
            and t >= self.cooldown_until
        ):
            self.requested = True
            self.implicated = [int(j) - 1 for j in event.get("joints") or []]
            return True
        return False

    def request(self) -> tuple[bool, str]:
        """An operator's request: accepted, and why (or why not)."""
        if self.explorer is not None:
            return False, "an exploration is already running"
        if self.q_last is None:
            return False, "no estimate yet: cannot hold the arm"
        self.requested = True
        self.implicated = []  # no contact to go by: every joint
        return True, f"exploration ({self.x.space}) starts at the next tick"

    def command(self, t: float) -> np.ndarray | None:
        """The exploratory command [rad] at ``t`` [s] (None: not exploring)."""
        return None if self.explorer is None else self.explorer.command(t)

    def advance(self, t: float) -> tuple[list[FoundConstraint], list[tuple[str, str]]]:
        """The end of tick ``t`` [s]: start a requested exploration, or finish the running one.
        Returns the constraints to publish and ``(level, text)`` lines to log."""
        found, log = [], []
        if self.explorer is None and self.requested:
            self.requested = False
            if self.q_last is None:
                return found, [("warn", "exploration requested before any estimate: ignored")]
            sp = self.x.space
            self.todo = ["joint", "cartesian"] if sp == "both" else [sp]
            log.append(self._start(t + self.start_delay_s, self.q_last))
            return found, log
        if self.explorer is not None and self.explorer.finished(t):
            space = self.explorer.cfg.space
            try:
                est = self.explorer.result()
                found.append(
                    FoundConstraint(
                        space,
                        est.kind,
                        est.L,
                        est.confidence,
                        (
                            f"{space} constraint: {est.kind}, {est.L.shape[0]} row(s), L = "
                            f"{np.round(est.L, 3).tolist()}, confidence {est.confidence:.2f}"
                        ),
                    )
                )
                log.append(("info", found[-1].text))
            except ValueError as e:
                width = self.model.spec.n if space == "joint" else 3
                found.append(FoundConstraint(space, "none", np.zeros((0, width)), 0.0, str(e)))
                log.append(("warn", f"{space} exploration gave no estimate: {e}"))
            self.n_published += 1
            q_hold = self.explorer.q_hold
            self.explorer = None
            if self.todo:
                log.append(self._start(t, q_hold))
            else:
                self.cooldown_until = t + self.x.repeat_after_s
                log.append(("info", "exploration done: control back to the controller"))
        return found, log

    def _start(self, t0: float, q_hold: np.ndarray) -> tuple[str, str]:
        space = self.todo.pop(0)
        cfg = exploration_config(self.x, self.model.spec.n, space, self.implicated)
        self.explorer = Explorer(self.model, q_hold, t0, cfg)
        span = (
            f" of {', '.join(f'q{j + 1}' for j in cfg.joints)}" if cfg.joints is not None else ""
        )
        return "info", (
            f"{space}-space exploration{span}: {len(self.explorer.moves)} moves, "
            f"{self.explorer.duration_s:.1f} s from t={t0:.2f} s"
        )
