"""Projected dynamics (METHOD.md section 4): constraint projector, constrained
dynamics, recovered constraint torques, and the controllers built on them.

Notation: ``M`` inertia, ``h`` Coriolis + centrifugal + gravity, ``g`` gravity,
``Jc`` constraint Jacobian (``Jc qd = 0``), ``P = I - Jc^+ Jc``,
``C = -Jc^+ Jcd``, ``Mc = M + P M - (P M)^T``, ``Cc = M C``.
Units: q [rad], qd [rad/s], torques [N m], task positions [m], forces [N].
All dynamics come from Pinocchio (no hand-written dynamics).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .model import RobotModel


def pinv(A: np.ndarray, rcond: float = 1e-10) -> np.ndarray:
    """Moore-Penrose pseudo-inverse."""
    return np.linalg.pinv(A, rcond=rcond)


def projector(Jc: np.ndarray) -> np.ndarray:
    """``P = I - Jc^+ Jc``: the orthogonal projector onto the motions the constraint allows."""
    n = Jc.shape[1]
    if Jc.size == 0:
        return np.eye(n)
    return np.eye(n) - pinv(Jc) @ Jc


@dataclass
class ConstrainedTerms:
    """Everything the projected controllers need at one state."""

    M: np.ndarray
    h: np.ndarray
    g: np.ndarray
    P: np.ndarray
    C: np.ndarray
    Mc: np.ndarray
    Cc: np.ndarray
    Jc: np.ndarray
    Jcd: np.ndarray


def constrained_terms(M, h, g, Jc, Jcd) -> ConstrainedTerms:
    """``P, C, Mc, Cc`` from the dynamics and the constraint Jacobian and its derivative."""
    Jc, Jcd = np.atleast_2d(Jc), np.atleast_2d(Jcd)
    P = projector(Jc)
    C = -pinv(Jc) @ Jcd if Jc.size else np.zeros_like(M)
    PM = P @ M
    Mc = M + PM - PM.T
    return ConstrainedTerms(M, h, g, P, C, Mc, M @ C, Jc, Jcd)


def forward_dynamics(ct: ConstrainedTerms, tau: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Constrained forward dynamics ``qdd = Mc^-1 (P tau - P h + Cc qd)`` [rad/s^2]."""
    return np.linalg.solve(ct.Mc, ct.P @ tau - ct.P @ ct.h + ct.Cc @ qd)


def constraint_torques(ct: ConstrainedTerms, tau: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """``Jc^T lambda`` [N m]: the joint torques the constraint takes.

    ``(I-P) tau - (I-P) h - mu (P tau - P h + Cc qd)``, ``mu = (I-P) M Mc^-1``.
    METHOD.md prints ``- Cc qd`` inside the bracket; substituting the
    constrained forward dynamics into ``M qdd + h = tau - Jc^T lambda`` gives
    ``+ Cc qd`` (the unit test checks exactly that identity).
    """
    n = len(tau)
    eye = np.eye(n)
    mu = (eye - ct.P) @ ct.M @ np.linalg.inv(ct.Mc)
    return (eye - ct.P) @ tau - (eye - ct.P) @ ct.h - mu @ (ct.P @ tau - ct.P @ ct.h + ct.Cc @ qd)


class Dynamics:
    """Pinocchio dynamics of a robot at a state, with end-effector kinematics.

    Args:
        model: :class:`RobotModel`; frame: task frame (default the end effector).
    """

    def __init__(self, model: RobotModel, frame: str | None = None):
        self.model = model
        self.fid = model.frame_id(frame or model.spec.ee_link)
        self.n = model.n

    def at(self, q: np.ndarray, qd: np.ndarray) -> dict:
        """``M, h, g``; the task position ``y`` [m], ``J``, ``Jd`` (3 x n), ``Jdqd``; and for pose
        tasks the frame's rotation ``R`` and the 6 x n ``J6``, ``Jd6`` (linear rows first,
        angular velocity in the world frame), ``Jd6qd``."""
        m, d = self.model.model, self.model.data
        q, qd = np.asarray(q, float), np.asarray(qd, float)
        M = pin.crba(m, d, q)
        M = np.triu(M) + np.triu(M, 1).T
        h = pin.nonLinearEffects(m, d, q, qd).copy()
        g = pin.computeGeneralizedGravity(m, d, q).copy()
        pin.computeJointJacobiansTimeVariation(m, d, q, qd)
        pin.forwardKinematics(m, d, q, qd)
        pin.updateFramePlacements(m, d)
        J6 = pin.getFrameJacobian(m, d, self.fid, pin.LOCAL_WORLD_ALIGNED).copy()
        Jd6 = pin.getFrameJacobianTimeVariation(m, d, self.fid, pin.LOCAL_WORLD_ALIGNED).copy()
        y = d.oMf[self.fid].translation.copy()
        J, Jd = J6[:3], Jd6[:3]
        return {
            "M": M,
            "h": h,
            "g": g,
            "y": y,
            "J": J,
            "Jd": Jd,
            "Jdqd": Jd @ qd,
            "R": d.oMf[self.fid].rotation.copy(),
            "J6": J6,
            "Jd6": Jd6,
            "Jd6qd": Jd6 @ qd,
        }


def cartesian_constraint(
    L: np.ndarray, J: np.ndarray, Jd: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``Jc = L J``, ``Jcd = L Jd`` for task-space constraints ``L yd = 0`` (rows of L: constrained
    directions)."""
    L = np.atleast_2d(L)
    return L @ J, L @ Jd


# ---------------------------------------------------------------- controllers (METHOD.md 4.1-4.6)
def pd_gravity(J, e, qd, g, Kp: float, Kd: float) -> np.ndarray:
    """1. kinematic (PD + gravity): ``tau = J^T Kp e - Kd qd + g``."""
    return J.T @ (Kp * e) - Kd * qd + g


def classical_id(M, J, Jdqd, yr_dd, h) -> np.ndarray:
    """2. classical inverse dynamics: ``tau = M J^+ (yr_dd - Jd qd) + h``."""
    return M @ pinv(J) @ (yr_dd - Jdqd) + h


def projected_id(ct: ConstrainedTerms, J, Jdqd, yr_dd) -> np.ndarray:
    """3. projected inverse dynamics: ``tau = P (M J^+ (yr_dd - Jd qd) + h)``."""
    return ct.P @ (ct.M @ pinv(J) @ (yr_dd - Jdqd) + ct.h)


def projected_osc(
    ct: ConstrainedTerms, J, Jd, qd, yr_dd, tau0=None, lambda_des=None
) -> np.ndarray:
    """5. projected operational-space control ``tau = P J^T F + P N tau_0 + tau_C``.

    ``tau_0`` (n) is a null-space torque (e.g. ``-Kd qd + Kp (q_d - q)``);
    ``lambda_des`` (rows of Jc) a desired contact force [N] (adds ``tau_C``).
    """
    n = ct.M.shape[0]
    Mci = np.linalg.inv(ct.Mc)
    A = J @ Mci @ ct.P @ J.T
    Lc = pinv(A)
    F = Lc @ yr_dd + Lc @ (J @ Mci @ ct.P @ ct.h - (Jd + J @ Mci @ ct.Cc) @ qd)
    tau = ct.P @ J.T @ F
    if tau0 is not None:
        JTsharp = Lc @ J @ Mci @ ct.P
        N = np.eye(n) - J.T @ JTsharp
        tau = tau + ct.P @ N @ tau0
    if lambda_des is not None:
        tau = tau + contact_force_torque(ct, tau, qd, lambda_des)
    return tau


def contact_force_torque(
    ct: ConstrainedTerms, tau_m: np.ndarray, qd: np.ndarray, lambda_des
) -> np.ndarray:
    """``tau_C`` [N m]: added to a motion torque ``tau_m`` it makes the constraint force
    ``lambda_des``.

    ``tau_C = (I-P) h + (I-P) M Mc^-1 (P tau_m - P h + Cc qd) + Jc^T lambda_des``
    (METHOD.md 4.5, with ``+ Cc qd`` as in :func:`constraint_torques`): it
    cancels the torque the constraint would take and adds ``Jc^T lambda_des``;
    it lies in the constrained directions only, so the motion is unchanged.
    Sign: ``M qdd + h = tau - Jc^T lambda``, so a surface pushing back on the
    end effector with ``f`` [N] along the constraint row is ``lambda = -f``.
    """
    eye = np.eye(ct.M.shape[0])
    Q = eye - ct.P
    return (
        Q @ ct.h
        + Q @ ct.M @ np.linalg.solve(ct.Mc, ct.P @ tau_m - ct.P @ ct.h + ct.Cc @ qd)
        + ct.Jc.T @ np.atleast_1d(np.asarray(lambda_des, float))
    )


def orientation_acceleration(
    R_des: np.ndarray, R: np.ndarray, w: np.ndarray, Kp: float, Kd: float
) -> np.ndarray:
    """Reference angular acceleration [rad/s^2] holding a fixed orientation ``R_des``:
    ``Kp log(R_des R^T) - Kd w`` (``w`` the world-frame angular velocity [rad/s])."""
    return Kp * pin.log3(R_des @ R.T) - Kd * np.asarray(w)


def task_acceleration(y_des, yd_des, ydd_des, y, yd, Kp: float, Kd: float) -> np.ndarray:
    """Reference task acceleration ``ydd_des + Kd (yd_des - yd) + Kp (y_des - y)`` [m/s^2]
    (METHOD.md 4: ``yr_dd``); ``y`` [m] and ``yd`` [m/s] are the measured task position and
    velocity."""
    return np.asarray(ydd_des) + Kd * (np.asarray(yd_des) - yd) + Kp * (np.asarray(y_des) - y)


def selection_osc(
    M, J, Jd, qd, h, yr_dd, S: np.ndarray, F_d: np.ndarray, tau_null=None
) -> np.ndarray:
    """6. selection-matrix operational-space control ``tau = J^T (F_m + F_a + F_cpg)``.

    ``S`` (3x3) selects the force-controlled directions; ``F_d`` the force the
    end effector applies [N]. ``tau_null`` (n, optional) is added through the
    dynamically consistent null-space projector ``I - J^T J^T#``,
    ``J^T# = L J M^-1``: a redundant arm needs it (e.g. ``h - Kd qd``), as
    ``J^T F_cpg`` compensates only the task-space part of ``h`` and the null
    space would otherwise fall under gravity.
    """
    Mi = np.linalg.inv(M)
    L = pinv(J @ Mi @ J.T)
    eye = np.eye(len(yr_dd))
    F_m = L @ (eye - S) @ yr_dd
    F_a = S @ F_d
    F_cpg = (Mi @ J.T @ L).T @ h - L @ Jd @ qd
    tau = J.T @ (F_m + F_a + F_cpg)
    if tau_null is not None:
        tau = tau + (np.eye(M.shape[0]) - J.T @ L @ J @ Mi) @ tau_null
    return tau
