"""Any arm, any view: a full graph run on the Panda (robot file + advisor layout) and the iiwa
from a camera placed where the old single-view layout saw nothing at home."""

import json

import pytest
import yaml

from .graph import ROOT, visarm

pytestmark = pytest.mark.integration
SCEN = ROOT / "config" / "scenarios"


def _run(tmp_path, scenario, duration):
    m = tmp_path / "m.json"
    r = visarm("run", scenario, "--duration", duration, "--metrics", m, "--quiet", timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    return json.loads(m.read_text()), r


def test_panda_full_graph_estimates_and_controls(tmp_path):
    m, r = _run(tmp_path, SCEN / "panda_wave.yaml", 4)
    e = m["estimation"]
    assert m["robot"] == "panda"
    assert e["frames_with_estimate"] >= 0.9 * e["frames"], e
    assert max(e["joint_rmse_deg"]) < 1.5, e["joint_rmse_deg"]
    assert max(m["tracking"]["joint_rmse_deg"]) < 3.0, m[
        "tracking"
    ]  # kinematic control on the estimates
    assert "WARNING" not in r.stdout


def test_camera_behind_the_arm(tmp_path):
    """Behind and to the other side of the arm: the single-view layout saw 0 plates at home
    here."""
    s = yaml.safe_load((SCEN / "default.yaml").read_text())
    s["cameras"][0].update(position=[-1.4, -0.9, 1.4], look_at=[0.25, 0.0, 0.6])
    p = tmp_path / "behind.yaml"
    p.write_text(yaml.safe_dump(s))
    m, r = _run(tmp_path, p, 4)
    e = m["estimation"]
    assert e["frames_with_estimate"] >= 0.95 * (e["frames"] - 16), e  # all but the home-hold views
    assert max(e["joint_rmse_deg"]) < 2.0, e["joint_rmse_deg"]
    assert e["lost_s"] < 0.2, e


def test_blind_camera_is_reported_once_and_in_the_summary(tmp_path):
    s = yaml.safe_load((SCEN / "default.yaml").read_text())
    s["markers"] = str(ROOT / "config" / "markers" / "iiwa_single_view.yaml")
    s["cameras"][0].update(position=[-1.6, 0.3, 1.2], look_at=[0.25, 0.0, 0.6])
    p = tmp_path / "blind.yaml"
    p.write_text(yaml.safe_dump(s))
    r = visarm("check", p)
    assert (
        r.returncode == 0
        and "cannot calibrate" in r.stdout
        and "visarm markers suggest" in r.stdout
    ), r.stdout
    m, r = _run(tmp_path, p, 2)
    assert r.stderr.count("cannot calibrate") == 1, r.stderr  # predicted once before the run
    assert "no estimate at all" in r.stdout, r.stdout
    assert m["estimation"]["frames_with_estimate"] == 0
