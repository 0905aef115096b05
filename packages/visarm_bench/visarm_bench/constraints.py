"""``visarm bench constraints`` — constraint estimation by exploration (METHOD.md section 3).

1. 2D table: 10 random tilted unilateral lines, exact velocities, 18 moves.
2. 2D noise sweep: constraint ``[0, 1]``, noise sigma 0.1 .. 0.9 relative to the
   velocity magnitude, 100 trials each; and the error against the number of
   moves at sigma 0.3. Side by side: the published estimator (SVD null space of
   the mismatched moves, sign from matched moves) = ``refine=0``, and ours
   (physics re-classification + noise-cancelling moment matrix).
3. 3D planes on vision estimates: the iiwa's end effector on a horizontal and
   a 47 deg plane (real PyBullet contact, friction 0.2), 64 Cartesian moves of
   5 cm (8 x 8 sphere), observed through the camera + tracker + estimator
   (:class:`VisionLoop`), 10 trials (seeds) each.
4. Joint-space brakes on vision estimates: q1, q2, both; unilateral and
   bilateral; 42 joint moves of 5 deg (+- each joint, 28 mixed).

Targets: 3D planes <= 1.0 deg mean error and the sign right in 10/10;
joint space <= 3 deg, signs right, two simultaneous constraints recovered.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pybullet as pb

from visarm_core.constraints import (
    blocked_velocity,
    estimate_constraint,
    exploration_directions,
    sign_ok,
    subspace_error_deg,
)
from visarm_core.exploration import ExplorationConfig, Explorer, joint_directions
from visarm_core.model import RobotModel
from visarm_core.paths import config_dir
from visarm_core.robots import get_robot
from visarm_core.scenario import Scenario, as_dict, validate_scenario
from visarm_core.sim_world import World

from .estimation import CAMERAS, HOME
from .report import write_report
from .vision_loop import CALIB_FRAMES, VisionLoop

SIGMAS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)
MOVE_COUNTS = (8, 18, 36, 72, 144)
PLANE_ROBOT = (
    "iiwa"  # (iiwa_wiper, a point contact at the EE, measured worse: 4.6 deg horizontal, 2 trials)
)
PLANES = {
    "horizontal": [0.0, 0.0, 1.0],
    "incline_47deg": [0.0, -np.sin(np.radians(47)), np.cos(np.radians(47))],
}
BRAKES = {"q1": [1], "q2": [2], "q1+q2": [1, 2]}
START_S = CALIB_FRAMES / 30 + 1.2  # after the home views and the extrinsic refinement frames


def _err(L_true, est) -> float:
    return (
        subspace_error_deg(L_true, est.L)
        if est.L.shape[0] == np.atleast_2d(L_true).shape[0]
        else 90.0
    )


def table_2d(n: int = 10, seed: int = 0) -> list[dict]:
    """Random tilted unilateral lines, exact observed velocities (sliding along the line)."""
    rng = np.random.default_rng(seed)
    V = exploration_directions(2, 9)
    out = []
    for _ in range(n):
        a = rng.uniform(-np.pi / 3, np.pi / 3)
        L = np.array([[-np.sin(a), np.cos(a)]])
        est = estimate_constraint(V, blocked_velocity(V, L, True))
        out.append(
            {
                "tilt_deg": round(float(np.degrees(a)), 2),
                "error_deg": round(_err(L, est), 4),
                "sign_ok": est.kind == "unilateral" and sign_ok(L, est.L),
            }
        )
    return out


def _noisy_trials(sigma: float, n_moves: int, trials: int, seed: int, refine: int) -> dict:
    rng = np.random.default_rng(seed)
    L = np.array([[0.0, 1.0]])
    a = np.linspace(0, 2 * np.pi, n_moves, endpoint=False)
    V = np.stack([np.cos(a), np.sin(a)], 1)
    errs, signs = [], []
    for _ in range(trials):
        obs = blocked_velocity(V, L, True) + sigma * rng.normal(size=V.shape)
        est = estimate_constraint(V, obs, refine=refine)
        errs.append(_err(L, est))
        signs.append(est.kind == "unilateral" and sign_ok(L, est.L))
    return {
        "mean_error_deg": round(float(np.mean(errs)), 3),
        "sd_error_deg": round(float(np.std(errs)), 3),
        "sign_ok_pct": round(100 * float(np.mean(signs)), 1),
    }


def noise_sweep(trials: int = 100) -> dict:
    out = {"sigma": {}, "moves_at_sigma_0.3": {}}
    for sg in SIGMAS:
        out["sigma"][str(sg)] = {
            "ours": _noisy_trials(sg, 18, trials, 1, 5),
            "published": _noisy_trials(sg, 18, trials, 1, 0),
        }
    for m in MOVE_COUNTS:
        out["moves_at_sigma_0.3"][str(m)] = {
            "ours": _noisy_trials(0.3, m, trials, 2, 5),
            "published": _noisy_trials(0.3, m, trials, 2, 0),
        }
    return out


def _touching_point(s: Scenario, normal, gap_m: float = 0.0005) -> list[float]:
    """A plane point for ``normal`` so that the arm at home just touches the plane (``gap_m``
    off)."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    model = RobotModel(get_robot(s.robot))
    ee = model.ee_position(np.radians(s.home_deg))
    far = 0.3
    probe = validate_scenario(
        {
            **as_dict(s),
            "environment": {
                "surfaces": [
                    {"point": (ee - far * n).tolist(), "normal": n.tolist(), "size_m": 0.3}
                ]
            },
        }
    )
    w = World(probe)
    w.set_joint_positions(np.radians(s.home_deg))
    pts = pb.getClosestPoints(w.robot, w.surfaces[0], distance=1.0, physicsClientId=w.cid)
    gap = min(p[8] for p in pts)
    w.close()
    return (ee - (far - gap + gap_m) * n).tolist()


def _scenario(
    seed: int, surfaces=(), brakes=(), duration: float = 10.0, robot: str = "iiwa"
) -> Scenario:
    cam = [dict(CAMERAS[0], rate_hz=30, pixel_noise_std=2.0)]
    return validate_scenario(
        {
            "name": "bench_constraints",
            "robot": robot,
            "duration_s": duration,
            "seed": seed,
            "home_deg": HOME,
            "cameras": cam,
            "home_hold_s": CALIB_FRAMES / 30 + 0.05,
            "trajectory": {"type": "hold"},
            "controller": {"mode": "open_loop"},
            "environment": {"surfaces": list(surfaces), "brakes": list(brakes)},
        }
    )


def explore_on_vision(s: Scenario, cfg: ExplorationConfig, seed: int) -> Explorer:
    """Hold home through calibration, then explore from the estimate; returns the finished
    explorer."""
    loop = VisionLoop(s, seed)
    model = RobotModel(loop.arm.spec)
    q_home = np.radians(s.home_deg)
    q_hold, explorer = None, None
    while True:
        t = loop.t
        e = loop.sense()
        if explorer is None:
            if e is not None and t >= START_S:
                q_hold = e.q
                explorer = Explorer(model, q_hold, t, cfg)
            loop.act(q_home)
            continue
        if e is not None:
            explorer.observe(t, e.q)
        if explorer.finished(t):
            break
        loop.act(explorer.command(t))
    loop.close()
    return explorer


def planes_3d(trials: int, robot: str = PLANE_ROBOT) -> dict:
    out = {}
    # 5 estimates averaged at each end of a move (the 0.3 s settle holds 9 frames; 3: horizontal
    # 1.066 deg)
    cfg = ExplorationConfig(
        space="cartesian", amplitude=0.05, move_s=0.25, settle_s=0.3, rest_s=0.3, average=5
    )
    for name, n in PLANES.items():
        rows = []
        base = _scenario(0, robot=robot)
        point = _touching_point(base, n)
        for k in range(trials):
            s = _scenario(
                10 + k,
                surfaces=[{"point": point, "normal": n, "size_m": 0.3}],
                duration=80.0,
                robot=robot,
            )
            t0 = time.monotonic()
            est = explore_on_vision(s, cfg, seed=10 + k).result()
            L = np.array([n])
            rows.append(
                {
                    "seed": 10 + k,
                    "L": est.L.round(4).tolist(),
                    "kind": est.kind,
                    "error_deg": round(_err(L, est), 3),
                    "sign_ok": est.kind == "unilateral" and sign_ok(L, est.L),
                    "confidence": round(est.confidence, 3),
                }
            )
            print(
                f"  plane {name} trial {k + 1}/{trials}: error {rows[-1]['error_deg']} deg, "
                f"{est.kind}, sign "
                f"{'ok' if rows[-1]['sign_ok'] else 'WRONG'}  ({time.monotonic() - t0:.0f} s)",
                flush=True,
            )
        e = [r["error_deg"] for r in rows]
        out[name] = {
            "true_L": np.round(n, 4).tolist(),
            "trials": rows,
            "mean_error_deg": round(float(np.mean(e)), 3),
            "sd_error_deg": round(float(np.std(e)), 3),
            "signs_ok": sum(r["sign_ok"] for r in rows),
        }
    return out


def joint_brakes() -> dict:
    out = {}
    cfg = ExplorationConfig(
        space="joint",
        amplitude=np.radians(5.0),
        move_s=0.3,
        settle_s=0.3,
        rest_s=0.3,
        directions=joint_directions(7, 28),
        average=5,
    )
    for kind in ("unilateral", "bilateral"):
        for name, joints in BRAKES.items():
            # at the hold angle; unilateral: the joint may move up, not down (L = +e_j)
            brakes = [
                {
                    "joint": j,
                    "angle_deg": HOME[j - 1],
                    "kind": kind,
                    "side": "lower",
                    "from_s": START_S - 0.5,
                }
                for j in joints
            ]
            s = _scenario(20, brakes=brakes, duration=60.0)
            t0 = time.monotonic()
            est = explore_on_vision(s, cfg, seed=20).result()
            L = np.eye(7)[[j - 1 for j in joints]]
            ok_kind = est.kind == kind
            signs = (
                sign_ok(L, est.L)
                if kind == "unilateral" and est.L.shape[0] == L.shape[0]
                else None
            )
            out[f"{name} {kind}"] = {
                "L": est.L.round(4).tolist(),
                "kind": est.kind,
                "kind_ok": ok_kind,
                "constraints": int(est.L.shape[0]),
                "error_deg": round(_err(L, est), 3),
                "sign_ok": signs,
            }
            r = out[f"{name} {kind}"]
            print(
                f"  brakes {name} {kind}: {r['constraints']} constraint(s), {est.kind}, error "
                f"{r['error_deg']} deg"
                + (f", sign {'ok' if signs else 'WRONG'}" if signs is not None else "")
                + f"  ({time.monotonic() - t0:.0f} s)",
                flush=True,
            )
    return out


def run_constraints_bench(quick: bool, json_path: Path | None, md_path: Path | None) -> dict:
    t0 = time.monotonic()
    report = {"date": time.strftime("%Y-%m-%d %H:%M"), "quick": quick}
    report["table_2d"] = table_2d()
    print(f"2D table: max error {max(r['error_deg'] for r in report['table_2d'])} deg", flush=True)
    report["noise_sweep_2d"] = noise_sweep(20 if quick else 100)
    print(f"2D noise sweep done ({time.monotonic() - t0:.0f} s)", flush=True)
    report["joint_brakes"] = joint_brakes()
    report["planes_3d"] = planes_3d(2 if quick else 10)
    return write_report(report, markdown(report), json_path, md_path)


def markdown(r: dict) -> str:
    L = [
        f"# visarm bench constraints ({r['date']}{', quick' if r['quick'] else ''})",
        "",
        "## 2D table (10 random tilted unilateral lines, exact, 18 moves)",
        "",
        "| tilt [deg] | " + " | ".join(f"{x['tilt_deg']}" for x in r["table_2d"]) + " |",
        "|---|" + "---|" * len(r["table_2d"]),
        "| error [deg] | " + " | ".join(f"{x['error_deg']:.2g}" for x in r["table_2d"]) + " |",
        "| sign | " + " | ".join("ok" if x["sign_ok"] else "WRONG" for x in r["table_2d"]) + " |",
        "",
        "## 2D noise sweep (constraint [0, 1], 18 moves; noise sigma relative to |v|)",
        "",
        "| sigma | ours: mean (sd) [deg] | sign ok | published: mean (sd) [deg] | sign ok | "
        "ours / published |",
        "|---|---|---|---|---|---|",
    ]
    for sg, v in r["noise_sweep_2d"]["sigma"].items():
        o, p = v["ours"], v["published"]
        L.append(
            f"| {sg} | {o['mean_error_deg']} ({o['sd_error_deg']}) | {o['sign_ok_pct']}% | "
            f"{p['mean_error_deg']} ({p['sd_error_deg']}) | {p['sign_ok_pct']}% | "
            f"{o['mean_error_deg'] / max(p['mean_error_deg'], 1e-9):.2f} |"
        )
    L += ["", "| moves (sigma 0.3) | ours [deg] | published [deg] |", "|---|---|---|"]
    for m, v in r["noise_sweep_2d"]["moves_at_sigma_0.3"].items():
        L.append(f"| {m} | {v['ours']['mean_error_deg']} | {v['published']['mean_error_deg']} |")
    L += [
        "",
        "## Joint-space brakes on vision estimates (42 moves of 5 deg)",
        "",
        "| brakes | constraints found | kind | subspace error [deg] | sign |",
        "|---|---|---|---|---|",
    ]
    for name, v in r["joint_brakes"].items():
        L.append(
            f"| {name} | {v['constraints']} | {v['kind']} | {v['error_deg']} | "
            f"{'-' if v['sign_ok'] is None else ('ok' if v['sign_ok'] else 'WRONG')} |"
        )
    L += [
        "",
        "## 3D planes on vision estimates (64 Cartesian moves of 5 cm)",
        "",
        "| plane | true L | mean (sd) error [deg] | signs right |",
        "|---|---|---|---|",
    ]
    for name, v in r["planes_3d"].items():
        L.append(
            f"| {name} | {v['true_L']} | {v['mean_error_deg']} ({v['sd_error_deg']}) | "
            f"{v['signs_ok']}/{len(v['trials'])} |"
        )
    L += [
        "",
        "Published: 2D exact 0 deg (3/10 signs reversed before the sign test); 3D planes "
        "2.45 (1.09) / "
        "4.18 (2.07) deg, 1/10 signs wrong each; joint space ~15 deg, 1 of 3 signs reversed. "
        "Targets: 3D <= 1.0 "
        "deg mean and 10/10 signs; joint space <= 3 deg, signs right, two simultaneous "
        "constraints recovered.",
        "",
    ]
    return "\n".join(L)


# ---------------------------------------------------------------- task adaptation (live graph)
TASK_SCENARIO = config_dir() / "scenarios" / "circle_table.yaml"


def task_adaptation_from_bag(bag: Path, s: dict, from_s: float | None = None) -> dict:
    """The circle-cut-by-a-table run of a bag: when the exploration handed back, the constraint it
    found, and (from the end of the resume on, or from ``from_s`` [s]) the path error to the ideal
    circle with a flat side and how deep the commands reach into the table."""
    from visarm_core.bag import read_bag
    from visarm_core.metrics import flat_side_metrics
    from visarm_core.trajectory import make_trajectory
    from visarm_ros import topics
    from visarm_ros.codecs import decode_explorer_command
    from visarm_ros.convert import parse_constraint

    model = RobotModel(get_robot(s.robot))
    traj = make_trajectory(s, model)
    gt, cmd, explore_t, constraint = {}, {}, [], None
    for m in read_bag(
        bag,
        [
            topics.GT_JOINTS,
            topics.JOINT_COMMANDS,
            topics.EXPLORER_COMMAND,
            topics.EXPLORER_CONSTRAINT,
        ],
    ):
        if m.topic == topics.EXPLORER_CONSTRAINT:
            constraint = parse_constraint(m.msg)
            continue
        t = round(m.msg.header.stamp.sec + m.msg.header.stamp.nanosec * 1e-9, 3)
        if m.topic == topics.GT_JOINTS:
            gt.setdefault(t, np.array(m.msg.position))
        elif m.topic == topics.JOINT_COMMANDS and len(m.msg.position):
            cmd[t] = np.array(m.msg.position)
        elif m.topic == topics.EXPLORER_COMMAND:
            if decode_explorer_command(m.msg, model.spec.joint_names).q is not None:
                explore_t.append(t)
    out = {"explored": bool(explore_t), "constraint": None}
    if constraint is not None:
        space, kind, L, conf = constraint
        n_true = np.asarray(s.environment.surfaces[0].normal, float)
        out["constraint"] = {
            "space": space,
            "kind": kind,
            "L": np.round(L, 4).tolist(),
            "confidence": round(conf, 3),
            "error_deg": round(float(subspace_error_deg(n_true[None, :], L)), 3)
            if L.size
            else None,
        }
    if from_s is None and not explore_t:
        return out
    from visarm_core.arbitration import RESUME_S

    t0 = from_s if from_s is not None else max(explore_t) + RESUME_S
    ts = [t for t in sorted(gt) if t >= t0 and t in cmd]
    surf = s.environment.surfaces[0]
    out["from_s"] = t0
    out.update(
        flat_side_metrics(
            np.array([model.ee_position(gt[t]) for t in ts]),
            np.array([model.ee_position(traj.sample(t)[0]) for t in ts]),
            np.array([model.ee_position(cmd[t]) for t in ts]),
            surf.point,
            surf.normal,
            offset=model.spec.tool.sphere_radius_m if model.spec.tool else 0.0,
        )
    )
    return out


def run_task_bench(quick: bool, json_path: Path | None, md_path: Path | None) -> dict:
    """``visarm bench task``: the circle cut by a table on the live graph, with the online
    adaptation (contact -> exploration -> flat side) and, side by side, without it (the same
    commands pushing on)."""
    import tempfile

    import yaml

    from .contact import run_trial

    s = validate_scenario(yaml.safe_load(TASK_SCENARIO.read_text()), str(TASK_SCENARIO))
    report = {"date": time.strftime("%Y-%m-%d %H:%M"), "scenario": s.name}
    with tempfile.TemporaryDirectory(prefix="visarm_bench_task_") as tmp:
        t0 = time.monotonic()
        m, bag = run_trial(TASK_SCENARIO, None, Path(tmp))
        report["adapted"] = dict(task_adaptation_from_bag(bag, s), contacts=m["contacts"])
        print(f"  adapted: {report['adapted']}  ({time.monotonic() - t0:.0f} s)", flush=True)
        if not quick:
            plain = dict(
                yaml.safe_load(TASK_SCENARIO.read_text()), name="circle_table_no_adaptation"
            )
            plain["exploration"] = dict(plain["exploration"], on_contact=False)
            p = Path(tmp) / "circle_table_no_adaptation.yaml"
            p.write_text(yaml.safe_dump(plain))
            m2, bag2 = run_trial(p, None, Path(tmp))
            # no exploration: judged over the same window as the adapted run
            ta = task_adaptation_from_bag(
                bag2, validate_scenario(plain), report["adapted"].get("from_s", 0.0)
            )
            report["not_adapted"] = dict(ta, contacts=m2["contacts"])
            print(f"  not adapted: {report['not_adapted']}", flush=True)
    a, b = report["adapted"], report.get("not_adapted")
    c = a.get("constraint") or {}
    L = [
        "# visarm bench task (circle cut by a table, live graph, on estimates)",
        "",
        f"Scenario `{s.name}`: the reference dips "
        f"{a.get('reference_depth_max_m', 0) * 1e3:.0f} mm into the table.",
        "",
        "| run | constraint (error) | path RMS to the ideal flat-sided circle [mm] | max "
        "[mm] "
        "| commands into the table, max (RMS) [mm] |",
        "|---|---|---:|---:|---:|",
    ]
    for name, r in (("adapted (ours)", a), ("not adapted", b)):
        if not r or "path_rms_m" not in r:
            continue
        cc = r.get("constraint") or {}
        con = f"{cc.get('kind')} L={cc.get('L')} ({cc.get('error_deg')} deg)" if cc else "none"
        L.append(
            f"| {name} | {con} | {r['path_rms_m'] * 1e3:.1f} | {r['path_max_m'] * 1e3:.1f} | "
            f"{r['command_depth_max_m'] * 1e3:.1f} ({r['command_depth_rms_m'] * 1e3:.1f}) |"
        )
    L += [
        "",
        f"Evaluated from {a.get('from_s', 0):.1f} s (exploration handed back + the gentle "
        "resume) to the end. "
        f"Contacts: {a['contacts']['detected']}/{len(a['contacts']['events_s'])} detected, "
        "latency "
        f"{a['contacts']['latency_ms_median']} ms. Constraint error {c.get('error_deg')} deg.",
    ]
    return write_report(report, "\n".join(L) + "\n", json_path, md_path)
