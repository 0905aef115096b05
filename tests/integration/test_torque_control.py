"""Torque control in the live graph: projected inverse dynamics on the camera estimates
(wipe_table).

Real processes over DDS: sim_hardware (PyBullet, a real table), two cameras, tracker, estimator,
controller in ``projected_id`` mode sending effort commands. Ground truth is read here, from the
bag, only to judge the run.
"""

import json

import numpy as np
import pytest

from visarm_core.bag import read_bag
from visarm_core.model import RobotModel
from visarm_core.robots import get_robot
from visarm_core.scenario import load_scenario
from visarm_ros import topics
from visarm_ros.convert import from_time

from .graph import ROOT, visarm

pytestmark = pytest.mark.integration
SCENARIO = ROOT / "config" / "scenarios" / "wipe_table.yaml"


def _t(msg) -> float:
    return round(from_time(msg.header.stamp), 3)


@pytest.fixture(scope="module")
def wipe_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wipe")
    r = visarm(
        "run",
        SCENARIO,
        "--record",
        tmp / "run.mcap",
        "--no-images",
        "--metrics",
        tmp / "m.json",
        "--quiet",
        timeout=600,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    gt, cmds = {}, {}
    for m in read_bag(tmp / "run.mcap", [topics.GT_JOINTS, topics.JOINT_COMMANDS]):
        if m.topic == topics.GT_JOINTS:
            gt.setdefault(_t(m.msg), np.array(m.msg.position))
        else:
            cmds[_t(m.msg)] = m.msg
    return {"metrics": json.loads((tmp / "m.json").read_text()), "gt": gt, "cmds": cmds}


def test_projected_id_follows_the_circle_on_the_table(wipe_run):
    s = load_scenario(SCENARIO)
    c = wipe_run["metrics"]["control"]
    assert c["samples"] > 800 and c["sum_sq_torque"] > 0
    # measured 13 mm (the scenario's flange plate stays in view); the controller holds whenever a
    # joint is unseen (37 mm with the default plate, which dipped to the table: 65 mm once the
    # faster filter held it blind for good); on the true state 2.8 mm frictionless
    assert c["task_rms_m"] < 0.03, c
    # against the surface: the tip sphere stays on the table top (neither lifted off nor through
    # it)
    model = RobotModel(get_robot(s.robot))
    top = s.environment.surfaces[0].point[2] + model.spec.tool.sphere_radius_m
    z = np.array(
        [model.ee_position(q)[2] for t, q in sorted(wipe_run["gt"].items()) if t >= s.home_hold_s]
    )
    assert np.percentile(np.abs(z - top), 95) < 0.003
    assert z.min() > top - 0.003 and z.max() < top + 0.02
    # a joint no camera sees is never driven blind: the wrist roll stays near its start (measured
    # 8.8 deg)
    q7 = np.array([q[6] for q in wipe_run["gt"].values()])
    assert np.degrees(np.abs(q7).max()) < 20.0
    # and it goes round: the tip's path spans the circle's diameter in x and y
    xy = np.array(
        [model.ee_position(q)[:2] for t, q in wipe_run["gt"].items() if t >= s.home_hold_s]
    )
    d = 2 * s.trajectory.radius_m
    # measured 0.114 / 0.101 m of 0.12
    assert np.all(np.ptp(xy, axis=0) > 0.7 * d)


def test_effort_commands_and_a_position_hold_while_the_cameras_are_out(wipe_run):
    s = load_scenario(SCENARIO)
    cmds = wipe_run["cmds"]
    kind = {t: "effort" if len(m.effort) else "position" for t, m in cmds.items()}
    assert len(cmds) == wipe_run["metrics"]["sim"]["ticks"]  # one command per tick (fixed rate)
    assert wipe_run["metrics"]["sim"]["rejected_commands"] == 0
    lim = get_robot(s.robot).torque_limit
    for t, m in cmds.items():
        vals = np.array(m.effort if kind[t] == "effort" else m.position)
        assert np.all(np.isfinite(vals))
        if kind[t] == "effort":
            assert np.all(np.abs(vals) <= lim + 1e-9)
    d = s.cameras[0].dropouts[0]
    stale = s.controller.stale_timeout_s
    during = [t for t in kind if d.from_s + stale + 0.05 < t < d.to_s]
    assert during and all(
        kind[t] == "position" for t in during
    )  # stale estimate: hold, never a torque
    held = np.array([cmds[t].position for t in during])
    assert np.ptp(held, axis=0).max() < 1e-12  # one hold position, not extrapolated
    after = [t for t in kind if d.to_s + 0.3 < t < d.to_s + 1.0]
    assert after and all(kind[t] == "effort" for t in after)  # resumes by itself
    running = [t for t in kind if s.home_hold_s <= t < d.from_s]
    assert np.mean([kind[t] == "effort" for t in running]) > 0.95
