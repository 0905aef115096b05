"""Benchmarks described as data: ``experiments/<name>.yaml`` names a runner and its arguments.

An experiment file (as rosbag2_performance_benchmarking's configs)::

    description: one line for `visarm bench --help`
    runner: estimation.run_placement_bench     # module.function in visarm_bench
    args: {robots: [panda], cameras: [2], placements: 10}

Every runner is ``runner(quick, json_path, md_path, **args)`` and writes
``results/<name>.json`` and ``.md`` (``<name>_quick`` for ``--quick``). A new benchmark over an
existing runner is one YAML file; its arguments are checked against the runner's signature.
"""

from __future__ import annotations

import importlib
import inspect
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from visarm_core.files import read_yaml_mapping

from .report import RESULTS

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"
KEYS = {"description", "runner", "args"}


class ExperimentError(ValueError):
    """A malformed experiment file or argument: the message names the file and the key."""


@dataclass
class Experiment:
    """A loaded experiment: its name (results file stem), runner and arguments."""

    name: str
    description: str
    runner: Callable
    args: dict = field(default_factory=dict)
    source: Path | None = None

    def run(self, quick: bool, json_path: Path | None = None, md_path: Path | None = None):
        """Run it; the results go to ``json_path`` / ``md_path`` (default: ``results/``)."""
        stem = f"{self.name}_quick" if quick else self.name
        json_path = Path(json_path) if json_path else RESULTS / f"{stem}.json"
        md_path = Path(md_path) if md_path else RESULTS / f"{stem}.md"
        return self.runner(quick, json_path, md_path, **self.args)


def names() -> list[str]:
    """The shipped experiments."""
    return sorted(p.stem for p in EXPERIMENTS.glob("*.yaml"))


def load(name_or_path: str, overrides: dict | None = None) -> Experiment:
    """A shipped experiment by name, or an experiment file; ``overrides`` replace arguments."""
    p = Path(name_or_path)
    if p.suffix not in (".yaml", ".yml"):
        p = EXPERIMENTS / f"{name_or_path}.yaml"
        if not p.is_file():
            raise ExperimentError(
                f"unknown benchmark '{name_or_path}' (shipped: {', '.join(names())}; "
                "or give an experiment .yaml file)"
            )
    d = read_yaml_mapping(p, "experiment file", ExperimentError, KEYS)
    runner = _runner(p, d.get("runner"))
    args = d.get("args") or {}
    if not isinstance(args, dict):
        raise ExperimentError(f"{p}: args: expected a mapping")
    args = {**args, **(overrides or {})}
    params = inspect.signature(runner).parameters
    accepted = [k for k in list(params)[3:]]
    bad = sorted(set(args) - set(accepted))
    if bad:
        raise ExperimentError(
            f"{p}: argument(s) {bad} not taken by {d['runner']} "
            f"(it takes: {', '.join(accepted) or 'none'})"
        )
    return Experiment(p.stem, str(d.get("description", "")), runner, args, p)


def _runner(p: Path, spec) -> Callable:
    if not isinstance(spec, str) or "." not in spec:
        raise ExperimentError(f"{p}: runner: expected 'module.function' (e.g. contact.run_...)")
    mod, _, fn = spec.rpartition(".")
    try:
        f = getattr(importlib.import_module(f"visarm_bench.{mod}"), fn)
    except (ImportError, AttributeError):
        raise ExperimentError(f"{p}: runner: no function '{fn}' in visarm_bench.{mod}") from None
    if not callable(f):
        raise ExperimentError(f"{p}: runner: visarm_bench.{spec} is not a function")
    return f
