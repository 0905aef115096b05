"""Torque-commanded control on estimates (METHOD.md section 4, the live graph's torque modes).

Modes: ``pd_gravity``, ``classical_id``, ``projected_id``, ``projected_osc``
(:data:`TORQUE_MODES`). The task is the end-effector position, or with
``controller.task: pose`` its position and orientation (the inverse-dynamics
modes; a 6+ joint arm); its reference is the forward kinematics of the
scenario's joint reference (``y_des = f(q_des)``, ``yd_des = J(q_des) qd_des``,
``ydd_des`` by a central difference). For the redundant arm the inverse-dynamics modes add a
null-space posture pull toward ``q_des`` (inertia-scaled gains ``null_kp``, ``null_kd``).

Constraints ``Jc`` come from the scenario (``controller.constraint_normal``: a
surface under the end effector, ``Jc = n^T J``) and from the constraint
explorer's estimates (Cartesian rows ``L J`` or joint rows ``L``). The
projected modes remove the normal part of the task acceleration (the surface
holds that direction) and project with ``P = I - Jc^+ Jc``; with
``controller.contact_force_n`` > 0 both add ``tau_C`` so the surface feels that
force instead of the arm's weight.

Why the live set-up presses with a small force instead of leaning: leaning
on a point contact is an inverted-pendulum mode (the arm stands on its tip)
that the 30 Hz camera loop cannot stabilise. Measured on estimates (4 s of
wipe_table, one camera): pure ``projected_id`` 266 mm RMS frictionless, 85 mm
with friction 0.3; with ``contact_force_n`` 5 N, 12 mm. On the true state
leaning is exact and cheap (``visarm bench control``). Gains are soft for the
same reason (``task_kp`` 25 /s^2, ``task_kd`` 10 /s; 50 /s^2 diverged live):
the loop bandwidth must stay well below the camera rate. The shipped
wipe_table (two cameras, 2 N, friction 0.3) tracks to 14 mm RMS live; the
same gains on the true state give 2.8 mm frictionless — the rest is friction
drag against soft gains and the estimates' wrist error.

Safety, as in :mod:`visarm_core.kinematic_control`: before the first
estimate or when the newest is older than ``stale_timeout_s`` the command is
a **position hold** at the last good estimate (the actuators' servo holds the
arm; a torque computed from a stale state is never sent); torques are clipped
to the actuator limits, and a joint estimated faster than its velocity limit
gets no torque (beyond gravity) that would speed it up further.
Units: q [rad], qd [rad/s], tau [N m], y [m], t [s].
"""

from __future__ import annotations

import numpy as np

from . import projected_dynamics as pd
from .kinematic_control import LatestEstimate
from .model import RobotModel
from .scenario import ControllerConfig
from .trajectory import Trajectory

TORQUE_MODES = ("pd_gravity", "classical_id", "projected_id", "projected_osc")


def law_torque(
    mode: str,
    d: dict,
    qd: np.ndarray,
    yr: np.ndarray,
    J: np.ndarray,
    Jd: np.ndarray,
    *,
    e: np.ndarray | None = None,
    kp: float = 0.0,
    kd: float = 0.0,
    ct: pd.ConstrainedTerms | None = None,
    qdd_null: np.ndarray | None = None,
    lam: np.ndarray | None = None,
) -> np.ndarray:
    """The torque [N m] of one of :data:`TORQUE_MODES` (METHOD.md section 4) — the laws the
    live graph runs and ``visarm bench control`` measures.

    Args:
        mode: the law; d: :meth:`Dynamics.at` terms of the state (``M``, ``h``, ``g``).
        qd: joint velocity [rad/s]; yr: task acceleration reference (m x 1); J, Jd: the task
            Jacobian and its derivative (m x n).
        e, kp, kd: ``pd_gravity``'s task position error [m] and gains [1/s^2], [1/s].
        ct: constrained terms (the projected modes; None: unconstrained).
        qdd_null: null-space joint acceleration [rad/s^2] (the redundant arm's posture; None:
            none; ``projected_osc`` takes ``h + M qdd_null`` as its null-space torque).
        lam: desired contact force per constraint row [N] (adds ``tau_C``; projected modes).
    """
    if mode == "pd_gravity":
        return pd.pd_gravity(J, e, qd, d["g"], kp, kd)
    if mode == "projected_osc":
        tau0 = d["h"] + (d["M"] @ qdd_null if qdd_null is not None else 0.0)
        return pd.projected_osc(ct, J, Jd, qd, yr, tau0=tau0, lambda_des=lam)
    if mode not in ("classical_id", "projected_id"):
        raise ValueError(f"not a torque mode: {mode!r} (known: {', '.join(TORQUE_MODES)})")
    Jp = pd.pinv(J)
    qdd = Jp @ (yr - Jd @ qd)
    if qdd_null is not None:
        qdd = qdd + (np.eye(len(qd)) - Jp @ J) @ qdd_null
    tau = d["M"] @ qdd + d["h"]
    if mode == "projected_id" and ct is not None:
        tau = ct.P @ tau
        if lam is not None:  # + tau_C: the surface feels lam instead of the arm's lean
            tau = tau + pd.contact_force_torque(ct, tau, qd, lam)
    return tau


class TorqueController(LatestEstimate):
    """One torque command per tick from the latest estimate.

    Args:
        model: Pinocchio model; traj: joint reference.
        cfg: scenario ``controller`` section (mode, rate_hz, task_kp [1/s^2], task_kd [1/s],
            null_kp, null_kd, constraint_normal, contact_force_n [N], stale_timeout_s [s]).
        q_home: hold position before the first estimate [rad].
    """

    blind_is_fresh = False  # a joint no camera sees would get torques from a frozen estimate: hold

    def __init__(
        self, model: RobotModel, traj: Trajectory, cfg: ControllerConfig, q_home: np.ndarray
    ):
        if cfg.mode not in TORQUE_MODES:
            raise ValueError(f"not a torque mode: {cfg.mode!r} (known: {', '.join(TORQUE_MODES)})")
        super().__init__(cfg.stale_timeout_s)
        self.model, self.traj, self.cfg, self.spec = model, traj, cfg, model.spec
        self.dyn = pd.Dynamics(model)
        self.mode, self.dt = cfg.mode, 1.0 / cfg.rate_hz
        self.pose = cfg.task == "pose"
        if self.pose and model.n < 6:
            raise ValueError(
                f"controller.task pose needs 6 or more joints ({model.spec.name} has {model.n})"
            )
        self.q_hold = np.asarray(q_home, float).copy()
        self.holding = True
        n0 = cfg.constraint_normal
        self.constraints: list[tuple[str, str, np.ndarray]] = []
        if n0 is not None:
            n0 = np.asarray(n0, float)
            self.constraints.append(("cartesian", "bilateral", (n0 / np.linalg.norm(n0))[None, :]))

    def add_constraint(self, space: str, kind: str, L: np.ndarray) -> None:
        """A constraint in force from now on (``space`` joint|cartesian, rows ``L``)."""
        if kind != "none" and np.size(L):
            self.constraints.append((space, kind, np.atleast_2d(np.asarray(L, float))))

    # ------------------------------------------------------------ pieces
    def task_reference(self, t: float) -> tuple[np.ndarray, ...]:
        """End-effector reference at ``t``: ``y_des`` [m], ``yd_des`` [m/s], ``ydd_des`` [m/s^2]
        and, for the pose task, ``R_des``, ``w_des`` [rad/s], ``wd_des`` [rad/s^2] (world
        frame)."""
        ee = self.spec.ee_link

        def vel(s):
            q, qd = self.traj.sample(s)
            return self.model.frame_jacobian(q, ee) @ qd

        q, qd = self.traj.sample(t)
        T = self.model.frame_pose(q, ee)
        v = self.model.frame_jacobian(q, ee) @ qd
        h, t0 = 0.5 * self.dt, max(t - 0.5 * self.dt, 0.0)
        a = (vel(t + h) - vel(t0)) / (t + h - t0)
        return T[:3, 3], v[:3], a[:3], T[:3, :3], v[3:], a[3:]

    def constraint_rows(self, d: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``Jc``, ``Jcd`` of every constraint in force, and the Cartesian normals (for the
        task)."""
        n = self.model.n
        Jc, Jcd, normals = [np.zeros((0, n))], [np.zeros((0, n))], [np.zeros((0, 3))]
        for space, _, L in self.constraints:
            if space == "joint":
                Jc.append(L), Jcd.append(np.zeros_like(L))
            else:
                a, b = pd.cartesian_constraint(L, d["J"], d["Jd"])
                Jc.append(a), Jcd.append(b), normals.append(L)
        return np.vstack(Jc), np.vstack(Jcd), np.vstack(normals)

    def torque(self, t: float, q: np.ndarray, qd: np.ndarray, d: dict | None = None) -> np.ndarray:
        """The mode's torque [N m] at state ``(q, qd)`` (before the safety limits); ``d``: the
        :meth:`Dynamics.at` terms of that state when already computed."""
        c, d = self.cfg, d if d is not None else self.dyn.at(q, qd)
        y_des, yd_des, ydd_des, R_des, w_des, wd_des = self.task_reference(t)
        yd = d["J"] @ qd
        if self.mode == "pd_gravity":
            return law_torque(
                self.mode,
                d,
                qd,
                None,
                d["J"],
                d["Jd"],
                e=y_des - d["y"],
                kp=c.task_kp,
                kd=c.task_kd,
            )
        yr = pd.task_acceleration(y_des, yd_des, ydd_des, d["y"], yd, c.task_kp, c.task_kd)
        J, Jd = d["J"], d["Jd"]
        if self.pose:  # + orientation: ``wd_des + Kd (w_des - w) + Kp log(R_des R^T)``
            w = d["J6"][3:] @ qd
            rot = pd.orientation_acceleration(R_des, d["R"], w - w_des, c.task_kp, c.task_kd)
            yr, J, Jd = np.concatenate([yr, wd_des + rot]), d["J6"], d["Jd6"]
        Jc, Jcd, normals = self.constraint_rows(d)
        projected = self.mode in ("projected_id", "projected_osc") and len(Jc)
        if projected and len(normals):
            # the surface holds the normal direction: no task acceleration there
            B = np.linalg.qr(normals.T)[0]
            yr[:3] = yr[:3] - B @ (B.T @ yr[:3])
        q_des = self.traj.sample(t)[0]
        qdd_null = c.null_kp * (q_des - q) - c.null_kd * qd
        ct = pd.constrained_terms(d["M"], d["h"], d["g"], Jc, Jcd) if projected else None
        lam = None
        if projected and c.contact_force_n > 0 and len(normals) == len(Jc):
            lam = -c.contact_force_n * np.ones(len(Jc))  # Cartesian surfaces only
        if self.mode == "projected_osc" and ct is None:  # nothing to project on yet
            ct = pd.constrained_terms(d["M"], d["h"], d["g"], Jc, Jcd)
        return law_torque(self.mode, d, qd, yr, J, Jd, ct=ct, qdd_null=qdd_null, lam=lam)

    def limit(self, tau: np.ndarray, qd: np.ndarray, g: np.ndarray) -> np.ndarray:
        """Torque and velocity limits: clip to ``torque_limit``; a joint at its speed limit gets
        no torque (beyond gravity ``g`` [N m]) in the direction it is already moving."""
        fast = (np.abs(qd) >= self.spec.velocity_limit) & (np.sign(tau - g) == np.sign(qd))
        tau = np.where(fast, g, tau)
        return np.clip(tau, -self.spec.torque_limit, self.spec.torque_limit)

    # ------------------------------------------------------------ the tick
    def command(self, t: float) -> tuple[str, np.ndarray, str | None]:
        """``("effort", tau)`` or ``("position", q_hold)`` for tick time ``t`` [s], and a
        state-change message."""
        event = None
        if not self.fresh(t):
            if not self.holding:
                # Back to where every joint was last seen (the cameras saw it there a frame ago).
                if self.blind and self.recent(t):
                    event = (
                        f"a joint is not seen at t={t:.3f} s: "
                        "position hold where all were last seen"
                    )
                    self.q_hold = (self.q_seen if self.q_seen is not None else self.q_est).copy()
                else:
                    event = (
                        f"estimate stale at t={t:.3f} s (last {self.t_est:.3f} s): "
                        "position hold at the last good estimate"
                    )
                    self.q_hold = self.q_est.copy()
            self.holding = True
            return "position", self.q_hold.copy(), event
        if self.holding:
            event = f"fresh estimates at t={t:.3f} s: torque control ({self.mode})"
            self.holding = False
        q, qd = self.q_est, self.qd_est
        d = self.dyn.at(q, qd)  # once per tick: the law and the limits share it
        tau = self.limit(self.torque(t, q, qd, d), qd, d["g"])
        if not np.all(np.isfinite(tau)):  # never send NaN: hold instead
            self.holding = True
            self.q_hold = q.copy()
            return "position", self.q_hold.copy(), f"t={t:.3f} s: non-finite torque, position hold"
        return "effort", tau, event
