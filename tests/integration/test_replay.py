"""Offline replay of the shipped sample bag, and bad bags."""
import json

import pytest

from .graph import ROOT, visarm

pytestmark = pytest.mark.integration
SAMPLE = ROOT / "bags" / "sample.mcap"


def test_replay_reproduces_the_live_run(tmp_path):
    r = visarm("replay", SAMPLE, "--metrics", tmp_path / "m.json", "--plots", tmp_path / "plots", timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    live = json.loads((ROOT / "bags" / "sample_metrics.json").read_text())["estimation"]
    off = json.loads((tmp_path / "m.json").read_text())["estimation"]
    assert off["frames_with_estimate"] == live["frames_with_estimate"]
    for a, b in zip(off["joint_rmse_deg"], live["joint_rmse_deg"]):
        assert abs(a - b) < 0.05
    assert (tmp_path / "plots" / "joints.png").stat().st_size > 1000
    assert (tmp_path / "plots" / "error.png").stat().st_size > 1000


@pytest.mark.parametrize("kind", ["missing", "not_mcap", "truncated"])
def test_bad_bags_give_a_clear_error(tmp_path, kind):
    p = tmp_path / "x.mcap"
    if kind == "not_mcap":
        p.write_text("this is not a bag")
    elif kind == "truncated":
        p.write_bytes(SAMPLE.read_bytes()[: SAMPLE.stat().st_size // 3])
    r = visarm("replay", p, timeout=120)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "Traceback" not in r.stderr and str(p.name) in r.stderr
