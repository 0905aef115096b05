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
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from visarm_core.paths import config_dir

from .bench import write_report
from .replay import contacts_from_bag

PUSH_SEEDS = (1, 2, 3, 4, 5)
#: offline variants on the same estimates: name -> contact_detector overrides
VARIANTS = {"residual only": {"combine": "residual"}, "sheer only": {"combine": "sheer"},
            "both on any joints": {"combine": "both"}, "no motion margin": {"motion_margin": 0.0}}


def run_trial(scenario: Path, seed: int | None, out_dir: Path, duration: float | None = None) -> tuple[dict, Path]:
    """One live ``visarm run`` recorded without images: ``(metrics, bag)``."""
    tag = f"{scenario.stem}_{seed if seed is not None else 'default'}"
    bag, mpath = out_dir / f"{tag}.mcap", out_dir / f"{tag}.json"
    cmd = [sys.executable, "-m", "visarm_bringup", "run", str(scenario), "--record", str(bag), "--no-images",
           "--metrics", str(mpath), "--quiet"]
    if seed is not None:
        cmd += ["--seed", str(seed)]
    if duration is not None:
        cmd += ["--duration", str(duration)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{tag}: visarm run failed (exit {r.returncode}):\n{r.stdout[-2000:]}{r.stderr[-2000:]}")
    return json.loads(mpath.read_text()), bag


def run_contact_bench(quick: bool, json_path: Path | None, md_path: Path | None) -> dict:
    scen = config_dir() / "scenarios"
    seeds = PUSH_SEEDS[:1] if quick else PUSH_SEEDS
    duration = 25.0 if quick else None
    t0 = time.monotonic()
    report = {"date": time.strftime("%Y-%m-%d %H:%M"), "quick": quick, "push": [], "brake": None}
    with tempfile.TemporaryDirectory(prefix="visarm_bench_contact_") as tmp:
        for seed in seeds:
            m, bag = run_trial(scen / "push_protocol.yaml", seed, Path(tmp), duration)
            row = {"seed": seed, "live": m["contacts"], "estimation_rmse_deg": m["estimation"]["joint_rmse_deg"],
                   "variants": {name: contacts_from_bag(bag, ov)[0] for name, ov in VARIANTS.items()}}
            report["push"].append(row)
            c = row["live"]
            print(f"push seed {seed}: {c['detected']}/{len(c['events_s'])} detected, {c['false_positives']} false "
                  f"positive(s), median latency {c['latency_ms_median']} ms  ({time.monotonic() - t0:.0f} s)",
                  flush=True)
        m, bag = run_trial(scen / "brake_q2.yaml", None, Path(tmp))
        _, series = contacts_from_bag(bag)
        brakes = [e for e in m["events"] if e["kind"] == "brake_blocking"]
        per_joint = []
        for e in brakes:
            hit = next((d for d in series["detections"] if e["t"] - 1e-9 <= d["t"] <= e["t"] + 0.5
                        and e["joint"] in d["joints"]), None)
            per_joint.append({"joint": e["joint"], "t_s": round(e["t"], 3), "detected": hit is not None,
                              "latency_ms": round(1000 * (hit["t"] - e["t"]), 1) if hit else None})
        report["brake"] = {"live": m["contacts"], "per_joint": per_joint,
                           "detections": [{k: d[k] for k in ("t", "joints", "extends")} for d in series["detections"]],
                           "variants": {name: contacts_from_bag(bag, ov)[0] for name, ov in VARIANTS.items()}}
        print(f"brake protocol: {sum(p['detected'] for p in per_joint)}/{len(per_joint)} brakes detected, "
              f"{m['contacts']['false_positives']} false positive(s)  ({time.monotonic() - t0:.0f} s)", flush=True)
    report["summary"] = summarize(report)
    return write_report(report, markdown(report), json_path, md_path)


def _total(cs: list[dict]) -> dict:
    lat = [x for c in cs for x in c["latencies_ms"]]
    return {"detected": sum(c["detected"] for c in cs), "events": sum(len(c["events_s"]) for c in cs),
            "false_positives": sum(c["false_positives"] for c in cs),
            "latency_ms_median": round(float(np.median(lat)), 1) if lat else None}


def summarize(report: dict) -> dict:
    push = report["push"]
    out = {"push": {"ours": _total([r["live"] for r in push]),
                    **{name: _total([r["variants"][name] for r in push]) for name in VARIANTS}}}
    b = report["brake"]
    out["brake"] = {"detected": sum(p["detected"] for p in b["per_joint"]), "brakes": len(b["per_joint"]),
                    "false_positives": b["live"]["false_positives"]}
    return out


def markdown(report: dict) -> str:
    s = report["summary"]
    L = [f"# visarm bench contact ({report['date']}{', quick' if report['quick'] else ''})", "",
         "Live node graph (every node a process, DDS, lockstep), estimates from one camera at 2 px pixel noise. "
         "A detection within 0.5 s after a true event detects it; other new contacts are false positives. "
         "Variants are the same detector replayed offline on the same recorded estimates.", "",
         "## Push protocol (hold, pushes at 20, 30, 40, 50, 60 s)", "",
         "| seed | detected | false positives | median latency [ms] | " + " | ".join(f"{n} (det / FP)" for n in VARIANTS)
         + " |", "|---|---|---|---|" + "---|" * len(VARIANTS)]
    for r in report["push"]:
        c, v = r["live"], r["variants"]
        L.append(f"| {r['seed']} | {c['detected']}/{len(c['events_s'])} | {c['false_positives']} | "
                 f"{c['latency_ms_median']} | " + " | ".join(
                     f"{v[n]['detected']} / {v[n]['false_positives']}" for n in VARIANTS) + " |")
    L += ["", "| detector | detected | false positives | median latency [ms] |", "|---|---|---|---|"]
    for name, t in s["push"].items():
        L.append(f"| {name} | {t['detected']}/{t['events']} | {t['false_positives']} | {t['latency_ms_median']} |")
    b = report["brake"]
    L += ["", "## Brake protocol (q1, q2, q3 into brakes at -5, 15, 2 deg)", "",
          "| joint | brake blocks at [s] | detected | latency [ms] |", "|---|---|---|---|"]
    for p in b["per_joint"]:
        L.append(f"| q{p['joint']} | {p['t_s']} | {'yes' if p['detected'] else 'no'} | {p['latency_ms']} |")
    L += ["", f"False positives (new contacts not matching a brake): {b['live']['false_positives']}; "
          "detections: " + ", ".join(f"{d['t']:.2f} s q{d['joints']}{' (extends)' if d['extends'] else ''}"
                                     for d in b["detections"]), "",
          "Targets: push 25/25, 0 false positives, median latency <= 150 ms; brakes: all three detected.", ""]
    return "\n".join(L)
