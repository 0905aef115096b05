"""``visarm bench control`` — projected-dynamics control (METHOD.md section 4).

Every run is simulated in PyBullet (:class:`visarm_core.sim_arm.SimArm`,
effort mode, 1 ms physics) with the constraint as a **real contact**: a slab
the end effector's collision sphere rests on. The control laws are the live
graph's (:func:`visarm_core.torque_control.law_torque`, ``controller.mode``),
with the optimal control of :mod:`visarm_core.optimal_control` and the
selection-matrix baseline of :mod:`visarm_core.projected_dynamics`, on
Pinocchio dynamics; the constraint (the surface normal) is known, as in the
published set-ups. The laws run on the simulator's joint state here (like the
published simulation study): this benchmark measures the control laws; the
live graph runs the same functions on the camera estimates.

1. Wall slide, planar 3-DOF arm in a vertical plane (links 1 m, 1 kg), the end
   effector sliding on a rigid wall (the floor ``z = const`` under it) from
   ``x = 1.2`` to ``x = 2.0 m``, 200 steps of 0.01 s, Kp = 200, Kd = 50:
   controllers 1-4 (PD + gravity, classical ID, projected ID, projected-dynamics
   optimal control), then the same task with a desired contact force of 5 N
   (projected ID + ``tau_C``; OC motion + projected force term).
2. Decoupling: selection-matrix operational-space control vs the projector on
   the pure motion task and the motion + 5 N force task.
3. iiwa (with a spherical wiping tip) wiping a circle on a board (known
   normal), a table under the tool and a whiteboard in front of it:
   ``P J^T F``; ``+ null space``; ``+ tau_C`` (lambda_des = -5 N); pure
   position control (joint-space computed torque on the circle's inverse
   kinematics, pressed 2 mm into the board); and ours: ``tau_C`` switched on
   only while the contact force the model predicts is below a threshold.

Targets (issue 5): projected ID total squared torque <= 0.5 x classical ID
with the same path (max difference < 1 mm); OC <= 0.5 x projected; contact
force within 2 % of 5 N; wiping RMS error <= 3 mm for the projected variants
at lower torque than position control.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from visarm_core import projected_dynamics as pd
from visarm_core.model import RobotModel
from visarm_core.optimal_control import solve_projected_oc
from visarm_core.robots import get_robot
from visarm_core.scenario import Scenario, validate_scenario
from visarm_core.sim_arm import SimArm
from visarm_core.torque_control import law_torque
from visarm_core.trajectory import TaskCircle, TaskLine, circle_basis

from .report import write_report

WALL = {
    "start": [1.2, 0.0, -0.9],
    "goal": [2.0, 0.0, -0.9],
    "steps": 200,
    "dt": 0.01,
    "kp": 200.0,
    "kd": 50.0,
    "force_n": 5.0,
    "posture_deg": [-10.0, -60.0, -60.0],
}
EE_RADIUS = 0.03  # collision sphere of the planar arm's end effector [m]
NORMAL = np.array([0.0, 0.0, 1.0])
# Selection OSC null-space joint damping [N m s]; WALL kd = 50 is unstable at 100 Hz on link 3.
KD_NULL = 5.0


def _surface_scenario(
    robot: str, q0: np.ndarray, point, normal, duration: float, size: float, friction: float = 0.0
) -> Scenario:
    return validate_scenario(
        {
            "name": f"bench_control_{robot}",
            "robot": robot,
            "duration_s": duration,
            "home_deg": np.degrees(q0).tolist(),
            "home_hold_s": 0.0,
            "environment": {
                "surfaces": [
                    {
                        "point": list(point),
                        "normal": list(normal),
                        "size_m": size,
                        "friction": friction,
                    }
                ]
            },
        }
    )


class TorqueRun:
    """Closed-loop torque control of a :class:`SimArm` at ``dt``; logs path, torques and contact
    force.

    ``law(k, t, q, qd, terms) -> tau`` where ``terms`` is :meth:`Dynamics.at` plus
    ``yd`` (task velocity) and ``ct`` (constrained terms for the surface normal).
    """

    def __init__(
        self,
        scenario: dict,
        model: RobotModel,
        normal: np.ndarray,
        dt: float,
        frame: str | None = None,
    ):
        self.arm = SimArm(scenario)
        self.dyn = pd.Dynamics(model, frame)
        self.normal, self.dt = np.atleast_2d(normal), dt

    def terms(self, q, qd) -> dict:
        a = self.dyn.at(q, qd)
        a["yd"] = a["J"] @ qd
        Jc, Jcd = pd.cartesian_constraint(self.normal, a["J"], a["Jd"])
        a["ct"] = pd.constrained_terms(a["M"], a["h"], a["g"], Jc, Jcd)
        return a

    def run(self, law, steps: int) -> dict:
        lim = self.arm.spec.torque_limit
        ys, taus, forces, qs = [], [], [], []
        for k in range(steps):
            q, qd, _ = self.arm.state()
            a = self.terms(q, qd)
            a["qd"] = qd
            tau = np.clip(law(k, k * self.dt, q, qd, a), -lim, lim)
            self.arm.command_effort(tau)
            self.arm.step(self.dt)
            ys.append(a["y"])
            qs.append(q)
            taus.append(self.arm.tau_applied.copy())
            forces.append(float(self.arm.contact_force.sum()))
        q, qd, _ = self.arm.state()
        ys.append(self.dyn.at(q, qd)["y"])
        self.arm.close()
        taus = np.array(taus)
        return {
            "path": np.array(ys),
            "tau": taus,
            "sum_sq_per_step": (taus**2).sum(axis=1),
            "sum_sq_total": float((taus**2).sum()),
            "force_n": np.array(forces),
            "q": np.array(qs),
        }


# ---------------------------------------------------------------- 1 + 2: wall slide, decoupling
def wall_setup():
    model = RobotModel(get_robot("planar3_vertical"))
    q0 = model.ik_position(np.array(WALL["start"]), np.radians(WALL["posture_deg"]))
    wall_point = np.array(WALL["start"]) - EE_RADIUS * NORMAL  # the sphere rests on the wall
    T = WALL["steps"] * WALL["dt"]
    scen = _surface_scenario(
        "planar3_vertical", q0, wall_point + [0.4, 0, 0], NORMAL, T + 0.5, 4.0
    )
    return model, q0, scen, TaskLine(WALL["start"], WALL["goal"], T)


def wall_laws(model, q0, ref, oc) -> dict:
    kp, kd, f = WALL["kp"], WALL["kd"], WALL["force_n"]
    S = np.outer(NORMAL, NORMAL)

    def yr(t, a):
        y_des, yd_des, ydd_des = ref.sample(t)
        return pd.task_acceleration(y_des, yd_des, ydd_des, a["y"], a["yd"], kp, kd)

    def law(mode, t, qd, a, **kw):  # the graph's laws (torque_control), on the true state
        return law_torque(mode, a, qd, yr(t, a), a["J"], a["Jd"], **kw)

    def pdg(k, t, q, qd, a):
        e = ref.sample(t)[0] - a["y"]
        return law_torque("pd_gravity", a, qd, None, a["J"], a["Jd"], e=e, kp=kp, kd=kd)

    def classical(k, t, q, qd, a):
        return law("classical_id", t, qd, a)

    def projected(k, t, q, qd, a):
        return law("projected_id", t, qd, a, ct=a["ct"])

    def projected_force(k, t, q, qd, a):
        return law("projected_id", t, qd, a, ct=a["ct"], lam=np.array([-f]))

    def optimal(k, t, q, qd, a):
        return oc.feedback(k, q, qd)

    def optimal_force(k, t, q, qd, a):
        tm = a["ct"].P @ optimal(k, t, q, qd, a)
        return tm + pd.contact_force_torque(a["ct"], tm, qd, -f)

    def selection(k, t, q, qd, a, fd=0.0):
        # force direction: the desired force plus damping (L S Kd yd, else a disturbance drifts it
        # off the wall); null space: h compensated and damped (a redundant arm's null space falls
        # otherwise)
        Lam = pd.pinv(a["J"] @ np.linalg.solve(a["M"], a["J"].T))
        F_d = -fd * NORMAL - Lam @ S @ (kd * a["yd"])
        return pd.selection_osc(
            a["M"], a["J"], a["Jd"], qd, a["h"], yr(t, a), S, F_d, tau_null=a["h"] - KD_NULL * qd
        )

    return {
        "pd_gravity": pdg,
        "classical_id": classical,
        "projected_id": projected,
        "optimal_control": optimal,
        "projected_id_force": projected_force,
        "optimal_control_force": optimal_force,
        "selection": selection,
        "selection_force": lambda k, t, q, qd, a: selection(k, t, q, qd, a, f),
    }


def _path_stats(run: dict, ref, dt: float, normal=NORMAL) -> dict:
    t = np.arange(len(run["path"])) * dt
    des = np.array([ref.sample(x)[0] for x in t])
    err = np.linalg.norm(run["path"] - des, axis=1)
    off = (run["path"] - des) @ normal  # along the wall normal: + lifted off, - pressed in
    return {
        "path_rms_m": float(np.sqrt(np.mean(err**2))),
        "path_max_m": float(err.max()),
        "final_error_m": float(err[-1]),
        "off_wall_max_m": float(np.abs(off).max()),
        "penetration_max_m": float(max(0.0, -off.min())),
    }


def run_wall_slide(progress=print) -> dict:
    model, q0, scen, ref = wall_setup()
    T, dt = WALL["steps"] * WALL["dt"], WALL["dt"]
    t0 = time.perf_counter()
    oc = solve_projected_oc(model, q0, np.array(WALL["goal"]), T, dt, normal=NORMAL)
    oc_s = time.perf_counter() - t0
    progress(
        f"  optimal control: {'converged' if oc.converged else 'NOT converged'} in "
        f"{oc.iterations} "
        f"iterations, {oc_s:.2f} s, terminal goal error {oc.goal_error_m * 1e3:.2f} mm"
    )
    laws = wall_laws(model, q0, ref, oc)
    runs = {}
    for name, law in laws.items():
        r = TorqueRun(scen, model, NORMAL, dt).run(law, WALL["steps"])
        r.update(_path_stats(r, ref, dt))
        runs[name] = r
        progress(
            f"  {name:22s} sum tau^2 {r['sum_sq_total']:10.1f}  path rms "
            f"{r['path_rms_m'] * 1e3:6.2f} mm  "
            f"final {r['final_error_m'] * 1e3:6.2f} mm  force "
            f"{np.median(r['force_n']):6.2f} N"
        )
    # PD + gravity's joint damping Kd = 50 chatters at 100 Hz (sampled-data limit on link 3): also
    # at 1 kHz
    r = TorqueRun(scen, model, NORMAL, 1e-3).run(laws["pd_gravity"], 10 * WALL["steps"])
    r.update(_path_stats(r, ref, 1e-3))
    pd1k = {
        "sum_sq_total_per_10ms": r["sum_sq_total"] / 10,
        "path_rms_m": r["path_rms_m"],
        "final_error_m": r["final_error_m"],
    }
    progress(
        f"  pd_gravity at 1 kHz      sum tau^2 {pd1k['sum_sq_total_per_10ms']:10.1f} (per "
        "10 ms)  path rms "
        f"{r['path_rms_m'] * 1e3:6.2f} mm  final {r['final_error_m'] * 1e3:6.2f} mm"
    )
    return {
        "runs": runs,
        "pd_gravity_1khz": pd1k,
        "oc": {
            "converged": oc.converged,
            "iterations": oc.iterations,
            "solve_s": oc_s,
            "goal_error_m": oc.goal_error_m,
            "planned_sum_sq": float((oc.us**2).sum()),
        },
        "ref": ref,
        "model": model,
    }


# ---------------------------------------------------------------- 3: iiwa wiping a circle boards:
# posture (tool axis along -normal), surface normal, circle centre offset from the start point [m]
BOARDS = {
    "table": {
        "posture_deg": [0.0, 30.0, 0.0, -90.0, 0.0, 60.0, 0.0],
        "normal": [0.0, 0.0, 1.0],
        "center_offset": [0.1, 0.0, 0.0],
    },  # reaching out (inward, q4 hits its -120 deg limit)
    "whiteboard": {
        "posture_deg": [0.0, 30.0, 0.0, -90.0, 0.0, -30.0, 0.0],
        "normal": [-1.0, 0.0, 0.0],
        "center_offset": [0.0, 0.1, 0.0],
    },
}
WIPE = {
    "radius_m": 0.1,
    "duration_s": 4.0,
    "settle_s": 0.5,
    "rate_hz": 500.0,
    "kp": 400.0,
    "kd": 40.0,
    "kp_null": 25.0,
    "kd_null": 10.0,
    "lambda_des": -5.0,
    "switch_below_n": 2.0,
}


def wipe_setup(board: str = "table"):
    b = BOARDS[board]
    model = RobotModel(get_robot("iiwa_wiper"))
    q0 = np.radians(b["posture_deg"])  # tool axis along -normal
    normal = np.asarray(b["normal"], float)
    start = model.ee_position(q0)
    center = start + b["center_offset"]
    T = WIPE["duration_s"] + WIPE["settle_s"]
    surface = center - model.spec.tool.sphere_radius_m * normal  # the tip sphere rests on it
    scen = _surface_scenario(
        "iiwa_wiper", q0, surface, normal, T + 0.5, 0.4
    )  # clear of the arm's base
    ref = TaskCircle(center, WIPE["radius_m"], normal, WIPE["duration_s"], start=start)
    return model, q0, scen, ref, normal


PRESS_M = 0.002  # position control: reference this far into the board [m]


def joint_reference(model, ref, q0, dt: float, steps: int, offset=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Inverse kinematics of the task reference (+ ``offset`` [m]) on the control grid: (steps+2) x
    n [rad]."""
    qs, q = [], q0.copy()
    for k in range(steps + 2):
        q = model.ik_position(ref.sample(k * dt)[0] + offset, q, q_rest=q0, tol=1e-9)
        qs.append(q)
    return np.array(qs)


def wipe_laws(model, q0, ref, q_ref, dt) -> dict:
    """The wiping controllers. The task is the tip's position and the tool's orientation (held
    pointing down, like a wiping tool): with a position-only task the 4-D null space let the
    wrist tilt 47 deg until the flange hit the board."""
    kp, kd, lam = WIPE["kp"], WIPE["kd"], WIPE["lambda_des"]
    R_des = model.frame_pose(q0, model.spec.ee_link)[:3, :3]

    def yr(t, a):
        y_des, yd_des, ydd_des = ref.sample(t)
        lin = pd.task_acceleration(y_des, yd_des, ydd_des, a["y"], a["yd"], kp, kd)
        return np.concatenate(
            [lin, pd.orientation_acceleration(R_des, a["R"], a["J6"][3:] @ a["qd"], kp, kd)]
        )

    def osc(t, qd, a, **kw):  # the graph's projected_osc (torque_control), on the true state
        return law_torque("projected_osc", a, qd, yr(t, a), a["J6"], a["Jd6"], ct=a["ct"], **kw)

    def qdd_null(q, qd):
        # -Kd qd + Kp (q_d - q) with inertia-scaled gains (the law's null-space torque is
        # h + M qdd_null): scalar joint gains are unstable at 500 Hz on the wrist's small inertias
        # (link 7 spun up to 17 rad/s in 40 ms)
        return WIPE["kp_null"] * (q0 - q) - WIPE["kd_null"] * qd

    def pjf(k, t, q, qd, a):
        # null-space torque h alone: P J^T F compensates only the task-space part of h; without
        # it the redundant arm's null space falls under gravity (q6 ran into its limit in 0.5 s)
        # — a real LWR adds its own gravity compensation under the commanded torque
        return osc(t, qd, a)

    def pjf_null(k, t, q, qd, a):
        return osc(t, qd, a, qdd_null=qdd_null(q, qd))

    def pjf_force(k, t, q, qd, a):
        return osc(t, qd, a, qdd_null=qdd_null(q, qd), lam=lam)

    def pjf_switched(k, t, q, qd, a):
        tm = pjf_null(k, t, q, qd, a)
        # the contact force the model predicts for this torque (no force sensor): lambda of Jc^T
        # lambda
        f = -float(
            np.linalg.lstsq(a["ct"].Jc.T, pd.constraint_torques(a["ct"], tm, qd), rcond=None)[0][0]
        )
        if f >= WIPE["switch_below_n"]:
            return tm
        return tm + pd.contact_force_torque(a["ct"], tm, qd, -WIPE["switch_below_n"])

    def position(
        k, t, q, qd, a
    ):  # joint-space computed torque on the inverse kinematics of the circle
        # pressed PRESS_M into the board (position control wipes by commanding the tool into the
        # surface)
        qr, qr1, qr2 = q_ref[k], q_ref[k + 1], q_ref[k + 2]
        qd_r, qdd_r = (qr1 - qr) / dt, (qr2 - 2 * qr1 + qr) / dt**2
        return a["M"] @ (qdd_r + kd * (qd_r - qd) + kp * (qr - q)) + a["h"]

    return {
        "PJtF": pjf,
        "PJtF_null": pjf_null,
        "PJtF_null_tauC": pjf_force,
        "position": position,
        "PJtF_null_tauC_switched": pjf_switched,
    }


def run_wiping(board: str = "table", progress=print) -> dict:
    model, q0, scen, ref, normal = wipe_setup(board)
    dt = 1.0 / WIPE["rate_hz"]
    steps = int(round((WIPE["duration_s"] + WIPE["settle_s"]) / dt))
    q_ref = joint_reference(model, ref, q0, dt, steps, offset=-PRESS_M * normal)
    runs = {}
    for name, law in wipe_laws(model, q0, ref, q_ref, dt).items():
        r = TorqueRun(scen, model, normal, dt).run(law, steps)
        r.update(_path_stats(r, ref, dt, normal))
        r["contact_kept"] = float(np.mean(r["force_n"] > 0.0))
        runs[name] = r
        progress(
            f"  {board} {name:24s} RMS {r['path_rms_m'] * 1e3:6.2f} mm  sum tau^2 "
            f"{r['sum_sq_total']:12.1f}  "
            f"force median {np.median(r['force_n']):6.2f} N  contact "
            f"{r['contact_kept'] * 100:5.1f} %"
        )
    return {"runs": runs, "board": board}


def summarize_wipe(w: dict) -> dict:
    r = w["runs"]
    out = {
        k: {
            "rms_error_m": v["path_rms_m"],
            "max_error_m": v["path_max_m"],
            "sum_sq_torque": v["sum_sq_total"],
            "contact_force_median_n": float(np.median(v["force_n"])),
            "contact_force_min_n": float(v["force_n"].min()),
            "contact_kept": v["contact_kept"],
            "lift_off_max_m": v["off_wall_max_m"],
        }
        for k, v in r.items()
    }
    pos = out["position"]["sum_sq_torque"]
    for v in out.values():
        v["torque_over_position"] = v["sum_sq_torque"] / pos
    return out


def markdown_wipe(s: dict, board: str) -> str:
    b = BOARDS[board]
    L = [
        f"### {board}: normal {b['normal']}, posture {b['posture_deg']} deg",
        "",
        "| variant | RMS error [mm] | max error [mm] | sum sq torque | / position | contact "
        "force median (min) [N] "
        "| in contact |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for k, v in s.items():
        L.append(
            f"| {k} | {v['rms_error_m'] * 1e3:.2f} | {v['max_error_m'] * 1e3:.2f} | "
            f"{v['sum_sq_torque']:.0f} | "
            f"{v['torque_over_position']:.3f} | {v['contact_force_median_n']:.2f} "
            f"({v['contact_force_min_n']:.2f}) "
            f"| {v['contact_kept'] * 100:.1f} % |"
        )
    proj = [k for k in s if k.startswith("PJtF")]
    ok = [k for k in proj if s[k]["rms_error_m"] <= 3e-3 and s[k]["torque_over_position"] < 1.0]
    sw, on = s["PJtF_null_tauC_switched"], s["PJtF_null_tauC"]
    L += [
        "",
        f"* RMS <= 3 mm at lower torque than position control: {len(ok)}/{len(proj)} "
        "projected variants "
        f"({', '.join(ok) or 'none'})"
        f"{'' if len(ok) == len(proj) else ' — target NOT met on this board'}",
        f"* switched tau_C: {sw['sum_sq_torque'] / on['sum_sq_torque']:.3f} x the always-on "
        "tau_C torque, "
        f"RMS {sw['rms_error_m'] * 1e3:.2f} mm, in contact {sw['contact_kept'] * 100:.1f} % of "
        "the steps",
        "",
    ]
    return "\n".join(L)


# ---------------------------------------------------------------- reporting
def _force_stats(f: np.ndarray, target: float, skip: int = 10) -> dict:
    x = f[skip:]
    return {
        "mean_n": float(x.mean()),
        "mean_error_pct": float(abs(x.mean() - target) / target * 100),
        "max_error_pct": float(np.abs(x - target).max() / target * 100),
    }


def summarize_wall(w: dict) -> dict:
    r = w["runs"]
    tot = {k: v["sum_sq_total"] for k, v in r.items()}
    diff = float(
        np.linalg.norm(r["projected_id"]["path"] - r["classical_id"]["path"], axis=1).max()
    )
    below = int(
        np.sum(r["projected_id"]["sum_sq_per_step"] < r["classical_id"]["sum_sq_per_step"])
    )
    out = {
        "totals": tot,
        "projected_over_classical": tot["projected_id"] / tot["classical_id"],
        "oc_over_projected": tot["optimal_control"] / tot["projected_id"],
        "projected_below_classical_steps": below,
        "steps": WALL["steps"],
        "path_difference_projected_classical_m": diff,
        "paths": {
            k: {
                x: v[x]
                for x in (
                    "path_rms_m",
                    "path_max_m",
                    "final_error_m",
                    "off_wall_max_m",
                    "penetration_max_m",
                )
            }
            for k, v in r.items()
        },
        "force": {
            k: _force_stats(r[k]["force_n"], WALL["force_n"])
            for k in ("projected_id_force", "optimal_control_force", "selection_force")
        },
        "contact_force_median_n": {k: float(np.median(v["force_n"])) for k, v in r.items()},
        "oc": w["oc"],
        "pd_gravity_1khz": w["pd_gravity_1khz"],
    }
    out["force_over_motion"] = {
        "projected": tot["projected_id_force"] / tot["projected_id"],
        "oc_force_over_projected_force": tot["optimal_control_force"] / tot["projected_id_force"],
    }
    out["decoupling"] = {
        "motion": {
            "selection_sum_sq": tot["selection"],
            "projector_sum_sq": tot["projected_id"],
            "path_difference_m": float(
                np.linalg.norm(r["selection"]["path"] - r["projected_id"]["path"], axis=1).max()
            ),
            "selection_force_n": float(np.median(r["selection"]["force_n"])),
            "projector_force_n": float(np.median(r["projected_id"]["force_n"])),
        },
        "motion_force": {
            "selection_sum_sq": tot["selection_force"],
            "projector_sum_sq": tot["projected_id_force"],
            "path_difference_m": float(
                np.linalg.norm(
                    r["selection_force"]["path"] - r["projected_id_force"]["path"], axis=1
                ).max()
            ),
            "selection_force_n": float(np.median(r["selection_force"]["force_n"][10:])),
            "projector_force_n": float(np.median(r["projected_id_force"]["force_n"][10:])),
        },
    }
    return out


def markdown_wall(s: dict) -> str:
    L = [
        "## 1. Wall slide (planar 3-DOF, vertical plane, real contact in PyBullet)",
        "",
        "| controller | sum of squared torques [N^2 m^2] | path RMS vs reference [mm] | max off "
        "the wall line [mm] "
        "| final error [mm] | contact force (median) [N] |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for k, v in s["totals"].items():
        p = s["paths"][k]
        rms = "own timing" if k.startswith("optimal") else f"{p['path_rms_m'] * 1e3:.2f}"
        L.append(
            f"| {k} | {v:.1f} | {rms} | {p['off_wall_max_m'] * 1e3:.2f} | "
            f"{p['final_error_m'] * 1e3:.2f} | "
            f"{s['contact_force_median_n'][k]:.2f} |"
        )
    ok = lambda c: "MET" if c else "NOT met"  # noqa: E731
    pc, op, p1 = s["projected_over_classical"], s["oc_over_projected"], s["pd_gravity_1khz"]
    L += [
        "",
        "* pd_gravity chatters at 100 Hz (joint damping Kd = 50 is at the sampled-data "
        "stability limit of "
        f"link 3); at 1 kHz: {p1['sum_sq_total_per_10ms']:.1f} per 10 ms, path RMS "
        f"{p1['path_rms_m'] * 1e3:.1f} mm, "
        f"final error {p1['final_error_m'] * 1e3:.1f} mm (lags: the gains are too soft for the "
        "task)",
        f"* projected / classical ID total squared torque: **{pc:.3f}** (target <= 0.5: "
        f"{ok(pc <= 0.5)}); "
        f"lower at {s['projected_below_classical_steps']}/{s['steps']} steps; max path "
        "difference "
        f"{s['path_difference_projected_classical_m'] * 1e3:.3f} mm (target < 1 mm: "
        f"{ok(s['path_difference_projected_classical_m'] < 1e-3)})",
        f"* OC / projected ID: **{op:.3f}** (target <= 0.5: {ok(op <= 0.5)}); OC solve "
        f"{s['oc']['solve_s']:.2f} s, {s['oc']['iterations']} FDDP iterations, terminal goal "
        "error "
        f"{s['oc']['goal_error_m'] * 1e3:.2f} mm",
        "",
        "Desired contact force 5 N (first 0.1 s excluded):",
        "",
        "| controller | mean force [N] | mean error [%] | max error [%] | sum sq torque |",
        "|---|---:|---:|---:|---:|",
    ]
    for k, f in s["force"].items():
        L.append(
            f"| {k} | {f['mean_n']:.3f} | {f['mean_error_pct']:.2f} | "
            f"{f['max_error_pct']:.2f} | "
            f"{s['totals'][k]:.1f} |"
        )
    fe = max(
        s["force"]["projected_id_force"]["mean_error_pct"],
        s["force"]["optimal_control_force"]["mean_error_pct"],
    )
    L += [
        "",
        f"* force within 2 % of 5 N: {ok(fe <= 2.0)} (worst mean error {fe:.2f} %); OC "
        "motion + force term "
        f"needs {s['force_over_motion']['oc_force_over_projected_force']:.3f} x the torque of "
        "projected ID + tau_C",
        "",
        "## 2. Decoupling: selection matrix vs projector",
        "",
        "| task | selection sum sq | projector sum sq | path difference [mm] | selection force "
        "[N] | projector force [N] |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for k, d in s["decoupling"].items():
        L.append(
            f"| {k} | {d['selection_sum_sq']:.1f} | {d['projector_sum_sq']:.1f} | "
            f"{d['path_difference_m'] * 1e3:.2f} | {d['selection_force_n']:.2f} | "
            f"{d['projector_force_n']:.2f} |"
        )
    return "\n".join(L) + "\n"


def plot_wall(w: dict, out_dir: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    r, dt = w["runs"], WALL["dt"]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.5))
    for k in ("pd_gravity", "classical_id", "projected_id", "optimal_control"):
        t = np.arange(len(r[k]["sum_sq_per_step"])) * dt
        a1.semilogy(t, np.maximum(r[k]["sum_sq_per_step"], 1e-6), label=k)
        a2.plot(r[k]["path"][:, 0], r[k]["path"][:, 2], label=k)
    (
        a1.set_xlabel("t [s]"),
        a1.set_ylabel("sum of squared torques [N^2 m^2]"),
        a1.legend(),
        a1.grid(True, which="both"),
    )
    a2.axhline(WALL["start"][2] - EE_RADIUS, color="k", lw=2, label="wall (sphere centre - r)")
    a2.set_xlabel("x [m]"), a2.set_ylabel("z [m]"), a2.legend(), a2.grid(True)
    a1.set_title("wall slide: torque per step"), a2.set_title("end-effector paths")
    fig.tight_layout()
    p = out_dir / "control_wall.png"
    fig.savefig(p, dpi=90)
    plt.close(fig)
    return [p]


def run_control_bench(quick: bool, json_path: Path | None, md_path: Path | None) -> dict:
    """Run the benchmark, print and write the report (JSON + markdown + PNG plots next to the
    markdown)."""
    print("wall slide (planar 3-DOF, 200 steps of 0.01 s):")
    w = run_wall_slide()
    s = summarize_wall(w)
    report = {
        "wall_slide": s,
        "projected_over_classical": s["projected_over_classical"],
        "oc_over_projected": s["oc_over_projected"],
    }
    text = "# visarm bench control\n\n" + markdown_wall(s)
    out_dir = Path(md_path).parent if md_path else Path(".")
    out_dir.mkdir(parents=True, exist_ok=True)
    plot_wall(w, out_dir)
    if not quick:
        print("wiping (iiwa with a spherical tip, a circle on a board):")
        report["wiping"] = {}
        text += (
            "\n## 3. iiwa wiping a circle (r = 0.1 m, one turn in 4 s, 500 Hz, real "
            "frictionless contact)\n\n"
            f"Task: tip position + tool orientation, Kp {WIPE['kp']:g}, Kd {WIPE['kd']:g}; "
            "null space "
            f"inertia-scaled posture (kp {WIPE['kp_null']:g}, kd {WIPE['kd_null']:g}) + h; "
            "tau_C with "
            f"lambda_des = {WIPE['lambda_des']:g} N; switched: tau_C only while the contact "
            "force the model "
            f"predicts is below {WIPE['switch_below_n']:g} N. Position control: joint-space "
            "computed torque "
            f"on the inverse kinematics, {PRESS_M * 1e3:g} mm into the board.\n\n"
        )
        for board in BOARDS:
            wp = run_wiping(board)
            report["wiping"][board] = summarize_wipe(wp)
            text += markdown_wipe(report["wiping"][board], board) + "\n"
            plot_wipe(wp, out_dir)
    return write_report(report, text, json_path, md_path)


def plot_wipe(w: dict, out_dir: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    r, dt = w["runs"], 1.0 / WIPE["rate_hz"]
    u, vv = circle_basis(BOARDS[w["board"]]["normal"])
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.5))
    for k, v in r.items():
        t = np.arange(len(v["sum_sq_per_step"])) * dt
        a1.semilogy(t, np.maximum(v["sum_sq_per_step"], 1e-6), label=k, lw=0.8)
        a2.plot(v["path"] @ u, v["path"] @ vv, label=k, lw=0.8)
    (
        a1.set_xlabel("t [s]"),
        a1.set_ylabel("sum of squared torques [N^2 m^2]"),
        a1.legend(fontsize=7),
    )
    a1.grid(True, which="both")
    (
        a2.set_xlabel(f"along {np.round(u, 2).tolist()} [m]"),
        a2.set_ylabel(f"along {np.round(vv, 2).tolist()} [m]"),
    )
    a2.set_aspect("equal"), a2.legend(fontsize=7), a2.grid(True)
    a1.set_title(f"wiping ({w['board']}): torque per step"), a2.set_title("tool paths")
    fig.tight_layout()
    p = out_dir / f"control_wiping_{w['board']}.png"
    fig.savefig(p, dpi=90)
    plt.close(fig)
    return [p]
