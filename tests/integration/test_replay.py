"""Offline replay of the shipped sample bag, and bad bags."""

import json

import pytest

from .graph import ROOT, visarm

pytestmark = pytest.mark.integration
SAMPLE = ROOT / "bags" / "sample.mcap"


def test_replay_reproduces_the_live_run(tmp_path):
    r = visarm(
        "replay",
        SAMPLE,
        "--metrics",
        tmp_path / "m.json",
        "--plots",
        tmp_path / "plots",
        timeout=300,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    live_all = json.loads((ROOT / "bags" / "sample_metrics.json").read_text())
    off_all = json.loads((tmp_path / "m.json").read_text())
    live, off = live_all["estimation"], off_all["estimation"]
    assert off["frames_with_estimate"] == live["frames_with_estimate"]
    for a, b in zip(off["joint_rmse_deg"], live["joint_rmse_deg"]):
        assert abs(a - b) < 0.05
    # the contact detector replayed on the replayed estimates: the live run's events, to the frame
    assert off_all["contacts"]["events_s"] == live_all["contacts"]["events_s"] == [3.5]
    assert off_all["contacts"]["detections_s"] == live_all["contacts"]["detections_s"]
    assert off_all["contacts"]["detected"] == 1
    assert (
        off_all["parameters"]["state_estimator"]["method"] == "reprojection"
    )  # the live run's, from the bag
    for name in ("joints", "error", "contact"):
        assert (tmp_path / "plots" / f"{name}.png").stat().st_size > 1000


def test_replay_parameter_overrides(tmp_path):
    r = visarm(
        "replay",
        SAMPLE,
        "--set",
        "k_contact=1e6",
        "--set",
        "state_estimator.huber_px=3",
        "--metrics",
        tmp_path / "m.json",
        timeout=300,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    m = json.loads((tmp_path / "m.json").read_text())
    assert m["parameters"]["contact_detector"]["k_contact"] == 1e6
    assert m["parameters"]["state_estimator"]["huber_px"] == 3
    assert m["contacts"]["detections_s"] == []  # thresholds out of reach: nothing detected
    r = visarm("replay", SAMPLE, "--set", "no_such_param=1", timeout=120)
    assert (
        r.returncode == 2
        and "unknown parameter 'no_such_param'" in r.stderr
        and "Traceback" not in r.stderr
    )


@pytest.mark.parametrize("kind", ["missing", "not_mcap", "truncated", "no_images"])
def test_bad_bags_give_a_clear_error(tmp_path, kind):
    p = tmp_path / "x.mcap"
    if kind == "no_images":  # a complete bag, scenario attached, but no camera stream
        from visarm_core.bag import BagWriter, bag_attachment

        w = BagWriter(p, "zstd")
        w.attach("scenario.yaml", bag_attachment(SAMPLE, "scenario.yaml"), log_time_ns=0)
        w.add_topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray")
        w.close()
    elif kind == "not_mcap":
        p.write_text("this is not a bag")
    elif kind == "truncated":
        p.write_bytes(SAMPLE.read_bytes()[: SAMPLE.stat().st_size // 3])
    r = visarm("replay", p, timeout=120)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "Traceback" not in r.stderr and str(p.name) in r.stderr
    if kind == "no_images":
        assert "no camera images recorded" in r.stderr
