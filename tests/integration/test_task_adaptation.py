"""The circle task resumes under a table (issue 4): contact -> online exploration on the estimates
-> the estimated surface projected out -> a circle with a flat side, commands no longer pushing
into it.

Real processes over DDS (circle_table.yaml). Ground truth is read from the bag only to judge the
run.
"""

import json

import pytest

from visarm_bench.constraints import TASK_SCENARIO, task_adaptation_from_bag
from visarm_core.scenario import load_scenario

from .graph import visarm

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("task")
    r = visarm(
        "run",
        TASK_SCENARIO,
        "--record",
        tmp / "run.mcap",
        "--no-images",
        "--metrics",
        tmp / "m.json",
        "--quiet",
        timeout=900,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    s = load_scenario(TASK_SCENARIO)
    return {
        "m": json.loads((tmp / "m.json").read_text()),
        "task": task_adaptation_from_bag(tmp / "run.mcap", s),
    }


def test_the_table_is_detected_and_explored(run):
    c = run["m"]["contacts"]
    assert c["detected"] == 1 and c["missed"] == 0, c  # the first touch of the table
    assert run["task"]["explored"]
    k = run["task"]["constraint"]
    assert k is not None and k["space"] == "cartesian" and k["kind"] == "unilateral"
    assert k["L"][0][2] > 0.95  # the table's normal, pointing up (free side)
    assert k["error_deg"] < 10.0  # measured 0.6 deg (12 moves in its 10 s budget)


def test_the_circle_resumes_with_a_flat_side(run):
    t = run["task"]
    assert t["samples"] > 500  # evaluated after the hand-back and the gentle resume
    assert (
        t["reference_depth_max_m"] > 0.03
    )  # the task itself would push 3.5 cm into the table ...
    assert (
        t["command_depth_max_m"] < 0.015
    )  # ... the adapted ones stop on the estimated surface (measured 1.1 mm)
    assert (
        t["path_rms_m"] < 0.01
    )  # and the arm traces the circle with a flat side (measured 3.4 mm)
