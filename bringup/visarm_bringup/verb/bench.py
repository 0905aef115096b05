"""``visarm bench NAME|EXPERIMENT.yaml``: run a benchmark (figures and ratios against baselines).

A thin dispatcher: the experiments are YAML files of ``visarm_bench`` (``visarm bench --help``
lists them); ``--set KEY=VALUE`` overrides one of an experiment's arguments.
"""

from __future__ import annotations

import yaml

from ..errors import UsageError


def add_parser(sub) -> None:
    """The ``visarm bench`` subcommand's arguments."""
    from visarm_bench import experiments

    listing = "; ".join(experiments.names())
    p = sub.add_parser(
        "bench",
        help="benchmarks (figures and ratios against baselines)",
        description=f"Shipped experiments: {listing}.",
    )
    p.add_argument("what", metavar="NAME", help="a shipped experiment or an experiment .yaml file")
    p.add_argument("--quick", action="store_true", help="the experiment's smoke variant")
    p.add_argument("--json", metavar="OUT.json", help="default results/<NAME>.json")
    p.add_argument("--report", metavar="OUT.md", help="default results/<NAME>.md")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override an experiment argument (VALUE in YAML, e.g. --set robots=[panda])",
    )
    # shorthands for the placement experiments' arguments
    p.add_argument("--no-closed-loop", action="store_true", help="estimation: --set closed=false")
    p.add_argument(
        "--imaging",
        metavar="PROFILE[,PROFILE]",
        help="estimation: the imaging experiment's profiles (e.g. realistic; all: every one)",
    )
    p.add_argument("--robots", help="placements: --set robots=[a,b]")
    p.add_argument("--placements", type=int, help="placements: --set placements=N")
    p.add_argument("--cameras", help="placements: --set cameras=[1,2]")
    p.add_argument("--placement-seed", type=int, help="placements: --set seed=N")
    p.set_defaults(func=main)


def overrides_of(a) -> dict:
    """The experiment-argument overrides of the command line."""
    out = {}
    for item in a.set:
        key, eq, value = item.partition("=")
        if not eq or not key:
            raise UsageError(f"--set expects KEY=VALUE, got '{item}'")
        try:
            out[key] = yaml.safe_load(value)
        except yaml.YAMLError:
            raise UsageError(f"--set {key}: '{value}' is not a YAML value") from None
    if a.no_closed_loop:
        out["closed"] = False
    if a.imaging and a.imaging != "all":
        out["sections"] = [x for x in a.imaging.split(",") if x]
    if a.robots:
        out["robots"] = [r for r in a.robots.split(",") if r]
    if a.placements is not None:
        out["placements"] = a.placements
    if a.cameras:
        try:
            out["cameras"] = [int(x) for x in a.cameras.split(",")]
        except ValueError:
            raise UsageError(f"--cameras expects e.g. 1,2, got '{a.cameras}'") from None
    if a.placement_seed is not None:
        out["seed"] = a.placement_seed
    return out


def main(a) -> int:
    """Load the experiment and run it."""
    from visarm_bench import experiments

    what = a.what
    if a.imaging:
        if what not in ("estimation", "imaging"):
            raise UsageError("--imaging goes with the estimation benchmark")
        what = "imaging"
    try:
        exp = experiments.load(what, overrides_of(a))
    except experiments.ExperimentError as e:
        raise UsageError(str(e)) from None
    try:
        exp.run(a.quick, a.json, a.report)
    except ValueError as e:
        raise UsageError(f"bench {exp.name}: {e}") from None
    return 0
