"""`visarm contact calibrate`: a live calibration motion, the thresholds file, and its use."""

import numpy as np
import pytest

from visarm_bringup.replay import contacts_from_bag
from visarm_core.contact import MotionThresholds
from visarm_core.robots import get_robot

from .graph import ROOT, visarm

pytestmark = pytest.mark.integration


def test_calibrate_runs_the_motion_and_writes_a_file_the_detector_uses(tmp_path):
    out = tmp_path / "cell.yaml"
    r = visarm(
        "contact", "calibrate", ROOT / "config" / "scenarios" / "push_protocol.yaml",
        "--duration", "6", "--seed", "3", "--out", out, "--keep", tmp_path / "run",
    )  # fmt: skip
    assert r.returncode == 0, r.stdout + r.stderr
    assert "calibration motion: 6 s" in r.stdout and f"wrote {out}" in r.stdout
    names = get_robot("iiwa").joint_names
    mt = MotionThresholds.load(out, names)
    assert mt.residual.shape == (7, 5) and (mt.residual >= 0).all() and mt.sheer.max() > 0
    bag = next((tmp_path / "run").glob("*.mcap"))
    # the run it learnt from raises nothing with the file; the same bag re-fitted gives the same
    m, series = contacts_from_bag(bag, {"thresholds_file": str(out)})
    assert m["false_positives"] == 0 and series["thresholds"] is not None
    again = tmp_path / "again.yaml"
    r = visarm("contact", "calibrate", "--bags", bag, "--out", again)
    assert r.returncode == 0, r.stderr
    assert np.allclose(MotionThresholds.load(again).residual, mt.residual)


def test_calibrate_refuses_bad_requests(tmp_path):
    r = visarm("contact", "calibrate", "--out", tmp_path / "x.yaml")
    assert r.returncode != 0 and "give a scenario" in r.stderr
    r = visarm("contact", "calibrate", "nope.yaml", "--out", tmp_path / "x.yaml")
    assert r.returncode != 0 and "nope.yaml" in r.stderr and not (tmp_path / "x.yaml").exists()
    (tmp_path / "junk.mcap").write_bytes(b"not a bag")
    r = visarm("contact", "calibrate", "--bags", tmp_path / "junk.mcap", "--out", tmp_path / "y")
    assert r.returncode != 0 and "junk.mcap" in r.stderr and not (tmp_path / "y").exists()
