"""``visarm replay BAG.mcap``: run tracker, estimator and contact detector offline on a bag."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ..errors import UsageError


def add_parser(sub) -> None:
    """The ``visarm replay`` subcommand's arguments."""
    p = sub.add_parser("replay", help="run tracker + estimator offline on a recorded bag")
    p.add_argument("bag")
    p.add_argument("--scenario", help="scenario file (default: the one stored in the bag)")
    p.add_argument(
        "--method",
        choices=("reprojection", "full", "chained"),
        help="estimator (default: the live run's)",
    )
    p.add_argument(
        "--corner-offset",
        type=float,
        help="tracker corner bias correction [px] (default: the live run's)",
    )
    p.add_argument(
        "--set",
        action="append",
        metavar="NAME=VALUE",
        help="override a state_estimator / contact_detector / marker_tracker "
        "parameter "
        "(e.g. --set k_contact=8 --set huber_px=3); repeatable",
    )
    p.add_argument("--metrics", metavar="OUT.json")
    p.add_argument("--plots", metavar="DIR", help="write PNG plots here")
    p.set_defaults(func=main)


def main(a) -> int:
    from visarm_core.bag import BagError

    from ..replay import plot, replay

    overrides = {}
    for item in a.set or []:
        name, eq, value = item.partition("=")
        if not eq or not name:
            raise UsageError(f"--set expects NAME=VALUE, got '{item}'")
        overrides[name] = value
    if a.method:
        overrides["state_estimator.method"] = a.method
    if a.corner_offset is not None:
        overrides["corner_offset_px"] = a.corner_offset
    try:
        metrics, series = replay(Path(a.bag), a.scenario, overrides)
    except BagError as e:
        raise UsageError(str(e)) from None
    if a.metrics:
        Path(a.metrics).write_text(json.dumps(metrics, indent=2) + "\n")
    if a.plots and len(series["t"]):
        for p in plot(series, Path(a.plots)):
            print(f"  plot: {p}")
    e = metrics["estimation"]
    print(
        f"visarm replay: {metrics['scenario']} ({metrics['method']}): "
        f"{e['frames_with_estimate']}/{e['frames']} "
        "frames estimated; joint RMSE [deg]: " + " ".join(f"{x:.3f}" for x in e["joint_rmse_deg"])
    )
    c = metrics.get("contacts")
    if c:
        print(
            f"  contacts: {c['detected']}/{c['detected'] + c['missed']} events detected, "
            f"{c['false_positives']} false positive(s), detections at "
            + (", ".join(f"{t:.2f}" for t in c["detections_s"]) or "-")
            + " s (live run: "
            + (", ".join(f"{t:.2f}" for t in c["live_detections_s"]) or "-")
            + ")"
        )
    if metrics.get("bag_damage"):
        print(f"error: {metrics['bag_damage']}", file=sys.stderr)
        return 2
    return 0
