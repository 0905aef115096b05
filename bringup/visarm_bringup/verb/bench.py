"""``visarm bench NAME``: the benchmarks (figures and ratios against baselines)."""

from __future__ import annotations

from pathlib import Path

from ..errors import UsageError


def add_parser(sub) -> None:
    """The ``visarm bench`` subcommand's arguments."""
    p = sub.add_parser("bench", help="benchmarks (figures and ratios against baselines)")
    p.add_argument(
        "what",
        choices=(
            "estimation",
            "contact",
            "constraints",
            "task",
            "control",
            "placements",
            "push_placements",
        ),
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="smoke run (estimation: 3 short "
        "trajectories; "
        "contact: one 25 s push trial; "
        "constraints: 2 plane trials; "
        "control: wall slide only; task: the "
        "adapted run only)",
    )
    p.add_argument("--json", metavar="OUT.json", help="default bringup/results/<bench>.json")
    p.add_argument("--report", metavar="OUT.md", help="default bringup/results/<bench>.md")
    p.add_argument("--no-closed-loop", action="store_true", help="skip the closed-loop runs")
    p.add_argument(
        "--robots", default="iiwa,panda", help="placements: robots (default iiwa,panda)"
    )
    p.add_argument(
        "--placements",
        type=int,
        default=None,
        help="placements: random camera poses (default 20; push_placements: 5)",
    )
    p.add_argument(
        "--cameras", default="1,2", help="placements: cameras per placement (default 1,2)"
    )
    p.add_argument(
        "--placement-seed",
        type=int,
        default=7000,
        help="placements: placement i is drawn from this seed + i (default 7000)",
    )
    p.set_defaults(func=main)


def main(a) -> int:
    from ..bench import RESULTS

    stem = f"{a.what}_quick" if a.quick else a.what
    out = (
        Path(a.json) if a.json else RESULTS / f"{stem}.json",
        Path(a.report) if a.report else RESULTS / f"{stem}.md",
    )
    if a.what == "estimation":
        from ..bench import run_estimation_bench

        run_estimation_bench(a.quick, *out, closed=not a.no_closed_loop)
    elif a.what == "constraints":
        from ..bench_constraints import run_constraints_bench

        run_constraints_bench(a.quick, *out)
    elif a.what == "contact":
        from ..bench_contact import run_contact_bench

        run_contact_bench(a.quick, *out)
    elif a.what == "task":
        from ..bench_constraints import run_task_bench

        run_task_bench(a.quick, *out)
    elif a.what == "control":
        from ..bench_control import run_control_bench

        run_control_bench(a.quick, *out)
    elif a.what == "push_placements":
        from ..bench_contact import run_push_placements

        run_push_placements(2 if a.quick else (a.placements or 5), *out)
    elif a.what == "placements":
        from ..bench import run_placement_bench

        a.placements = a.placements or 20
        if a.placements < 1:
            raise UsageError(f"--placements must be >= 1, got {a.placements}")
        try:
            ncams = tuple(int(x) for x in a.cameras.split(","))
        except ValueError:
            raise UsageError(f"--cameras expects e.g. 1,2, got '{a.cameras}'") from None
        run_placement_bench(
            [r for r in a.robots.split(",") if r],
            a.placements,
            a.quick,
            *out,
            ncams=ncams,
            seed=a.placement_seed,
        )
    else:
        raise UsageError(f"unknown benchmark '{a.what}'")
    return 0
