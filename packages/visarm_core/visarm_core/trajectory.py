"""Reference trajectories the controller follows (joint space).

Every trajectory is a pure function of time: ``sample(t) -> (q, qd)`` in
[rad] and [rad/s]. Cartesian references (``circle``) are converted to joint
space once, at construction, by inverse kinematics on a fixed time grid, so
the same scenario always gives the same reference.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from .scenario import Scenario


class Trajectory(ABC):
    """Joint-space reference ``q_des(t)`` [rad], ``qd_des(t)`` [rad/s]."""

    @abstractmethod
    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Desired joint position and velocity at time ``t`` [s]."""


class Hold(Trajectory):
    """Stay at ``q0``."""

    def __init__(self, q0: np.ndarray):
        self.q0 = np.asarray(q0, float)

    def sample(self, t):
        return self.q0.copy(), np.zeros_like(self.q0)


class Sinusoid(Trajectory):
    """``q(t) = q0 + A sin(2 pi t / T)`` per joint (starts at home, at rest in position)."""

    def __init__(self, q0, amplitude, period):
        self.q0 = np.asarray(q0, float)
        self.a = np.asarray(amplitude, float)
        self.w = 2 * np.pi / np.asarray(period, float)

    def sample(self, t):
        return self.q0 + self.a * np.sin(self.w * t), self.a * self.w * np.cos(self.w * t)


class Waypoints(Trajectory):
    """Piecewise cubic (zero velocity at each waypoint) through ``(times, q)``.

    Before the first time the first waypoint is held; after the last, the last.
    """

    def __init__(self, times, joints):
        self.t = np.asarray(times, float)
        self.q = np.asarray(joints, float)

    def sample(self, t):
        if t <= self.t[0]:
            return self.q[0].copy(), np.zeros(self.q.shape[1])
        if t >= self.t[-1]:
            return self.q[-1].copy(), np.zeros(self.q.shape[1])
        i = int(np.searchsorted(self.t, t, side="right") - 1)
        h = self.t[i + 1] - self.t[i]
        s = (t - self.t[i]) / h
        b = 3 * s**2 - 2 * s**3
        db = (6 * s - 6 * s**2) / h
        dq = self.q[i + 1] - self.q[i]
        return self.q[i] + b * dq, db * dq


class Sampled(Trajectory):
    """Linear interpolation of joint samples on a uniform grid of step ``dt``."""

    def __init__(self, dt: float, q: np.ndarray):
        self.dt = float(dt)
        self.q = np.asarray(q, float)
        self.qd = np.gradient(self.q, self.dt, axis=0)

    def sample(self, t):
        x = min(max(t / self.dt, 0.0), len(self.q) - 1.0)
        i = min(int(x), len(self.q) - 2)
        s = x - i
        return (1 - s) * self.q[i] + s * self.q[i + 1], (1 - s) * self.qd[i] + s * self.qd[i + 1]


def circle_points(center, radius, normal, period, times, start=None) -> np.ndarray:
    """End-effector points [m] on a circle at ``times`` [s].

    The circle lies in the plane through ``center`` with unit ``normal``;
    ``start`` (optional) is a point whose projection gives the phase origin.
    """
    c = np.asarray(center, float)
    u, v = circle_basis(normal, None if start is None else np.asarray(start, float) - c)
    ph = 2 * np.pi * np.asarray(times, float) / period
    return c + radius * (np.cos(ph)[:, None] * u + np.sin(ph)[:, None] * v)


def circle_basis(normal, ref=None) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal in-plane axes ``(u, v)`` of the plane with ``normal`` (``u`` along ``ref``'s
    projection)."""
    nrm = np.asarray(normal, float) / np.linalg.norm(normal)
    if (
        ref is None
        or np.linalg.norm(np.asarray(ref, float) - nrm * (np.asarray(ref, float) @ nrm)) < 1e-9
    ):
        ref = np.array([1.0, 0, 0]) if abs(nrm[0]) < 0.9 else np.array([0, 1.0, 0])
    u = np.asarray(ref, float) - nrm * (np.asarray(ref, float) @ nrm)
    u /= np.linalg.norm(u)
    return u, np.cross(nrm, u)


def quintic(s: float) -> tuple[float, float, float]:
    """Minimum-jerk blend ``10 s^3 - 15 s^4 + 6 s^5`` on [0, 1] and its first two derivatives
    (clamped)."""
    if s <= 0.0:
        return 0.0, 0.0, 0.0
    if s >= 1.0:
        return 1.0, 0.0, 0.0
    return (
        10 * s**3 - 15 * s**4 + 6 * s**5,
        30 * s**2 - 60 * s**3 + 30 * s**4,
        60 * s - 180 * s**2 + 120 * s**3,
    )


class TaskReference(ABC):
    """End-effector position reference: ``sample(t) -> (y [m], yd [m/s], ydd [m/s^2])``."""

    @abstractmethod
    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired position, velocity and acceleration at time ``t`` [s]."""


class TaskLine(TaskReference):
    """Straight line ``p0 -> p1`` [m] with a minimum-jerk profile over ``duration`` [s] (rest to
    rest)."""

    def __init__(self, p0, p1, duration: float):
        self.p0, self.d, self.T = (
            np.asarray(p0, float),
            np.asarray(p1, float) - np.asarray(p0, float),
            float(duration),
        )

    def sample(self, t):
        s, sd, sdd = quintic(t / self.T)
        return self.p0 + s * self.d, sd / self.T * self.d, sdd / self.T**2 * self.d


class TaskCircle(TaskReference):
    """One turn of a circle [m] in the plane with ``normal``, starting at ``start`` and back at
    ``duration`` [s].

    The phase follows a minimum-jerk profile, so the motion starts and ends at rest.
    """

    def __init__(
        self, center, radius: float, normal, duration: float, start=None, turns: float = 1.0
    ):
        self.c, self.r, self.T = np.asarray(center, float), float(radius), float(duration)
        self.u, self.v = circle_basis(
            normal, None if start is None else np.asarray(start, float) - self.c
        )
        self.turns = float(turns)

    def sample(self, t):
        s, sd, sdd = quintic(t / self.T)
        a = 2 * np.pi * self.turns
        ph, w, wd = a * s, a * sd / self.T, a * sdd / self.T**2
        e, de = (
            np.cos(ph) * self.u + np.sin(ph) * self.v,
            -np.sin(ph) * self.u + np.cos(ph) * self.v,
        )
        return self.c + self.r * e, self.r * w * de, self.r * (wd * de - w**2 * e)


class Delayed(Trajectory):
    """Hold ``q0`` until ``t0`` [s], then play ``inner`` from its own time 0."""

    def __init__(self, inner: Trajectory, t0: float, q0: np.ndarray):
        self.inner, self.t0, self.q0 = inner, float(t0), np.asarray(q0, float)

    def start_at(self, t0: float) -> None:
        """Play ``inner`` from ``t0`` [s] on (the task's start on a real arm's clock)."""
        self.t0 = float(t0)

    def sample(self, t):
        if t < self.t0:
            return self.q0.copy(), np.zeros_like(self.q0)
        return self.inner.sample(t - self.t0)


def make_trajectory(scenario: Scenario, model=None) -> Trajectory:
    """The scenario's reference: home for ``home_hold_s`` (the start-up view the
    estimator calibrates its cameras from), then ``trajectory`` from its time 0."""
    from .scenario import scenario_home_q

    inner = _make(scenario, model)
    t0 = scenario.home_hold_s
    return Delayed(inner, t0, scenario_home_q(scenario)) if t0 > 0 else inner


def _make(scenario: Scenario, model=None) -> Trajectory:
    """Build the reference of a validated scenario (``scenario.trajectory``).

    ``model`` (a :class:`visarm_core.model.RobotModel`) is needed for
    ``circle``; it is created from the scenario's robot when omitted.
    """
    from .robots import deg_to_q, get_robot

    tr = scenario.trajectory
    spec = get_robot(scenario.robot)
    q0 = deg_to_q(spec, scenario.home_deg)
    kind = tr.type
    if kind == "hold":
        return Hold(q0)
    if kind == "sinusoid":
        return Sinusoid(q0, deg_to_q(spec, tr.amplitude_deg), tr.period_s)
    if kind == "waypoints":
        return Waypoints(tr.times_s, deg_to_q(spec, tr.joints_deg))
    if kind == "circle":
        if model is None:
            from .model import RobotModel

            model = RobotModel(spec)
        dt = 0.01
        times = np.arange(0.0, scenario.duration_s + 2 * dt, dt)
        ease = float(tr.approach_s)
        pts = circle_points(
            tr.center,
            tr.radius_m,
            tr.normal,
            tr.period_s,
            np.maximum(times - ease, 0.0),
            start=model.ee_position(q0),
        )
        p_home = model.ee_position(q0)
        qs, q = [], q0.copy()
        for t, p in zip(times, pts):
            if t < ease:  # smooth approach from home to the circle's start point
                s = t / ease
                p = p_home + (3 * s**2 - 2 * s**3) * (pts[0] - p_home) if ease > 0 else pts[0]
            q = model.ik_position(p, q, q_rest=q0)
            qs.append(q)
        return Sampled(dt, np.array(qs))
    raise ValueError(f"unknown trajectory type '{kind}'")
