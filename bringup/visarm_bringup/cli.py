"""The ``visarm`` command line: a dispatcher over ``verb/*.py``.

    visarm run SCENARIO.yaml [--duration S] [--record BAG.mcap [--no-images]]
                             [--metrics OUT.json] [--seed N]
    visarm up [SCENARIO.yaml] [--nodes a,b,...] [--params FILE] [--lockstep]
    visarm check SCENARIO.yaml ...      validate scenario files
    visarm topics                       print the topic table
    visarm bench NAME [--quick]         the benchmarks (figures against baselines)
    visarm replay BAG.mcap [--method M] [--set NAME=VALUE] [--metrics OUT.json] [--plots DIR]
    visarm play BAG.mcap [--rate R] [--loop] [--start-offset S] [--topics a,b]
                         [--remap old:=new]
    visarm markers suggest ROBOT --scenario S.yaml --count N --out L.yaml [--cameras shell]
    visarm markers check L.yaml --scenario S.yaml   predicted per-joint error, home views
    visarm markers print L.yaml --out plates.pdf    printable plates at true scale

Exit codes: 0 success, 1 a node failed or the run timed out, 2 bad input
(scenario, arguments), 130 interrupted.
"""

from __future__ import annotations

import argparse
import os
import sys


def build_parser() -> argparse.ArgumentParser:
    """The parser of every subcommand."""
    from .verb import VERBS

    ap = argparse.ArgumentParser(
        prog="visarm", description="visarm: camera-based control of arms without joint encoders"
    )
    sub = ap.add_subparsers(dest="command", required=True)
    for verb in VERBS:
        verb.add_parser(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``visarm``: a user mistake is one line and exit 2; Ctrl-C at any moment
    (even while the modules load) exit 130 without a traceback."""
    from .interrupt import INTERRUPTED, install_early

    install_early()
    try:
        from visarm_core.robots import RobotError
        from visarm_core.scenario import ScenarioError

        from .errors import UsageError
        from .params import ParamsError
        from .supervisor import DomainError

        a = build_parser().parse_args(argv)
        if INTERRUPTED.is_set():  # a Ctrl-C a library's import fallback swallowed
            raise KeyboardInterrupt
        try:
            return a.func(a)
        except (ScenarioError, UsageError, ParamsError, RobotError, DomainError) as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
    except (KeyboardInterrupt, ImportError) as e:
        # Ctrl-C inside a C extension's import surfaces as an ImportError caused by it
        if isinstance(e, ImportError) and not isinstance(e.__cause__, KeyboardInterrupt):
            raise
        print("visarm: interrupted", file=sys.stderr)
        return 130


def run() -> None:
    """The ``visarm`` executable: :func:`main`'s code as the exit status."""
    code = main()
    if code == 130:
        # A Ctrl-C inside code a C extension ran through PyRun_* while it was imported
        # (boost.python does) marks the interpreter "ended by an unhandled KeyboardInterrupt"
        # though main() handled it, and it would kill itself with SIGINT (exit -2) on the way
        # out: leave now with the documented code (everything is stopped and written by now).
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(130)
    sys.exit(code)
