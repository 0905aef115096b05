"""Projected-dynamics optimal control (METHOD.md section 4, controller 4) with Crocoddyl.

Minimise ``sum_k dt (qd^T Qqd qd + tau^T R tau)`` (published choice
``Qq = 0, Qqd = I, R = I``) subject to the constrained dynamics, the joint,
velocity and torque limits and the terminal goal ``y(T) = y_d`` (with the arm
at rest). The constrained dynamics are Crocoddyl's contact forward dynamics
with a 1-D contact along the constraint normal at the task frame: the unique
solution of ``M qdd + h = tau - Jc^T lambda``, ``Jc qdd + Jcd qd = 0`` — the
same accelerations as :func:`visarm_core.projected_dynamics.forward_dynamics`
(``qdd = Mc^-1 (P (tau - h) + Cc qd)``; a unit test checks the equality).
Solved by Crocoddyl's box-constrained FDDP (a maintained solver, not a
hand-rolled gradient loop); the solution carries its feedback gains.

Units: q [rad], qd [rad/s], tau [N m], positions [m], time [s].
"""

from __future__ import annotations

from dataclasses import dataclass, field

import crocoddyl
import numpy as np
import pinocchio as pin

from .model import RobotModel


@dataclass
class OCSettings:
    """Weights and solver settings.

    Attributes:
        w_qd / w_tau: running weights on ``|qd|^2`` and ``|tau|^2``.
        w_goal: terminal weight on the task position error [1/m^2].
        w_rest: terminal weight on the final joint velocities.
        w_limits: weight of the joint/velocity limit barriers.
        limit_margin: fraction of the joint/velocity range kept free of the barrier.
        iterations: maximum FDDP iterations.
        baumgarte: contact drift stabilisation gains ``(Kp, Kd)``.
    """

    w_qd: float = 1.0
    w_tau: float = 1.0
    w_goal: float = 1e6
    w_rest: float = 1e3
    w_limits: float = 1e3
    limit_margin: float = 0.02
    iterations: int = 300
    baumgarte: tuple[float, float] = (100.0, 20.0)


@dataclass
class OCSolution:
    """Optimal trajectory: ``xs`` (N+1 x 2n: q then qd), ``us`` (N x n torques), gains ``K`` (N x n
    x 2n)."""

    xs: np.ndarray
    us: np.ndarray
    K: np.ndarray
    dt: float
    converged: bool
    iterations: int
    cost: float
    goal_error_m: float
    extra: dict = field(default_factory=dict)

    def feedback(self, k: int, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Torque of step ``k`` at state ``(q, qd)``: ``u_k - K_k (x - x_k)`` [N m]."""
        k = min(k, len(self.us) - 1)
        x = np.concatenate([q, qd])
        return self.us[k] - self.K[k] @ (x - self.xs[k])


def solve_projected_oc(
    model: RobotModel,
    q0: np.ndarray,
    goal: np.ndarray,
    horizon_s: float,
    dt: float,
    normal: np.ndarray | None = None,
    frame: str | None = None,
    settings: OCSettings | None = None,
    warm_us: np.ndarray | None = None,
) -> OCSolution:
    """Solve the projected-dynamics optimal-control problem from rest at ``q0``.

    Args:
        model: robot model (its Pinocchio model is used as is).
        q0: start configuration [rad]; the arm starts at rest.
        goal: desired task position at ``horizon_s`` [m] (base frame).
        horizon_s, dt: horizon and step [s] (``round(horizon_s / dt)`` steps).
        normal: constraint normal (3,) at the task frame (``Jc = n^T J``); None: free motion.
        frame: task frame (default the robot's end effector).
        warm_us: initial torque guess (N x n), e.g. a controller's torques.
    """
    st = settings or OCSettings()
    spec, pm = model.spec, model.model
    fid = model.frame_id(frame or spec.ee_link)
    n, N = model.n, int(round(horizon_s / dt))
    state = crocoddyl.StateMultibody(pm)
    act = crocoddyl.ActuationModelFull(state)
    nu = act.nu

    def contacts():
        cm = crocoddyl.ContactModelMultiple(state, nu)
        if normal is not None:
            nz = np.asarray(normal, float) / np.linalg.norm(normal)
            ref = np.array([1.0, 0, 0]) if abs(nz[0]) < 0.9 else np.array([0, 1.0, 0])
            x = np.cross(ref, nz)
            x /= np.linalg.norm(x)
            R = np.column_stack([x, np.cross(nz, x), nz])
            pin.framesForwardKinematics(pm, model.data, np.asarray(q0, float))
            height = float(nz @ model.data.oMf[fid].translation)
            c = crocoddyl.ContactModel1D(
                state, fid, height, pin.LOCAL_WORLD_ALIGNED, R, nu, np.array(st.baumgarte, float)
            )
            cm.addContact("surface", c)
        return cm

    lo = np.concatenate([spec.lower, -spec.velocity_limit])
    hi = np.concatenate([spec.upper, spec.velocity_limit])
    span = hi - lo
    bounds = crocoddyl.ActivationBounds(lo + st.limit_margin * span, hi - st.limit_margin * span)

    def dam(terminal: bool):
        costs = crocoddyl.CostModelSum(state, nu)
        limits = crocoddyl.CostModelResidual(
            state,
            crocoddyl.ActivationModelQuadraticBarrier(bounds),
            crocoddyl.ResidualModelState(state, np.zeros(2 * n), nu),
        )
        costs.addCost("limits", limits, st.w_limits)
        if terminal:
            costs.addCost(
                "goal",
                crocoddyl.CostModelResidual(
                    state,
                    crocoddyl.ResidualModelFrameTranslation(
                        state, fid, np.asarray(goal, float), nu
                    ),
                ),
                st.w_goal,
            )
            w = np.concatenate([np.zeros(n), np.ones(n)])
            costs.addCost(
                "rest",
                crocoddyl.CostModelResidual(
                    state,
                    crocoddyl.ActivationModelWeightedQuad(w),
                    crocoddyl.ResidualModelState(state, np.zeros(2 * n), nu),
                ),
                st.w_rest,
            )
        else:
            w = np.concatenate([np.zeros(n), np.ones(n)])
            costs.addCost(
                "qd",
                crocoddyl.CostModelResidual(
                    state,
                    crocoddyl.ActivationModelWeightedQuad(w),
                    crocoddyl.ResidualModelState(state, np.zeros(2 * n), nu),
                ),
                2.0 * st.w_qd,
            )
            costs.addCost(
                "tau",
                crocoddyl.CostModelResidual(state, crocoddyl.ResidualModelControl(state, nu)),
                2.0 * st.w_tau,
            )  # crocoddyl costs are w/2 |r|^2
        d = crocoddyl.DifferentialActionModelContactFwdDynamics(
            state, act, contacts(), costs, 0.0, True
        )
        d.u_lb, d.u_ub = -spec.torque_limit, spec.torque_limit
        return d

    running = [crocoddyl.IntegratedActionModelEuler(dam(False), dt) for _ in range(N)]
    terminal = crocoddyl.IntegratedActionModelEuler(dam(True), 0.0)
    x0 = np.concatenate([np.asarray(q0, float), np.zeros(n)])
    problem = crocoddyl.ShootingProblem(x0, running, terminal)
    solver = crocoddyl.SolverBoxFDDP(problem)
    if warm_us is None:
        us0 = list(problem.quasiStatic([x0] * N))
    else:
        us0 = [np.asarray(u, float) for u in warm_us[:N]]
    xs0 = problem.rollout(us0)
    converged = solver.solve(list(xs0), us0, st.iterations, False)
    xs, us = np.array(solver.xs), np.array(solver.us)
    pin.framesForwardKinematics(pm, model.data, xs[-1][:n])
    err = float(np.linalg.norm(model.data.oMf[fid].translation - np.asarray(goal, float)))
    return OCSolution(
        xs=xs,
        us=us,
        K=np.array(solver.K),
        dt=dt,
        converged=bool(converged),
        iterations=int(solver.iter),
        cost=float(solver.cost),
        goal_error_m=err,
    )
