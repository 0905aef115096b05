"""``visarm check SCENARIO.yaml ...``: validate scenario files and predict what each camera
will see.
"""

from __future__ import annotations

from visarm_core.scenario import Scenario, load_scenario


def add_parser(sub) -> None:
    """The ``visarm check`` subcommand's arguments."""
    p = sub.add_parser("check", help="validate scenario files")
    p.add_argument("scenarios", nargs="+")
    p.add_argument(
        "--no-budget",
        action="store_true",
        help="skip the compute estimate (each stage timed once on this machine, ~1 s)",
    )
    p.set_defaults(func=main)


def main(a) -> int:
    bad = 0
    for p in a.scenarios:
        s = load_scenario(p)
        problems = view_warnings(s, p)
        print(
            f"{p}: {'ok' if not problems else 'valid, with warnings'} ({s.name}, {s.robot}, "
            f"{s.duration_s} s, {len(s.cameras)} camera(s), {len(s.markers)} markers)"
        )
        for w in problems:
            print(f"  warning: {w}")
        if not a.no_budget:
            from visarm_core.budget import measure_budget

            b = measure_budget(s)
            print(f"  {'warning: ' if b.load > 1.0 else ''}{b.describe()}")
        bad += bool(problems)
    return 0


def view_warnings(s: Scenario, source: str) -> list[str]:
    """What each camera will see, predicted before a run: one line per problem, with the fix."""
    from visarm_core.layout import predict_layout, view_problems

    if not s.markers:
        return ["the scenario has no markers: no camera can calibrate"]
    pred, _ = predict_layout(s)
    return view_problems(s, pred, source)
