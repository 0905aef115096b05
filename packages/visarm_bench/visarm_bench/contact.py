"""``visarm bench contact`` — the push and brake protocols on the live node graph.

Every trial is a real ``visarm run`` (all nodes as processes over DDS, in
lockstep) recorded without images; its metrics are the ``contacts`` block of
``visarm run --metrics`` (true events from the sim, detections from the
contact_detector node). Side by side on the *same recorded estimates*, the
detector's combination rules and its motion margin are replayed offline
(:func:`visarm_bringup.replay.contacts_from_bag`) as baselines/ablations:
``residual`` only (the published test), ``sheer`` only, both tests on any
joints (``both``) instead of on the same joint, and no motion term.

* Push protocol (``config/scenarios/push_protocol.yaml``): 65 s holding a
  pose, pushes at 20, 30, 40, 50, 60 s, seeds 1-5.
  Target 25/25, 0 false positives, median latency <= 150 ms.
* Brake protocol (``config/scenarios/brake_q2.yaml``): q1, q2, q3 driven into
  software brakes at -5, 15, 2 deg. Target: all three brakes detected
  (a brake counts when a detection within 0.5 s implicates its joint).
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

import numpy as np

from visarm_bringup.replay import contacts_from_bag
from visarm_core.paths import config_dir

from .report import write_report

PUSH_SEEDS = (1, 2, 3, 4, 5)
#: offline variants on the same estimates: name -> contact_detector overrides
VARIANTS = {
    "residual only": {"combine": "residual"},
    "sheer only": {"combine": "sheer"},
    "both on any joints": {"combine": "both"},
    "no motion margin": {"motion_margin": 0.0},
}


def run_trial(
    scenario: Path,
    seed: int | None,
    out_dir: Path,
    duration: float | None = None,
    params: Path | None = None,
    reuse: bool = False,
) -> tuple[dict, Path]:
    """One live ``visarm run`` recorded without images (``params``: a node parameter file):
    ``(metrics, bag)``; ``reuse``: a trial whose bag and metrics ``out_dir`` holds already is
    not run again (its recorded estimates re-scored by the offline detectors)."""
    from visarm_bringup.launch import record_run

    tag = f"{scenario.stem}_{seed if seed is not None else 'default'}"
    bag, mpath = out_dir / f"{tag}.mcap", out_dir / f"{tag}.json"
    if reuse and bag.is_file() and mpath.is_file():
        return json.loads(mpath.read_text()), bag
    # benches share the machine: a slow run is not a failed one
    record_run(scenario, bag, mpath, seed, duration, params, timeout_s=3600)
    return json.loads(mpath.read_text()), bag


def run_push_placements(
    quick: bool,
    json_path: Path | None,
    md_path: Path | None,
    placements: int = 5,
    seed: int = 7000,
) -> dict:
    """The push protocol from ``placements`` seeded random camera placements on the shell (the
    same placements as ``visarm bench placements``; 2 when ``quick``), the default layout, live
    graph: 5 pushes each."""
    n_place, seed0 = (2 if quick else int(placements)), int(seed)
    import yaml

    from visarm_core.layout import shell_cameras
    from visarm_core.model import RobotModel
    from visarm_core.robots import get_robot
    from visarm_core.scenario import as_dict

    src = config_dir() / "scenarios" / "push_protocol.yaml"
    base = yaml.safe_load(src.read_text())
    spec = get_robot(base["robot"])
    model = RobotModel(spec)
    q_home = np.radians(base.get("home_deg", spec.home_deg))
    t0 = time.monotonic()
    rows = []
    with tempfile.TemporaryDirectory(prefix="visarm_bench_push_") as tmp:
        for i in range(n_place):
            cam = as_dict(shell_cameras(model, q_home, 1, seed0 + i)[0])
            old = base["cameras"][0]
            cam.update(
                {
                    k: old[k]
                    for k in ("pixel_noise_std", "rate_hz", "width", "height", "fov_deg")
                    if k in old
                }
            )
            scen = Path(tmp) / f"push_placement_{i}.yaml"
            scen.write_text(
                yaml.safe_dump({**base, "cameras": [cam], "name": f"push_placement_{i}"})
            )
            m, _ = run_trial(scen, i + 1, Path(tmp))
            c = m["contacts"]
            rows.append(
                {
                    "placement": i,
                    "camera": cam["position"],
                    "seed": i + 1,
                    "live": c,
                    "estimation_rmse_deg": m["estimation"]["joint_rmse_deg"],
                    "frames_with_estimate": m["estimation"]["frames_with_estimate"],
                    "frames": m["estimation"]["frames"],
                }
            )
            print(
                f"push placement {i} {cam['position']}: {c['detected']}/{len(c['events_s'])} "
                "detected, "
                f"{c['false_positives']} false positive(s), median latency "
                f"{c['latency_ms_median']} ms "
                f"({time.monotonic() - t0:.0f} s)",
                flush=True,
            )
    det = sum(r["live"]["detected"] for r in rows)
    ev = sum(len(r["live"]["events_s"]) for r in rows)
    fp = sum(r["live"]["false_positives"] for r in rows)
    lat = [
        r["live"]["latency_ms_median"] for r in rows if r["live"]["latency_ms_median"] is not None
    ]
    report = {
        "date": time.strftime("%Y-%m-%d %H:%M"),
        "rows": rows,
        "summary": {
            "detected": det,
            "events": ev,
            "false_positives": fp,
            "latency_ms_median": round(float(np.median(lat)), 1) if lat else None,
        },
    }
    L = [
        f"# visarm bench push_placements ({report['date']})",
        "",
        "The push protocol (`push_protocol.yaml`, 5 pushes of 65 s) from seeded random camera "
        "placements on the "
        "shell (1.4-2.5 m, the same as `visarm bench placements`), the default layout, live "
        "graph.",
        "",
        "| placement | camera [m] | detected | false positives | median latency [ms] | "
        "estimated frames | "
        "worst joint RMSE [deg] |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        c = r["live"]
        L.append(
            f"| {r['placement']} | {r['camera']} | {c['detected']}/{len(c['events_s'])} | "
            f"{c['false_positives']} | "
            f"{c['latency_ms_median']} | {r['frames_with_estimate']}/{r['frames']} | "
            f"{max(r['estimation_rmse_deg'] or [float('nan')]):.2f} |"
        )
    L += ["", f"Total: {det}/{ev} detected, {fp} false positives (target {ev}/{ev}, 0).", ""]
    return write_report(report, "\n".join(L), json_path, md_path)


def run_contact_bench(quick: bool, json_path: Path | None, md_path: Path | None) -> dict:
    scen = config_dir() / "scenarios"
    seeds = PUSH_SEEDS[:1] if quick else PUSH_SEEDS
    duration = 25.0 if quick else None
    t0 = time.monotonic()
    report = {"date": time.strftime("%Y-%m-%d %H:%M"), "quick": quick, "push": [], "brake": None}
    with tempfile.TemporaryDirectory(prefix="visarm_bench_contact_") as tmp:
        for seed in seeds:
            m, bag = run_trial(scen / "push_protocol.yaml", seed, Path(tmp), duration)
            row = {
                "seed": seed,
                "live": m["contacts"],
                "estimation_rmse_deg": m["estimation"]["joint_rmse_deg"],
                "variants": {name: contacts_from_bag(bag, ov)[0] for name, ov in VARIANTS.items()},
            }
            report["push"].append(row)
            c = row["live"]
            print(
                f"push seed {seed}: {c['detected']}/{len(c['events_s'])} detected, "
                f"{c['false_positives']} false "
                f"positive(s), median latency {c['latency_ms_median']} ms  "
                f"({time.monotonic() - t0:.0f} s)",
                flush=True,
            )
        m, bag = run_trial(scen / "brake_q2.yaml", None, Path(tmp))
        _, series = contacts_from_bag(bag)
        brakes = [e for e in m["events"] if e["kind"] == "brake_blocking"]
        per_joint = []
        for e in brakes:
            hit = next(
                (
                    d
                    for d in series["detections"]
                    if e["t"] - 1e-9 <= d["t"] <= e["t"] + 0.5 and e["joint"] in d["joints"]
                ),
                None,
            )
            per_joint.append(
                {
                    "joint": e["joint"],
                    "t_s": round(e["t"], 3),
                    "detected": hit is not None,
                    "latency_ms": round(1000 * (hit["t"] - e["t"]), 1) if hit else None,
                }
            )
        report["brake"] = {
            "live": m["contacts"],
            "per_joint": per_joint,
            "detections": [
                {k: d[k] for k in ("t", "joints", "extends")} for d in series["detections"]
            ],
            "variants": {name: contacts_from_bag(bag, ov)[0] for name, ov in VARIANTS.items()},
        }
        print(
            f"brake protocol: {sum(p['detected'] for p in per_joint)}/{len(per_joint)} brakes "
            "detected, "
            f"{m['contacts']['false_positives']} false positive(s)  "
            f"({time.monotonic() - t0:.0f} s)",
            flush=True,
        )
    report["summary"] = summarize(report)
    return write_report(report, markdown(report), json_path, md_path)


def _total(cs: list[dict]) -> dict:
    lat = [x for c in cs for x in c["latencies_ms"]]
    return {
        "detected": sum(c["detected"] for c in cs),
        "events": sum(len(c["events_s"]) for c in cs),
        "false_positives": sum(c["false_positives"] for c in cs),
        "latency_ms_median": round(float(np.median(lat)), 1) if lat else None,
    }


def summarize(report: dict) -> dict:
    push = report["push"]
    out = {
        "push": {
            "ours": _total([r["live"] for r in push]),
            **{name: _total([r["variants"][name] for r in push]) for name in VARIANTS},
        }
    }
    b = report["brake"]
    out["brake"] = {
        "detected": sum(p["detected"] for p in b["per_joint"]),
        "brakes": len(b["per_joint"]),
        "false_positives": b["live"]["false_positives"],
    }
    return out


def markdown(report: dict) -> str:
    s = report["summary"]
    L = [
        f"# visarm bench contact ({report['date']}{', quick' if report['quick'] else ''})",
        "",
        "Live node graph (every node a process, DDS, lockstep), estimates from one camera at 2 "
        "px pixel noise. "
        "A detection within 0.5 s after a true event detects it; other new contacts are false "
        "positives. "
        "Variants are the same detector replayed offline on the same recorded estimates.",
        "",
        "## Push protocol (hold, pushes at 20, 30, 40, 50, 60 s)",
        "",
        "| seed | detected | false positives | median latency [ms] | "
        + " | ".join(f"{n} (det / FP)" for n in VARIANTS)
        + " |",
        "|---|---|---|---|" + "---|" * len(VARIANTS),
    ]
    for r in report["push"]:
        c, v = r["live"], r["variants"]
        L.append(
            f"| {r['seed']} | {c['detected']}/{len(c['events_s'])} | {c['false_positives']} "
            "| "
            f"{c['latency_ms_median']} | "
            + " | ".join(f"{v[n]['detected']} / {v[n]['false_positives']}" for n in VARIANTS)
            + " |"
        )
    L += [
        "",
        "| detector | detected | false positives | median latency [ms] |",
        "|---|---|---|---|",
    ]
    for name, t in s["push"].items():
        L.append(
            f"| {name} | {t['detected']}/{t['events']} | {t['false_positives']} | "
            f"{t['latency_ms_median']} |"
        )
    b = report["brake"]
    L += [
        "",
        "## Brake protocol (q1, q2, q3 into brakes at -5, 15, 2 deg)",
        "",
        "| joint | brake blocks at [s] | detected | latency [ms] |",
        "|---|---|---|---|",
    ]
    for p in b["per_joint"]:
        L.append(
            f"| q{p['joint']} | {p['t_s']} | {'yes' if p['detected'] else 'no'} | "
            f"{p['latency_ms']} |"
        )
    L += [
        "",
        "False positives (new contacts not matching a brake): "
        f"{b['live']['false_positives']}; "
        "detections: "
        + ", ".join(
            f"{d['t']:.2f} s q{d['joints']}{' (extends)' if d['extends'] else ''}"
            for d in b["detections"]
        ),
        "",
        "Targets: push 25/25, 0 false positives, median latency <= 150 ms; brakes: all three "
        "detected.",
        "",
    ]
    return "\n".join(L)
