"""``visarm contact calibrate`` — the cell's motion thresholds for the contact detector, once.

visarm contact calibrate SCENARIO --out cell_thresholds.yaml [--duration 60] [--seed 1]
visarm contact calibrate --bags RUN1.mcap [RUN2.mcap ...] --out cell_thresholds.yaml

The first form runs the scenario's cell (its robot, home, cameras, markers; ``--params`` for the
nodes) through a contact-free calibration motion: home, a rest (the detector's rest window), then
a seeded random motion of every joint at mixed speeds up to ``--speed`` of the velocity limits
(back home and at rest every 6 moves: starts from rest are a regime of their own), and fits how
far the contact residual and the sheer difference stray above their rest thresholds with the
distance from the rest pose, speed and acceleration
(:func:`visarm_core.contact.learn_motion_thresholds`).
The second fits the same from runs already recorded (``visarm run --record``; contact-free, with
a rest at home first). Point the contact detector's ``thresholds_file`` at the result.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from ..errors import UsageError
from ..launch import record_run


def add_parser(sub) -> None:
    c = sub.add_parser("contact", help="contact detection: calibrate the cell's thresholds")
    csub = c.add_subparsers(dest="contact_cmd", required=True)
    p = csub.add_parser(
        "calibrate",
        help="learn the detector's motion thresholds from a contact-free calibration motion",
    )
    p.add_argument("scenario", nargs="?", help="the cell's scenario (robot, cameras, markers)")
    p.add_argument("--bags", nargs="+", metavar="BAG", help="fit from recorded contact-free runs")
    p.add_argument("--out", required=True, metavar="FILE.yaml", help="thresholds file to write")
    p.add_argument("--duration", type=float, default=60.0, help="motion length [s] (default 60)")
    p.add_argument("--seed", type=int, default=1, help="the random motion's seed (default 1)")
    p.add_argument(
        "--speed",
        type=float,
        default=0.6,
        help="fastest moves, fraction of the velocity limits (default 0.6)",
    )
    p.add_argument("--safety", type=float, default=1.5, help="margin over the fit (default 1.5)")
    p.add_argument("--params", metavar="FILE", help="node parameter file for the run")
    p.add_argument(
        "--keep", metavar="DIR", help="keep the calibration run's bag and scenario here"
    )
    p.set_defaults(func=main)


def calibration_run(
    scenario: Path,
    out_dir: Path,
    duration_s: float,
    seed: int,
    speed: float = 0.6,
    params: Path | None = None,
    quiet: bool = False,
) -> Path:
    """Run the calibration motion of ``scenario``'s cell live (``visarm run``, recorded without
    images); the bag's path."""
    from visarm_core.motions import RandomMotion, random_motion_scenario
    from visarm_core.scenario import ScenarioError, as_dict, load_scenario

    try:  # resolved: the layout and calibration files' paths absolute, every default filled in
        d = as_dict(load_scenario(scenario))
    except ScenarioError as e:
        raise UsageError(str(e)) from None
    # back home and at rest every 6 moves: the motion starts from rest again, several times
    calib = random_motion_scenario(
        d, seed, duration_s, RandomMotion(speed_frac=speed, home_every=6)
    )
    calib["name"] = f"{d.get('name', Path(scenario).stem)}_contact_calibration"
    path = out_dir / f"{calib['name']}.yaml"
    path.write_text(yaml.safe_dump(calib, sort_keys=False))
    bag = out_dir / f"{calib['name']}.mcap"
    if not quiet:
        print(
            f"calibration motion: {duration_s:g} s of random motion (seed {seed}) after a rest "
            f"at home, {calib['duration_s']:g} s simulated; keep the cell clear",
            flush=True,
        )
    t0 = time.monotonic()
    try:
        record_run(path, bag, params=params)
    except RuntimeError as e:
        raise UsageError(f"the calibration run failed: {e}") from None
    if not quiet:
        print(f"calibration run done in {time.monotonic() - t0:.0f} s", flush=True)
    return bag


def describe(mt) -> str:
    """One line per joint: how far the residual [rad/s] and sheer [deg] thresholds rise 0.5 rad
    from the rest pose holding still, and moving there at 1 rad/s (that joint alone)."""
    from visarm_core.contact import motion_features

    n = len(mt.residual)
    lines = [
        "joint: rise 0.5 rad from rest, still / moving at 1 rad/s: residual [rad/s]  sheer [deg]"
    ]
    for j in range(n):
        v = np.zeros(n)
        still = motion_features(v, v, 0.5)[j]
        v[j] = 1.0
        moving = motion_features(v, np.zeros(n), 0.5)[j]
        r0, r1 = still @ mt.residual[j], moving @ mt.residual[j]
        s0, s1 = np.degrees(still @ mt.sheer[j]), np.degrees(moving @ mt.sheer[j])
        name = mt.joint_names[j] if mt.joint_names else f"q{j + 1}"
        lines.append(f"  {name}: {r0:.3f} / {r1:.3f}   {s0:.2f} / {s1:.2f}")
    return "\n".join(lines)


def main(a) -> int:
    from visarm_core.bag import BagError

    from ..replay import motion_thresholds_from_bags

    if bool(a.scenario) == bool(a.bags):
        raise UsageError("give a scenario to run the calibration motion, or --bags, not both")
    if not 0 < a.speed <= 1:
        raise UsageError(f"--speed must be in (0, 1], got {a.speed}")
    if a.duration < 5:
        raise UsageError(f"--duration must be at least 5 s, got {a.duration}")
    with tempfile.TemporaryDirectory(prefix="visarm_contact_calibrate_") as tmp:
        if a.bags:
            bags = [Path(b) for b in a.bags]
        else:
            out_dir = Path(a.keep or tmp)
            out_dir.mkdir(parents=True, exist_ok=True)
            params = Path(a.params) if a.params else None
            bags = [
                calibration_run(Path(a.scenario), out_dir, a.duration, a.seed, a.speed, params)
            ]
        try:
            mt = motion_thresholds_from_bags(bags, a.safety)
        except BagError as e:
            print(f"error: {e}", file=sys.stderr)
            return 1
    mt.save(a.out)
    print(describe(mt))
    print(
        f"wrote {a.out}: set the contact detector's thresholds_file to it "
        "(/contact_detector: ros__parameters: thresholds_file: ...)"
    )
    return 0
