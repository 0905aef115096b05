"""Malformed scenario files, generated from the typed schema itself: for every key of every
section a value of the wrong type, one below and one above its range, one not among its
choices — each file refused with one line naming the file and the key, no traceback, no hang.
New keys are covered as they are defined."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest
import yaml

from tests.conftest import ROOT
from visarm_core.scenario import (
    BaseMotionConfig,
    BrakeConfig,
    CameraConfig,
    ControllerConfig,
    ExplorationSettings,
    MarkerConfig,
    PushConfig,
    Scenario,
    ScenarioError,
    SurfaceConfig,
    Window,
    keys,
    load_scenario,
)

CAM = {"name": "c", "position": [1.0, 1.5, 1.1], "look_at": [0.25, 0.0, 0.6]}
BASE = {"name": "t", "robot": "iiwa", "duration_s": 2.0, "cameras": [CAM]}
MARKER = {"id": 0, "link": "lbr_iiwa_link_7", "size_m": 0.05}
# where each section sits in a scenario (a mapping holding one valid entry), and its key path
SECTIONS = {
    Scenario: ({}, ""),
    CameraConfig: ({"cameras": [dict(CAM)]}, "cameras[0]."),
    Window: (
        {"cameras": [dict(CAM, dropouts=[{"from_s": 0.5, "to_s": 1.0}])]},
        "cameras[0].dropouts[0].",
    ),
    MarkerConfig: ({"markers": [dict(MARKER)]}, "markers[0]."),
    ControllerConfig: ({"controller": {}}, "controller."),
    ExplorationSettings: ({"exploration": {}}, "exploration."),
    SurfaceConfig: (
        {"environment": {"surfaces": [{"point": [0.5, 0, 0], "normal": [0, 0, 1]}]}},
        "environment.surfaces[0].",
    ),
    BrakeConfig: (
        {"environment": {"brakes": [{"joint": 2, "angle_deg": 10}]}},
        "environment.brakes[0].",
    ),
    PushConfig: (
        {
            "environment": {
                "pushes": [{"time_s": 1, "link": "lbr_iiwa_link_7", "force_n": [1, 0, 0]}]
            }
        },
        "environment.pushes[0].",
    ),
    BaseMotionConfig: (
        {"environment": {"base_motion": {"amplitude_m": [0.01, 0, 0], "frequency_hz": 1}}},
        "environment.base_motion.",
    ),
}
SKIP = {(Scenario, "description")}  # free text: anything is a valid description


def _bad_values(k):
    """(label, value) of values the key's definition refuses."""
    wrong = {"num": "fast", "int": 1.5, "str": 7, "bool": "yes", "vec": "up"}
    out = []
    if k.kind in wrong:
        out.append(("type", wrong[k.kind]))
    if k.kind in ("num", "int"):
        if k.low is not None:
            out.append(("low", k.low - 1 if k.kind == "int" else k.low - 1e-3 - abs(k.low)))
        if k.high is not None:
            out.append(("high", k.high + 1 if k.kind == "int" else 2 * k.high + 1))
    if k.kind == "vec" and isinstance(k.n, int):
        out.append(("length", [0.0] * (k.n + 1)))
    if k.choices:
        out.append(("choice", "no_such_choice"))
    return out


def _put(doc: dict, path: str, name: str, value) -> dict:
    """``doc`` with ``value`` at the section path (``cameras[0].``...) + ``name``."""
    node = doc
    for part in [p for p in path.split(".") if p]:
        field, _, idx = part.partition("[")
        node = node[field]
        if idx:
            node = node[int(idx.rstrip("]"))]
    node[name] = value
    return doc


def _cases():
    import copy

    out = []
    for cls, (holder, path) in SECTIONS.items():
        for name, k in keys(cls).items():
            if (cls, name) in SKIP or name in ("robot", "markers", "cameras", "trajectory"):
                continue
            for label, value in _bad_values(k):
                doc = copy.deepcopy({**BASE, **holder})
                out.append((f"{path}{name}:{label}", _put(doc, path, name, value), path + name))
    return out


CASES = _cases()


def test_at_least_sixty_malformed_files():
    assert len(CASES) >= 60, len(CASES)


@pytest.mark.parametrize("label, doc, key", CASES, ids=[c[0] for c in CASES])
def test_a_malformed_file_is_one_line_naming_the_key(tmp_path, label, doc, key):
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(doc))
    t0 = time.monotonic()
    with pytest.raises(ScenarioError) as e:
        load_scenario(p)
    msg = str(e.value)
    assert time.monotonic() - t0 < 10.0  # no hang
    assert "\n" not in msg and msg.startswith(f"{p}: "), msg
    assert f": {key}: " in msg or f": {key} " in msg or f".{key}: " in msg, (label, msg)


def test_the_cli_refuses_them_with_one_line_and_exit_2(tmp_path):
    """Through ``visarm check`` (a separate process): one line on stderr, no traceback."""
    for label, doc, key in CASES[:: max(1, len(CASES) // 6)]:
        p = tmp_path / "bad.yaml"
        p.write_text(yaml.safe_dump(doc))
        r = subprocess.run(
            [sys.executable, "-m", "visarm_bringup", "check", str(p)],
            capture_output=True,
            text=True,
            cwd=ROOT,
            timeout=120,
        )
        err = [x for x in r.stderr.splitlines() if x.strip() and "pybullet build time" not in x]
        assert r.returncode == 2 and len(err) == 1 and "Traceback" not in r.stderr, (label, r)
        assert key in err[0], (label, err)
