"""Scenario files: validation, defaults and the error messages."""

import dataclasses

import pytest
import yaml

from tests.conftest import SCENARIOS
from visarm_core.scenario import (
    CONTROLLER_MODES,
    CameraConfig,
    ControllerConfig,
    EnvironmentConfig,
    MarkerConfig,
    Scenario,
    ScenarioError,
    as_dict,
    keys,
    load_scenario,
    read_section,
    validate_scenario,
)

BASE = {"name": "t", "robot": "iiwa", "duration_s": 1.0}


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_shipped_scenarios_validate(path):
    s = load_scenario(path)
    assert s.name and s.cameras and s.markers
    # typed all the way down, and the plain mapping validates back to the same scenario
    assert isinstance(s.controller, ControllerConfig) and isinstance(s.cameras[0], CameraConfig)
    assert validate_scenario(as_dict(s), str(path)) == s


def test_defaults_filled():
    s = validate_scenario(dict(BASE))
    assert s.seed == 0 and len(s.home_deg) == 7
    assert s.controller.mode == "open_loop" and s.trajectory.type == "hold"
    assert s.environment == EnvironmentConfig(surfaces=[], brakes=[], pushes=[], base_motion=None)
    assert len(s.markers) >= 4 and s.cameras[0].rate_hz == 30.0
    assert s.exploration.repeat_after_s == 2.0 and s.cameras[0].dropouts == []


def test_scenario_objects_are_frozen_and_every_key_is_described():
    s = validate_scenario(dict(BASE))
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.controller.kp = 100.0
    for section in (Scenario, CameraConfig, MarkerConfig, ControllerConfig, EnvironmentConfig):
        for name, k in keys(section).items():
            assert k.description, f"{section.__name__}.{name} has no description"
    assert keys(CameraConfig)["rate_hz"].describe() == "frame rate [Hz]; range (0, 200]"
    assert keys(ControllerConfig)["mode"].choices == CONTROLLER_MODES


def test_a_section_reads_like_the_scenario_does():
    ctx = {"links": ["a", "b"]}
    m = read_section(
        MarkerConfig, "layout.yaml: markers[0]", {"id": 3, "link": "b", "size_m": 0.05}, ctx
    )
    assert m == MarkerConfig(id=3, link="b", size_m=0.05, xyz=[0.0] * 3, rpy=[0.0] * 3)
    for bad, pattern in (
        ({"id": 3, "link": "c", "size_m": 0.05}, r"markers\[0\]\.link: unknown link 'c'"),
        ({"id": 3, "link": "a", "size_m": 2}, r"markers\[0\]\.size_m: must be <= 1"),
        ({"id": "x", "link": "a", "size_m": 0.05}, r"markers\[0\]\.id: expected an integer"),
        ({"link": "a", "size_m": 0.05}, "missing required key 'id'"),
        ({"id": 1, "link": "a", "size_m": 0.05, "colour": 1}, "unknown key 'colour'"),
        ([1, 2], "expected a mapping, got list"),
    ):
        with pytest.raises(ScenarioError, match=pattern):
            read_section(MarkerConfig, "layout.yaml: markers[0]", bad, ctx)


def test_unknown_key_names_key_and_file(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump({**BASE, "camras": []}))
    with pytest.raises(ScenarioError, match=r"bad\.yaml.*unknown key 'camras'"):
        load_scenario(p)


@pytest.mark.parametrize(
    "patch, pattern",
    [
        ({"duration_s": None}, "missing required key 'duration_s'"),
        ({"robot": "ur5"}, "'ur5' is not one of iiwa, iiwa_wiper, panda, planar3"),
        ({"home_deg": [0, 0]}, r"home_deg: expected 7 numbers"),
        ({"home_deg": [0, 200, 0, 0, 0, 0, 0]}, r"home_deg\[1\].*outside the joint limits"),
        (
            {"cameras": [{"name": "Cam 0", "position": [1, 0, 0], "look_at": [0, 0, 0]}]},
            "must match",
        ),
        (
            {"cameras": [{"name": "c", "position": [1, 0, 0], "look_at": [0, 0, 0], "fps": 3}]},
            "unknown key 'fps'",
        ),
        (
            {"environment": {"brakes": [{"joint": 9, "angle_deg": 3}]}},
            r"brakes\[0\]\.joint: must be "
            r"in \[1, 7\]",
        ),
        (
            {"environment": {"pushes": [{"time_s": 1, "link": "nope", "force_n": [1, 0, 0]}]}},
            "unknown link 'nope'",
        ),
        (
            {"trajectory": {"type": "sinusoid", "amplitude_deg": [1] * 7}},
            "missing required key 'period_s'",
        ),
        ({"trajectory": {"type": "spiral"}}, "'spiral' is not one of"),
        ({"controller": {"mode": "magic"}}, "'magic' is not one of"),
        (
            {"markers": [{"id": 1, "link": "lbr_iiwa_link_2", "size_m": 0.08}] * 2},
            "duplicate marker ids",
        ),
        (
            {"markers": [{"id": 50, "link": "lbr_iiwa_link_2", "size_m": 0.08}]},
            r"id 50 is not in marker_dictionary DICT_4X4_50 \(ids 0-49\)",
        ),
        ({"duration_s": float("nan")}, "finite number"),
    ],
)
def test_errors_name_the_problem(patch, pattern):
    d = {**BASE, **patch}
    d = {k: v for k, v in d.items() if v is not None}
    with pytest.raises(ScenarioError, match=pattern):
        validate_scenario(d, "x.yaml")


def test_missing_and_non_yaml_files(tmp_path):
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario(tmp_path / "nope.yaml")
    p = tmp_path / "x.yaml"
    p.write_text("name: [unclosed")
    with pytest.raises(ScenarioError, match="not valid YAML"):
        load_scenario(p)


def test_overrides_are_validated(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(BASE))
    assert load_scenario(p, {"seed": 7}).seed == 7

    with pytest.raises(ScenarioError, match="duration_s"):
        load_scenario(p, {"duration_s": -1.0})
