"""constraint_explorer in the live graph: a brake triggers exploration, the explorer takes over the
commands, publishes the constraint of the brake's joint, and the task resumes under it."""

import json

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
    # q1 dominates and points to the allowed side (the brake lets q1 increase); measured: 0.79 (38
    # deg off e1, the wrist estimates' cross-talk, see the constraints benchmark)
    assert int(np.argmax(np.abs(L[0]))) == 0 and L[0, 0] > 0.7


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
