"""Benchmarks as data: every shipped experiment file loads against its runner, and a new one is
a YAML file; mistakes are one line naming the file and the key."""

import pytest

from visarm_bench import experiments as E


def test_every_shipped_experiment_loads():
    assert {"estimation", "contact", "constraints", "task", "control", "placements"} <= set(
        E.names()
    )
    for n in E.names():
        e = E.load(n)
        assert e.description and callable(e.runner), n


def test_a_new_benchmark_is_a_yaml_file(tmp_path):
    f = tmp_path / "my_placements.yaml"
    f.write_text("runner: estimation.run_placement_bench\nargs: {robots: [panda], cameras: [2]}\n")
    e = E.load(str(f), {"placements": 3})
    assert e.name == "my_placements" and e.args == {
        "robots": ["panda"],
        "cameras": [2],
        "placements": 3,
    }


@pytest.mark.parametrize(
    "text, msg",
    [
        ("runner: estimation.nope\n", "no function 'nope' in visarm_bench.estimation"),
        ("runner: nothing\n", "runner: expected 'module.function'"),
        ("runner: contact.run_contact_bench\nargs: {speed: 2}\n", r"argument\(s\) \['speed'\]"),
        ("runner: contact.run_contact_bench\nrunnr: x\n", r"unknown key\(s\) \['runnr'\]"),
        ("- a\n- b\n", "expected a mapping"),
    ],
)
def test_bad_experiment_files_are_one_line(tmp_path, text, msg):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(E.ExperimentError, match=msg):
        E.load(str(f))


def test_unknown_name_lists_the_shipped_ones():
    with pytest.raises(E.ExperimentError, match="shipped: advisor, constraints, contact"):
        E.load("bogus")


def test_imaging_profiles_from_the_command_line(tmp_path):
    """``visarm bench estimation --imaging NAME`` runs the imaging experiment's profiles; an
    unknown one is named with the known ones; a profile becomes the cameras' keys."""
    import argparse

    from visarm_bench.imaging import camera_with, run_imaging_bench
    from visarm_bringup.verb import bench

    parser = argparse.ArgumentParser()
    bench.add_parser(parser.add_subparsers())
    a = parser.parse_args(["bench", "estimation", "--imaging", "realistic,blur"])
    assert bench.overrides_of(a)["sections"] == ["realistic", "blur"]
    exp = E.load("imaging", bench.overrides_of(a))
    assert {"realistic", "blur", "distortion"} <= set(exp.args["profiles"])
    with pytest.raises(ValueError, match="unknown imaging profile.*known: ideal"):
        run_imaging_bench(True, None, None, exp.args["profiles"], ["nope"])
    c = camera_with(
        {"name": "cam0", "position": [1, 1, 1], "look_at": [0, 0, 0]},
        exp.args["profiles"]["realistic"],
        tmp_path,
    )
    assert c["readout_s"] == 0.02 and c["imaging"]["jpeg_quality"] == 85 and "k1" not in c
    from visarm_core.lens import load_calibration

    lens = load_calibration(c["calibration_file"])
    assert lens.model == "plumb_bob" and lens.D[0] == -0.25 and lens.width == 640
