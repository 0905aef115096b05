"""The whole graph closed on camera estimates: accuracy, dropout hold, recovery.

Runs ``visarm run`` on the shipped ``kinematic_dropout`` scenario (joint-space
kinematic control on estimates, images stop from 3.0 to 3.5 s) and checks
the recording.
"""

import json

import numpy as np
import pytest

from visarm_core.bag import read_bag
from visarm_ros import topics

from .graph import ROOT, visarm

pytestmark = pytest.mark.integration


def _series(bag, topic):
    out = {}
    for m in read_bag(bag, [topic]):
        out.setdefault(
            m.msg.header.stamp.sec + m.msg.header.stamp.nanosec * 1e-9, np.array(m.msg.position)
        )
    return dict(sorted(out.items()))


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("est")
    r = visarm(
        "run",
        ROOT / "config/scenarios/kinematic_dropout.yaml",
        "--record",
        tmp / "k.mcap",
        "--metrics",
        tmp / "k.json",
        "--quiet",
        timeout=600,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    return {
        "bag": tmp / "k.mcap",
        "metrics": json.loads((tmp / "k.json").read_text()),
        "out": r.stdout,
    }


def test_estimates_within_2_deg(run):
    e = run["metrics"]["estimation"]
    assert len(e["joint_rmse_deg"]) == 7 and max(e["joint_rmse_deg"]) < 2.0, e
    assert e["frames_with_estimate"] >= e["frames"] - 12  # calibration views, then every frame
    assert e["latency_ms"]["p50"] is not None


def test_estimates_never_nan_and_stamped_with_image_time(run):
    est = _series(run["bag"], topics.ESTIMATE)
    infos = {
        m.msg.header.stamp.sec + m.msg.header.stamp.nanosec * 1e-9
        for m in read_bag(run["bag"], [topics.camera_info_topic("cam0")])
    }
    assert est and all(np.all(np.isfinite(q)) for q in est.values())
    assert set(est) <= infos


def test_dropout_stops_estimates_and_controller_holds_then_resumes(run):
    est = _series(run["bag"], topics.ESTIMATE)
    assert not [t for t in est if 3.0 <= t < 3.5]
    assert [t for t in est if 3.5 <= t < 3.7]  # estimates resume by themselves
    cmd = _series(run["bag"], topics.JOINT_COMMANDS)
    held = np.array([q for t, q in cmd.items() if 3.1 <= t < 3.49])
    assert len(held) > 30 and np.all(
        held == held[0]
    )  # hold at the last good estimate, no extrapolation
    moving = np.array([q for t, q in cmd.items() if 3.6 <= t < 3.9])
    assert np.max(np.abs(moving - moving[0])) > 1e-3  # tracking again


def test_closed_loop_tracks_the_reference(run):
    tr = run["metrics"]["tracking"]
    assert max(tr["joint_rmse_deg"]) < 5.0, tr
