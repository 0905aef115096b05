"""Kinematic (velocity-resolved, position-commanded) control on estimates.

METHOD.md section 1: joint space ``qd_ref = Kp (q_des - q~) + qd_des``;
Cartesian ``qd_ref = J^+(q~) (Kp e + yd_des) - Kd qd~``, ``e = y_des - f(q~)``
(end-effector position [m]).

The correction compares like with like: the reference at the estimate's image time ``t~``
against the estimate, ``q_des(t~) - q~``, while the feed-forward ``qd_des`` is the tick's.
An estimate is a camera pipeline's latency plus up to a frame period old when a tick uses it;
against the tick's reference, the reference's own motion over that age read as an error, and
the loop chased it (a closed-loop sinusoid with 40 ms of modelled latency: the worst joint's
tracking RMSE 1.15 -> 0.81 deg, the final end-effector error 14.1 -> 3.5 mm).

The command integrates the reference velocity in the actuator's own frame,
``q_cmd <- q_cmd + dt qd_ref``, instead of the published ``q_cmd = q~ + dt
qd_ref``: with a stiff position servo the arm goes to ``q_cmd``, so the
published form turns an estimation bias ``b`` into a steady tracking error
``b (1 - 1/(dt Kp))`` (measured 2.7x the bias with our servo), while the
integrated form converges to ``q~ = q_des`` (error = the bias alone). An
anti-windup bound keeps ``q_cmd`` within ``max_lead_deg`` of the estimate
(a brake or a wall cannot wind it up). Velocity and joint limits always
apply. Stale or missing estimates mean hold (the command freezes where the
arm was last seen), never extrapolation.
"""

from __future__ import annotations

import numpy as np

from .model import RobotModel
from .scenario import ControllerConfig
from .trajectory import Trajectory


class LatestEstimate:
    """The newest state estimate and whether it is fresh (shared by the kinematic and torque
    controllers).

    Args:
        stale_timeout_s: an estimate older than this [s] (image time vs tick time) is stale.
    """

    #: whether an estimate with a joint the cameras cannot see counts as fresh (a position servo
    #: holds that joint; a torque controller would leave it uncontrolled, so it holds instead)
    blind_is_fresh = True

    def __init__(self, stale_timeout_s: float):
        self.stale_timeout_s = float(stale_timeout_s)
        self.t_est = None
        self.q_est = None
        self.qd_est = None
        self.blind = False
        self.q_seen = None  # the newest estimate with every joint observed [rad]

    def set_estimate(
        self, t: float, q: np.ndarray, qd: np.ndarray, observable: np.ndarray | None = None
    ) -> None:
        """Latest estimate at image time ``t`` [s]: q [rad], qd [rad/s], per-joint
        observability."""
        if self.t_est is None or t >= self.t_est:
            self.t_est, self.q_est, self.qd_est = t, np.asarray(q, float), np.asarray(qd, float)
            self.blind = observable is not None and not bool(np.all(np.asarray(observable) > 0.5))
            if not self.blind:
                self.q_seen = self.q_est

    def recent(self, t: float) -> bool:
        """Is there an estimate no older than the timeout at tick time ``t`` [s]?"""
        return self.t_est is not None and t - self.t_est <= self.stale_timeout_s + 1e-9

    def fresh(self, t: float) -> bool:
        """:meth:`recent`, and, unless :attr:`blind_is_fresh`, with every joint observed?"""
        return self.recent(t) and (self.blind_is_fresh or not self.blind)


class KinematicController(LatestEstimate):
    """One command per tick from the latest estimate.

    Args:
        model: Pinocchio model; traj: joint reference.
        cfg: scenario ``controller`` section (space, kp [1/s], kd, horizon_s [s],
            stale_timeout_s [s]).
        q_home: hold position before the first estimate [rad].
    """

    def __init__(
        self, model: RobotModel, traj: Trajectory, cfg: ControllerConfig, q_home: np.ndarray
    ):
        super().__init__(cfg.stale_timeout_s)
        self.model, self.traj, self.cfg = model, traj, cfg
        self.spec = model.spec
        self.q_hold = np.asarray(q_home, float).copy()
        self.holding = True
        self.q_cmd = self.q_hold.copy()
        self.dt = 1.0 / cfg.rate_hz

    def qd_ref(self, t: float) -> np.ndarray:
        """Reference joint velocity [rad/s] at tick time ``t`` [s] from the estimate (its
        correction against the reference at the estimate's own time, see the module
        docstring)."""
        q, qd = self.q_est, self.qd_est
        q_now, qd_des = self.traj.sample(t)
        q_des = self.traj.sample(min(self.t_est, t))[0]  # where the arm should have been then
        if self.cfg.space == "joint":
            return self.cfg.kp * (q_des - q) + qd_des
        ee = self.spec.ee_link
        J = self.model.frame_jacobian(q, ee)[:3]
        y_des = self.model.ee_position(q_des)
        yd_des = self.model.frame_jacobian(q_now, ee)[:3] @ qd_des
        e = y_des - self.model.ee_position(q)
        Jp = J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(3), np.eye(3))
        v = Jp @ (self.cfg.kp * e + yd_des) - self.cfg.kd * qd
        # null space: stay near the joint reference (redundant arms)
        return v + (np.eye(self.model.n) - Jp @ J) @ (self.cfg.kp * (q_des - q))

    def command(self, t: float) -> tuple[np.ndarray, str | None]:
        """Position command [rad] for tick time ``t`` [s], and a state-change message or None."""
        event = None
        if not self.fresh(t):
            if not self.holding:
                event = (
                    f"estimate stale at t={t:.3f} s (last {self.t_est:.3f} s): "
                    "holding the last good estimate"
                )
                if self.q_est is not None:
                    self.q_hold = self.q_est.copy()
                    self.q_cmd = self.q_hold.copy()
            self.holding = True
            return self.q_hold.copy(), event
        if self.holding:
            event = f"fresh estimates at t={t:.3f} s: tracking"
            self.holding = False
            self.q_cmd = self.q_est.copy()
        v = np.clip(self.qd_ref(t), -self.spec.velocity_limit, self.spec.velocity_limit)
        lead = np.radians(self.cfg.max_lead_deg)
        q_cmd = np.clip(self.q_cmd + self.dt * v, self.q_est - lead, self.q_est + lead)
        self.q_cmd = np.clip(q_cmd, self.spec.lower, self.spec.upper)
        return self.q_cmd.copy(), event
