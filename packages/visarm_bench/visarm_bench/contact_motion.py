"""``visarm bench contact_motion`` — the contact detector over a library of seeded random motions.

The bench's cell (the robot at home, one camera at 2 px pixel noise) is calibrated once as a
user would (``visarm contact calibrate``: a contact-free random motion, the thresholds file
learnt from it); every trial is then a live ``visarm run`` (all nodes as processes, lockstep)
with that file, recorded without images. Its motions are drawn by
:func:`visarm_core.motions.random_waypoints` (all joints, mixed speeds up to 60 % of the velocity
limits, starts, stops, reversals; other seeds than the calibration's) after a rest at home. Side
by side on the same recorded estimates, offline: the published detector (the residual test
alone, thresholds from the rest window), ours muting every joint while a joint's view changes
(``reacquire_joints: all``), ours without the thresholds file, and ours without the sign and
confirmation tests.

* ``free``: contact-free motions; false positives per minute of motion.
* ``brakes``: a unilateral brake on each joint q1..qN in turn, at a seeded random angle the
  motion passes while that joint moves; detected within 300 ms of the brake blocking, and on the
  right joint (the detection's first joint).
* ``explore``: the same brakes with the exploration on: how long it holds the arm, and the
  constraint it publishes against the brake (``visarm run --metrics``'s ``constraints``).
* ``pushes``: home held, pushes of graded force sideways and down on every link; the smallest
  force detected per link (a sensitivity table) beside the true deflection it caused.
* ``push_protocol``: ``push_protocol.yaml`` with seeds 1-5 (25 pushes), with the thresholds file.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from visarm_bringup.replay import contacts_from_bag
from visarm_core.contact import MotionThresholds
from visarm_core.motions import REST_S, random_motion_scenario
from visarm_core.robots import get_robot

from .contact import run_trial
from .report import write_report

HOME_HOLD_S = 0.5
CAMERA = {"name": "cam0", "position": [1.0, 1.5, 1.1], "look_at": [0.25, 0.0, 0.6]}
BRAKE_WINDOW_S = 0.3
#: offline detectors on the same estimates: name -> contact_detector overrides
UNCALIBRATED = {"thresholds_file": ""}
DETECTORS = {
    "ours (replayed)": {},
    "ours, re-acquiring mutes every joint": {"reacquire_joints": "all"},
    "ours, no thresholds file": UNCALIBRATED,
    "ours before (no sign, no confirm, no jump gate)": {
        **UNCALIBRATED,
        "opposed": False,
        "confirm": 1,
        "jump_speed": 0.0,
    },
    "published (residual, rest thresholds)": {
        **UNCALIBRATED,
        "combine": "residual",
        "motion_margin": 0.0,
        "confirm": 1,
        "jump_speed": 0.0,
    },
}
PUSH_FORCES_N = (100.0, 200.0, 400.0, 800.0, 1600.0)
PUSH_DIRECTIONS = {"sideways": (0.0, 1.0, 0.0), "down": (0.0, 0.0, -1.0)}
PUSH_EVERY_S = 2.5


def motion_scenario(robot: str, seed: int, duration_s: float, name: str) -> dict:
    """A contact-free scenario of the bench's cell: home, a rest, then a random motion."""
    cell = {
        "name": name,
        "description": f"random motion, seed {seed}",
        "robot": robot,
        "home_hold_s": HOME_HOLD_S,
        "cameras": [dict(CAMERA, rate_hz=30, pixel_noise_std=2.0)],
    }
    return random_motion_scenario(cell, seed, duration_s)


def brake_for(s: dict, joint: int, rng: np.random.Generator) -> dict | None:
    """A unilateral brake on ``joint`` (1-based) at an angle the motion passes while that joint
    moves at least a third of its fastest, after the rest; None if it never does."""
    t = np.asarray(s["trajectory"]["times_s"])
    q = np.asarray(s["trajectory"]["joints_deg"])[:, joint - 1]
    moves = [i for i in range(1, len(t) - 1) if t[i] >= REST_S and abs(q[i + 1] - q[i]) > 10.0]
    if not moves:
        return None
    i = int(rng.choice(moves))
    frac = float(rng.uniform(0.3, 0.7))  # mid-segment: the joint is at speed there
    b = 3 * frac**2 - 2 * frac**3
    angle = q[i] + b * (q[i + 1] - q[i])
    side = "upper" if q[i + 1] > q[i] else "lower"
    # engaged as that segment starts (the joint is on its free side then)
    return {
        "joint": joint,
        "angle_deg": round(float(angle), 3),
        "kind": "unilateral",
        "side": side,
        "from_s": round(HOME_HOLD_S + float(t[i]), 3),
    }


def cell(robot: str, name: str) -> dict:
    """The bench's cell: the robot at its home, one camera at 2 px pixel noise."""
    return {
        "name": name,
        "robot": robot,
        "duration_s": 10.0,
        "home_hold_s": HOME_HOLD_S,
        "cameras": [dict(CAMERA, rate_hz=30, pixel_noise_std=2.0)],
    }


def push_scenario(robot: str, link: str, name: str) -> dict:
    """Home held; pushes of every :data:`PUSH_FORCES_N` force in every direction on ``link``,
    :data:`PUSH_EVERY_S` apart, after the rest window."""
    pushes, t = [], HOME_HOLD_S + REST_S + 1.0
    for f in PUSH_FORCES_N:
        for d in PUSH_DIRECTIONS.values():
            pushes.append(
                {"time_s": t, "link": link, "force_n": [f * x for x in d], "duration_s": 0.3}
            )
            t += PUSH_EVERY_S
    return {
        **cell(robot, name),
        "duration_s": t + 0.5,
        "environment": {"pushes": pushes},
    }


def _params_with(thresholds: Path, out: Path) -> Path:
    """The default node parameters with the contact detector's ``thresholds_file``."""
    from visarm_bringup.params import load_params, write_params

    prm = load_params(None)
    prm.setdefault("contact_detector", {})["thresholds_file"] = str(thresholds)
    write_params(prm, out)
    return out


def _brake_scenario(robot: str, joint: int, seed: int, rng, name: str) -> dict:
    """8 s of random motion with a brake on ``joint`` that the motion reaches (the first of up to
    20 seeded motions whose ``joint`` moves far enough)."""
    for extra in range(20):
        s = motion_scenario(robot, seed + 100 * extra, 8.0, name)
        brake = brake_for(s, joint, rng)
        if brake:
            s["environment"] = {"brakes": [brake]}
            return s
    raise RuntimeError(f"no motion of 20 moves q{joint} far enough for a brake")


def _explore_row(joint: int, s: dict, metrics: dict, bag: Path) -> dict:
    """One brake-and-explore trial: how long the exploration held the arm, the constraint it
    published against the brake (the run's metrics), and whether the task resumed."""
    from visarm_core.bag import read_bag
    from visarm_ros import topics
    from visarm_ros.codecs import decode_explorer_command
    from visarm_ros.convert import from_time

    names = get_robot(s["robot"]).joint_names
    t = [
        from_time(m.msg.header.stamp)
        for m in read_bag(bag, [topics.EXPLORER_COMMAND])
        if decode_explorer_command(m.msg, names).q is not None
    ]
    spans = []  # the explorations: runs of exploratory commands, split where they pause
    for x in t:
        if spans and x - spans[-1][1] <= 0.5:
            spans[-1][1] = x
        else:
            spans.append([x, x])
    c = next((x for x in metrics["constraints"] if x["space"] == "joint"), None)
    blocks = [e["t"] for e in metrics["events"] if e["kind"] == "brake_blocking"]
    return {
        "joint": joint,
        "seed": s["seed"],
        "brake": s["environment"]["brakes"][0],
        "t_block_s": round(blocks[0], 3) if blocks else None,
        "explored_from_s": round(spans[0][0], 3) if spans else None,
        "exploration_s": round(spans[0][1] - spans[0][0], 2) if spans else None,
        "explorations": len(spans),
        "constraint": c,
        "error_deg": c["subspace_error_deg"] if c else None,
        "sign_ok": c["sign_ok"] if c else None,
    }


def _fp_per_min(trials: list[dict], key: str) -> float:
    minutes = sum(r["motion_s"] for r in trials) / 60.0
    return round(sum(r[key]["false_positives"] for r in trials) / minutes, 3)


def _offline(bag: Path) -> dict:
    return {name: contacts_from_bag(bag, ov) for name, ov in DETECTORS.items()}


def _brake_score(metrics: dict, series: dict, joint: int) -> dict:
    blocks = [e for e in metrics["events"] if e["kind"] == "brake_blocking"]
    if not blocks:
        return {"blocked": False}
    t_b = blocks[0]["t"]
    starts = [d for d in series["detections"] if not d.get("extends")]
    hit = next((d for d in starts if t_b - 1e-9 <= d["t"] <= t_b + BRAKE_WINDOW_S), None)
    return {
        "blocked": True,
        "t_block_s": round(t_b, 3),
        "detected": hit is not None,
        "latency_ms": round(1000 * (hit["t"] - t_b), 1) if hit else None,
        "first_joint": hit["first"] if hit else None,
        "right_joint": bool(hit and hit["first"] == joint),
        "false_before": sum(d["t"] < t_b - 1e-9 for d in starts),
    }


def _deflections(bag: Path, pushes: list[dict]) -> list[float]:
    """Per push, the largest true joint deflection from its pose at the push's start [deg]
    (ground truth, for the table only)."""
    from visarm_core.bag import read_bag
    from visarm_ros import topics
    from visarm_ros.convert import from_time

    gt = [
        (from_time(m.msg.header.stamp), np.array(m.msg.position))
        for m in read_bag(bag, [topics.GT_JOINTS])
    ]
    t = np.array([x[0] for x in gt])
    q = np.array([x[1] for x in gt])
    out = []
    for p in pushes:
        i0 = int(np.searchsorted(t, p["time_s"]))
        w = (t >= p["time_s"]) & (t <= p["time_s"] + p["duration_s"] + 0.5)
        out.append(round(float(np.degrees(np.abs(q[w] - q[i0]).max())), 3) if w.any() else 0.0)
    return out


def _push_rows(s: dict, metrics: dict, bag: Path, off: dict) -> list[dict]:
    pushes = s["environment"]["pushes"]
    defl = _deflections(bag, pushes)
    rows = []
    for p, d in zip(pushes, defl):
        f = np.asarray(p["force_n"])
        row = {
            "force_n": round(float(np.linalg.norm(f)), 1),
            "direction": next(
                k for k, v in PUSH_DIRECTIONS.items() if np.allclose(f / np.linalg.norm(f), v)
            ),
            "deflection_deg": d,
        }
        for name, (_, series) in off.items():
            starts = [x["t"] for x in series["detections"] if not x.get("extends")]
            row[name] = any(p["time_s"] - 1e-9 <= t <= p["time_s"] + 0.5 for t in starts)
        rows.append(row)
    return rows


def run_contact_motion_bench(
    quick: bool,
    json_path: Path | None,
    md_path: Path | None,
    robot: str = "iiwa",
    calibration_s: float = 60.0,
    calibration_seed: int = 1,
    free_trials: int = 20,
    free_s: float = 30.0,
    brake_trials: int = 2,
    explore_trials: int | None = None,
    push_protocol_seeds: list[int] | None = None,
    seed: int = 9200,
    sections: list[str] | None = None,
    bags: str | None = None,
    thresholds: str | None = None,
    reuse: bool = False,
) -> dict:
    """The cell's calibration, then the sections (default all): ``free``, ``brakes``,
    ``explore`` (a brake, then the joint-space exploration), ``pushes`` (graded, every link),
    ``push_protocol``; ``bags``: a folder to keep the trials' bags and scenarios in (default:
    a temporary one); ``explore_trials``: per joint in ``explore`` (default ``brake_trials``);
    ``thresholds``: the cell's thresholds file from an earlier calibration
    (its calibration run is then skipped); ``reuse``: trials already in ``bags`` are not run
    again, only re-scored (the offline detectors on their recorded estimates)."""
    from visarm_bringup.replay import motion_thresholds_from_bags
    from visarm_bringup.verb.contact import calibration_run, describe
    from visarm_core.paths import config_dir

    sections = sections or ["free", "brakes", "explore", "pushes", "push_protocol"]
    seeds = list(push_protocol_seeds or [1, 2, 3, 4, 5])
    if quick:
        calibration_s, free_trials, free_s, brake_trials, seeds = 20.0, 1, 10.0, 1, [1]
    spec = get_robot(robot)
    t0 = time.monotonic()

    def say(text: str) -> None:
        print(f"{text} ({time.monotonic() - t0:.0f} s)", flush=True)

    def save() -> None:  # the results so far, after each section
        write_report(report, markdown(report), json_path, md_path, echo=False)

    def live(s: dict) -> tuple[dict, Path]:
        """One live run of scenario ``s`` with the cell's thresholds: (metrics, bag)."""
        path = tmp / f"{s['name']}.yaml"
        path.write_text(yaml.safe_dump(s))
        return run_trial(path, None, tmp, params=params, reuse=reuse)

    def brake_trials_of(offset: int, name: str, trials: int):
        """Per joint and trial, a random motion with a brake on that joint."""
        rng = np.random.default_rng(seed + offset)
        for j in range(1, spec.n + 1):
            for k in range(trials):
                sd = seed + 2 * offset + 10 * j + k
                yield j, k, _brake_scenario(robot, j, sd, rng, f"{name}_q{j}_{sd}")

    report = {"date": time.strftime("%Y-%m-%d %H:%M"), "quick": quick, "robot": robot}
    with tempfile.TemporaryDirectory(prefix="visarm_bench_contact_motion_") as tmp:
        tmp = Path(bags or tmp)
        tmp.mkdir(parents=True, exist_ok=True)
        cell_path = tmp / "cell.yaml"
        cell_path.write_text(yaml.safe_dump(cell(robot, "contact_cell")))
        th_path = tmp / "cell_thresholds.yaml"
        if thresholds:
            mt = MotionThresholds.load(thresholds, spec.joint_names)
            report["calibration"] = {"file": str(thresholds), **(mt.meta or {})}
            say(f"the cell's thresholds from {thresholds}")
        else:
            cal_bag = calibration_run(cell_path, tmp, calibration_s, calibration_seed, quiet=True)
            mt = motion_thresholds_from_bags([cal_bag])
            report["calibration"] = {"motion_s": calibration_s, "seed": calibration_seed}
            say(f"calibrated: {calibration_s:g} s of motion (seed {calibration_seed})")
        print(describe(mt), flush=True)
        mt.save(th_path)
        report["calibration"]["thresholds"] = mt.as_dict()
        params = _params_with(th_path, tmp / "params.yaml")
        if "free" in sections:
            rows = []
            for i in range(free_trials):
                m, bag = live(motion_scenario(robot, seed + i, free_s, f"free_{seed + i}"))
                off = _offline(bag)
                row = {"seed": seed + i, "motion_s": free_s, "live": m["contacts"]}
                row.update({k: v[0] for k, v in off.items()})
                row["detections"] = [
                    {k: d[k] for k in ("t", "joints", "extends")}
                    for d in off["ours (replayed)"][1]["detections"]
                ]
                rows.append(row)
                say(
                    f"free motion {i + 1}/{free_trials} (seed {seed + i}): live "
                    f"{m['contacts']['false_positives']} false positives"
                )
            report["free"] = {
                "trials": rows,
                "minutes": round(sum(r["motion_s"] for r in rows) / 60, 2),
                "fp_per_min": {k: _fp_per_min(rows, k) for k in ("live", *DETECTORS)},
                "fp": {
                    k: sum(r[k]["false_positives"] for r in rows) for k in ("live", *DETECTORS)
                },
            }
            save()
        if "brakes" in sections:
            rows = []
            for j, k, s in brake_trials_of(500, "brake", brake_trials):
                m, bag = live(s)
                row = {"joint": j, "seed": s["seed"], "brake": s["environment"]["brakes"][0]}
                row["live"] = m["contacts"]
                for name, (_, series) in _offline(bag).items():
                    row[name] = _brake_score(m, series, j)
                rows.append(row)
                o = row["ours (replayed)"]
                say(
                    f"brake q{j} trial {k + 1}: detected {o.get('detected')} "
                    f"({o.get('latency_ms')} ms, first q{o.get('first_joint')})"
                )
            report["brakes"] = {"trials": rows}
            save()
        if "explore" in sections:
            rows = []
            for j, k, s in brake_trials_of(1000, "explore", explore_trials or brake_trials):
                s["exploration"] = {"on_contact": True, "space": "joint"}
                s["duration_s"] += 8.0  # time to explore after a brake late in the motion
                m, bag = live(s)
                rows.append(e := _explore_row(j, s, m, bag))
                say(
                    f"explore q{j} trial {k + 1}: {e['exploration_s']} s, "
                    f"error {e['error_deg']} deg, sign {e['sign_ok']}"
                )
            report["explore"] = {"trials": rows}
            save()
        if "pushes" in sections:
            rows = []
            for link in spec.link_names:
                s = push_scenario(robot, link, f"push_{link}")
                m, bag = live(s)
                rows.append({"link": link, "pushes": _push_rows(s, m, bag, _offline(bag))})
                found = sum(p["ours (replayed)"] for p in rows[-1]["pushes"])
                say(f"graded pushes on {link}: {found}/{len(s['environment']['pushes'])} detected")
            report["pushes"] = {"links": rows}
            save()
        if "push_protocol" in sections:
            rows = []
            src = config_dir() / "scenarios" / "push_protocol.yaml"
            for sd in seeds:
                m, bag = run_trial(
                    src, sd, tmp, 25.0 if quick else None, params=params, reuse=reuse
                )
                row = {"seed": sd, "live": m["contacts"]}
                row.update({k: v[0] for k, v in _offline(bag).items()})
                rows.append(row)
                c = m["contacts"]
                say(
                    f"push protocol seed {sd}: {c['detected']}/{len(c['events_s'])} detected, "
                    f"{c['false_positives']} false positives"
                )
            report["push_protocol"] = {"trials": rows}
    return write_report(report, markdown(report), json_path, md_path)


def _smallest(pushes: list[dict], name: str, direction: str) -> str:
    hit = [p["force_n"] for p in pushes if p["direction"] == direction and p[name]]
    return f"{min(hit):g}" if hit else "-"


def summarize(r: dict) -> dict:
    """The issue's figures: free-motion false positives, brakes detected within 300 ms and on the
    right joint, push protocol totals."""
    out = {}
    if "free" in r:
        out["free"] = {"minutes": r["free"]["minutes"], **r["free"]["fp"]}
    if "brakes" in r:
        rows = r["brakes"]["trials"]
        out["brakes"] = {}
        for name in DETECTORS:
            b = [x[name] for x in rows if x[name]["blocked"]]
            out["brakes"][name] = {
                "blocked": len(b),
                "trials": len(rows),
                "detected_300ms": sum(x["detected"] for x in b),
                "right_joint": sum(x["right_joint"] for x in b),
                "false_before": sum(x["false_before"] for x in b),
            }
    if "explore" in r:
        rows = r["explore"]["trials"]
        ok = [x for x in rows if x["error_deg"] is not None]
        out["explore"] = {
            "trials": len(rows),
            "explored": sum(x["exploration_s"] is not None for x in rows),
            "within_8s": sum(
                x["exploration_s"] is not None and x["exploration_s"] <= 8 for x in rows
            ),
            "within_3deg_sign_ok": sum(x["error_deg"] <= 3 and bool(x["sign_ok"]) for x in ok),
            "max_exploration_s": max((x["exploration_s"] or 0) for x in rows) if rows else None,
            "max_error_deg": max((x["error_deg"] for x in ok), default=None),
        }
    if "push_protocol" in r:
        rows = r["push_protocol"]["trials"]
        out["push_protocol"] = {
            name: {
                "detected": sum(x[name]["detected"] for x in rows),
                "events": sum(len(x[name]["events_s"]) for x in rows),
                "false_positives": sum(x[name]["false_positives"] for x in rows),
                "latency_ms_median": (
                    round(float(np.median(lat)), 1)
                    if (lat := [v for x in rows for v in x[name]["latencies_ms"]])
                    else None
                ),
            }
            for name in ("live", *DETECTORS)
        }
    return out


def markdown(r: dict) -> str:
    from visarm_bringup.verb.contact import describe
    from visarm_core.contact import MotionThresholds

    r["summary"] = s = summarize(r)
    c = r["calibration"]
    L = [
        f"# visarm bench contact_motion ({r['date']}{', quick' if r['quick'] else ''})",
        "",
        f"Robot {r['robot']}, one camera at 2 px pixel noise, live node graph (every trial a "
        "`visarm run`, lockstep); offline detectors replayed on the same recorded estimates. "
        + (
            f"The cell's thresholds file of an earlier calibration (`{Path(c['file']).name}`, "
            f"from {', '.join(c.get('bags', []))}); every live run uses it."
            if "file" in c
            else f"The cell calibrated once (`visarm contact calibrate`): {c['motion_s']:g} s of "
            f"random motion, seed {c['seed']}; every live run uses that thresholds file."
        ),
        "",
        "```",
        describe(MotionThresholds.from_dict(c["thresholds"])),
        "```",
        "",
    ]
    if "free" in s:
        f = s["free"]
        L += [
            f"## Free motion: {len(r['free']['trials'])} seeded random contact-free motions, "
            f"{f['minutes']} min",
            "",
            "| detector | false positives | per minute |",
            "|---|---|---|",
        ]
        L += [f"| {k} | {r['free']['fp'][k]} | {v} |" for k, v in r["free"]["fp_per_min"].items()]
        L.append("")
    if "brakes" in s:
        L += [
            "## Brakes on every joint during random motion",
            "",
            "| detector | blocked | detected <= 300 ms | right joint | false before the brake |",
            "|---|---|---|---|---|",
        ]
        for name, b in s["brakes"].items():
            L.append(
                f"| {name} | {b['blocked']}/{b['trials']} | {b['detected_300ms']} | "
                f"{b['right_joint']} | {b['false_before']} |"
            )
        L += [
            "",
            "| joint | angle [deg] | ours: latency [ms] | first joint |",
            "|---|---|---|---|",
        ]
        for x in r["brakes"]["trials"]:
            o = x["ours (replayed)"]
            L.append(
                f"| q{x['joint']} | {x['brake']['angle_deg']} | {o.get('latency_ms')} | "
                f"q{o.get('first_joint')} |"
            )
        L.append("")
    if "explore" in s:
        e = s["explore"]
        L += [
            "## Brake, then joint-space exploration (on_contact, our detector live)",
            "",
            f"{e['explored']}/{e['trials']} explored; {e['within_8s']} within 8 s (longest "
            f"{e['max_exploration_s']} s); {e['within_3deg_sign_ok']} constraints within 3 deg "
            f"with the right sign (largest error {e['max_error_deg']} deg).",
            "",
            "| joint | brake at [deg] | exploration [s] | constraint error [deg] | sign |",
            "|---|---|---|---|---|",
        ]
        for x in r["explore"]["trials"]:
            L.append(
                f"| q{x['joint']} | {x['brake']['angle_deg']} | {x['exploration_s']} | "
                f"{x['error_deg']} | {x['sign_ok']} |"
            )
        L.append("")
    if "pushes" in r:
        names = ("ours (replayed)", "published (residual, rest thresholds)")
        L += [
            "## Graded pushes on every link (home held; 0.3 s pushes of "
            + ", ".join(f"{x:g}" for x in PUSH_FORCES_N)
            + " N): the smallest force detected [N]",
            "",
            "| link | "
            + " | ".join(f"{n}: {d}" for n in ("ours", "published") for d in PUSH_DIRECTIONS)
            + " | largest deflection [deg] |",
            "|---|" + "---|" * (2 * len(PUSH_DIRECTIONS) + 1),
        ]
        for x in r["pushes"]["links"]:
            P = x["pushes"]
            L.append(
                f"| {x['link']} | "
                + " | ".join(_smallest(P, n, d) for n in names for d in PUSH_DIRECTIONS)
                + f" | {max(p['deflection_deg'] for p in P):.2f} |"
            )
        L += ["", "(-: none detected; a push the servos absorb does not move the arm.)", ""]
    if "push_protocol" in s:
        L += [
            "## Push protocol (`push_protocol.yaml`, 5 pushes per seed)",
            "",
            "| detector | detected | false positives | median latency [ms] |",
            "|---|---|---|---|",
        ]
        for name, t in s["push_protocol"].items():
            L.append(
                f"| {name} | {t['detected']}/{t['events']} | {t['false_positives']} | "
                f"{t['latency_ms_median']} |"
            )
        L.append("")
    return "\n".join(L)
