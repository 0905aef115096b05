"""constraint_explorer in the live graph: a brake triggers exploration, the explorer takes over the
commands, publishes the constraint of the brake's joint, and the task resumes under it."""

import json
from pathlib import Path

import numpy as np
import pytest

from visarm_core.bag import read_bag
from visarm_ros import topics
from visarm_ros.codecs import decode_explorer_command
from visarm_ros.convert import from_time

from .graph import ROOT, visarm

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("explore")
    r = visarm(
        "run",
        ROOT / "config/scenarios/brake_explore.yaml",
        "--record",
        tmp / "b.mcap",
        "--no-images",
        "--metrics",
        tmp / "m.json",
        timeout=600,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    msgs = {
        t: []
        for t in (
            topics.EXPLORER_CONSTRAINT,
            topics.EXPLORER_COMMAND,
            topics.JOINT_COMMANDS,
            topics.CONTACT_EVENTS,
            topics.GT_JOINTS,
        )
    }
    for m in read_bag(tmp / "b.mcap", list(msgs)):
        msgs[m.topic].append(m.msg)
    return r, msgs


def _command(msg):
    return decode_explorer_command(msg, list(msg.name))


def _t(msg) -> float:
    return from_time(msg.header.stamp)


def test_brake_contact_triggers_exploration_and_takeover(run):
    r, msgs = run
    first_contact = json.loads(msgs[topics.CONTACT_EVENTS][0].data)["t"]
    exploring = [_t(m) for m in msgs[topics.EXPLORER_COMMAND] if _command(m).q is not None]
    assert exploring and first_contact <= exploring[0] <= first_contact + 0.05  # the next tick
    # while exploring, the controller sends the explorer's command (within the step limits)
    cmd = {round(_t(m), 3): np.array(m.position) for m in msgs[topics.JOINT_COMMANDS]}
    mid = [m for m in msgs[topics.EXPLORER_COMMAND] if _command(m).q is not None][
        len(exploring) // 2
    ]
    assert np.allclose(cmd[round(_t(mid), 3)], np.array(mid.position), atol=1e-6)
    assert "constraint explorer takes over the commands" in r.stdout + r.stderr
    assert "task resumed with the estimated constraint(s) projected out" in r.stdout + r.stderr


def test_published_constraint_is_the_brakes_joint(run):
    from visarm_ros.convert import parse_constraint

    _, msgs = run
    assert len(msgs[topics.EXPLORER_CONSTRAINT]) == 1
    space, kind, L, _ = parse_constraint(msgs[topics.EXPLORER_CONSTRAINT][0])
    assert space == "joint" and kind == "unilateral" and L.shape == (1, 7)
    # q1 and to the allowed side (the brake lets q1 increase): the contact implicated q1 alone,
    # so the exploration moved it alone and the constraint lies in its subspace
    assert int(np.argmax(np.abs(L[0]))) == 0 and L[0, 0] > 0.999


def test_exploration_is_short_and_the_metrics_score_it(run):
    """The contact implicates q1: the exploration moves q1 alone (seconds, not a minute), and
    the run's metrics score the constraint against the brake."""
    r, msgs = run
    exploring = [_t(m) for m in msgs[topics.EXPLORER_COMMAND] if _command(m).q is not None]
    assert exploring[-1] - exploring[0] <= 8.0
    assert "joint-space exploration of q1: 2 moves" in r.stdout + r.stderr
    m = json.loads((Path(r.args[r.args.index("--metrics") + 1])).read_text())
    (c,) = m["constraints"]
    assert c["space"] == "joint" and c["kind"] == "unilateral" and c["true"][0][0] == 1.0
    assert c["sign_ok"] is True and c["subspace_error_deg"] <= 3.0
    assert exploring[0] <= c["t_s"] <= exploring[-1] + 0.5


def test_task_resumes_without_pushing_into_the_brake(run):
    _, msgs = run
    idle_again = [
        _t(m)
        for m in msgs[topics.EXPLORER_COMMAND]
        if _command(m).q is None and _command(m).constraints_published == 1
    ]
    assert idle_again, "the explorer never handed back"
    after = [m for m in msgs[topics.JOINT_COMMANDS] if _t(m) > idle_again[0] + 0.5]
    assert after and min(np.degrees(m.position[0]) for m in after) > -1.5  # the brake is at -1 deg
    q1_true = [np.degrees(m.position[0]) for m in msgs[topics.GT_JOINTS] if _t(m) > idle_again[0]]
    assert min(q1_true) > -1.5
