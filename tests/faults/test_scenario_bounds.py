"""What a scenario may ask is physically bounded: every refusal one line naming the key."""

from __future__ import annotations

import pytest

from visarm_core.scenario import ScenarioError, validate_scenario

CAM = {"name": "c", "position": [1.0, 1.5, 1.1], "look_at": [0.25, 0.0, 0.6]}


@pytest.mark.parametrize(
    "extra, key",
    [
        (
            {"trajectory": {"type": "sinusoid", "amplitude_deg": [1e6] + [0] * 6, "period_s": 2}},
            r"trajectory\.amplitude_deg\[0\]: home 0 \+- 1e\+06 leaves the joint limits",
        ),
        (
            {
                "trajectory": {
                    "type": "sinusoid",
                    "amplitude_deg": [0, 0, 0, 70, 0, 0, 0],
                    "period_s": 2,
                }
            },
            r"amplitude_deg\[3\]: home -60 \+- 70",
        ),
        (
            {
                "trajectory": {
                    "type": "waypoints",
                    "times_s": [0, 1],
                    "joints_deg": [[0] * 7, [0, 200, 0, 0, 0, 0, 0]],
                }
            },
            r"joints_deg\[1\]\[1\]: 200 outside the joint limits",
        ),
        (
            {
                "environment": {
                    "pushes": [{"time_s": 1, "link": "lbr_iiwa_link_7", "force_n": [1e12, 0, 0]}]
                }
            },
            r"pushes\[0\]\.force_n: more than 5000 N",
        ),
        (
            {
                "environment": {
                    "pushes": [
                        {
                            "time_s": 1,
                            "link": "lbr_iiwa_link_7",
                            "force_n": [10, 0, 0],
                            "duration_s": 1e6,
                        }
                    ]
                }
            },
            r"pushes\[0\]\.duration_s",
        ),
        (
            {"environment": {"base_motion": {"amplitude_m": [5, 0, 0], "frequency_hz": 1}}},
            r"base_motion\.amplitude_m\[0\]",
        ),
        (
            {"environment": {"base_motion": {"amplitude_m": [0.01, 0, 0], "frequency_hz": 1e3}}},
            r"base_motion\.frequency_hz",
        ),
        (
            {"cameras": [dict(CAM, name=f"c{i}") for i in range(10_000)]},
            r"cameras: 10000 cameras, at most 8",
        ),
        (
            {"cameras": [dict(CAM, width=4096, height=4096, rate_hz=200)]},
            r"cameras: 3355 Mpx/s in total",
        ),
    ],
)
def test_physical_bounds_are_one_line_naming_the_key(extra, key):
    with pytest.raises(ScenarioError, match=key) as e:
        validate_scenario({"name": "t", "robot": "iiwa", "duration_s": 2.0, **extra}, "s.yaml")
    assert "\n" not in str(e.value) and str(e.value).startswith("s.yaml: ")


def test_a_command_line_override_never_hides_an_invalid_file(tmp_path):
    """``visarm run --duration`` on a file whose own ``duration_s`` is invalid: refused, one
    line naming the key (the override used to replace it silently)."""
    import subprocess
    import sys

    import yaml

    from tests.conftest import ROOT

    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump({"name": "t", "robot": "iiwa", "duration_s": -5}))
    r = subprocess.run(
        [sys.executable, "-m", "visarm_bringup", "run", str(p), "--duration", "1"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    err = [x for x in r.stderr.splitlines() if x.strip() and "pybullet build time" not in x]
    assert r.returncode == 2 and len(err) == 1 and "duration_s: must be > 0" in err[0], r
