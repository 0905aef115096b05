"""A shaking base (``base_shake``: 5 mm at 2 Hz, two cameras): the estimator tracks the base's
displacement as well as the joints, over real DDS between real processes."""

import json

import numpy as np
import pytest

from visarm_core.bag import read_bag
from visarm_ros import topics

from .graph import ROOT, visarm

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("base")
    r = visarm(
        "run",
        ROOT / "config/scenarios/base_shake.yaml",
        "--record",
        tmp / "b.mcap",
        "--no-images",
        "--metrics",
        tmp / "b.json",
        "--quiet",
        timeout=600,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    return {"bag": tmp / "b.mcap", "metrics": json.loads((tmp / "b.json").read_text())}


def test_joints_and_base_are_estimated_on_a_shaking_base(run):
    m = run["metrics"]
    # measured: joints 0.35 deg worst RMSE (0.92 with estimate_base never), base 1.2 mm of 5 mm
    # motion
    assert max(m["estimation"]["joint_rmse_deg"]) < 0.6, m["estimation"]
    assert m["base"]["base_motion_rms_mm"] > 4.0 and m["base"]["base_rmse_mm"] < 2.5, m["base"]


def test_base_pose_messages_carry_the_estimated_dofs_only(run):
    est = {
        (x.msg.header.stamp.sec, x.msg.header.stamp.nanosec)
        for x in read_bag(run["bag"], [topics.ESTIMATE])
    }
    msgs = [x.msg for x in read_bag(run["bag"], [topics.BASE_ESTIMATE])]
    assert len(msgs) == len(est) > 100
    assert {
        (b.header.stamp.sec, b.header.stamp.nanosec) for b in msgs
    } == est  # one per estimate, same stamp
    for b in msgs:
        cov = np.diag(np.array(b.pose.covariance).reshape(6, 6))
        assert np.all(cov[:3] > 0) and np.all(
            cov[3:] == -1.0
        )  # translation estimated; no base marker: no tilt
        q = b.pose.pose.orientation
        assert (q.x, q.y, q.z, q.w) == (0.0, 0.0, 0.0, 1.0)
        assert np.all(
            np.isfinite([b.pose.pose.position.x, b.pose.pose.position.y, b.pose.pose.position.z])
        )
