"""Marker layouts: candidates stand off the real geometry, the greedy choice, the prediction
against a measured run, and the markers verbs."""

import numpy as np
import pybullet as pb
import pytest

from visarm_core import layout as L
from visarm_core.model import RobotModel
from visarm_core.scenario import validate_scenario
from visarm_core.sim_world import World


@pytest.fixture(scope="module")
def iiwa_world():
    w = World(validate_scenario({"name": "t", "robot": "iiwa", "duration_s": 2.0}))
    yield w
    w.close()


def test_candidates_stand_off_the_link_geometry(iiwa_world):
    w = iiwa_world
    cands = L.link_candidates(w, "lbr_iiwa_link_4", 0.08, "DICT_4X4_50")
    assert len(cands) >= 24
    T_link = w.link_pose("lbr_iiwa_link_4")
    for c in cands:
        T = T_link @ c.T
        h = 0.08 * 8 / 6 / 2
        for u, v in ((0, 0), (-h, -h), (h, -h), (h, h), (-h, h)):
            p = T[:3, 3] + u * T[:3, 0] + v * T[:3, 1]
            # nothing of the robot between the plate and 1 cm below it (the standoff is >= 1.5 cm)
            hit = pb.rayTest(p.tolist(), (p - 0.01 * T[:3, 2]).tolist(), physicsClientId=w.cid)[0]
            assert hit[0] == -1, (c.link, c.angle, (u, v))
            assert c.T[:3, 2] @ c.T[:3, 0] == pytest.approx(0, abs=1e-9)  # a proper frame


def test_flange_plates_face_along_the_axis(iiwa_world):
    """Link 7's candidates include plates facing along its axis on radial brackets (a camera
    looking down the flange sees them where the collar's plates are edge-on), clear of the link."""
    w = iiwa_world
    cands = L.link_candidates(w, "lbr_iiwa_link_7", 0.08, "DICT_4X4_50")
    T_link = w.link_pose("lbr_iiwa_link_7")
    axis = np.asarray(pb.getJointInfo(w.robot, w.link_index["lbr_iiwa_link_7"])[13])
    along = [c for c in cands if abs(c.T[:3, 2] @ axis) > 0.9]
    assert {np.sign(c.T[:3, 2] @ axis) for c in along} == {-1.0, 1.0}
    for c in along:
        T = T_link @ c.T
        p = T[:3, 3]
        hit = pb.rayTest(p.tolist(), (p - 0.01 * T[:3, 2]).tolist(), physicsClientId=w.cid)[0]
        assert hit[0] == -1


def test_a_plate_in_front_hides_the_one_behind(iiwa_world):
    """Plates occlude one another: with the front plate chosen, the camera no longer counts the
    plate behind it, in the prediction and in the greedy choice."""
    w = iiwa_world
    a = L.link_candidates(w, "lbr_iiwa_link_4", 0.08, "DICT_4X4_50")[0]
    T = w.link_pose(a.link) @ a.T
    front = T.copy()
    front[:3, 3] += 0.05 * T[:3, 2]  # 5 cm in front of a, facing the same way, on the next link
    b = L.Candidate("lbr_iiwa_link_5", np.linalg.inv(w.link_pose("lbr_iiwa_link_5")) @ front, 0.08)
    cam = {
        "name": "c",
        "position": (T[:3, 3] + 1.5 * T[:3, 2]).tolist(),
        "look_at": T[:3, 3].tolist(),
    }
    from visarm_core.scenario import validate_scenario as vs

    cams = vs({"name": "t", "robot": "iiwa", "duration_s": 1.0, "cameras": [cam]}).cameras
    q = np.array([pb.getJointState(w.robot, j)[0] for j in w.joints])[None]
    table = L.InfoTable(w, [a, b], cams, q)
    assert table.seen[0, 0].all()  # each alone is in view
    assert table.occluded_by(1)[0, 0, 0] and not table.occluded_by(0)[0, 0, 1]
    assert table.predict([0]).home_visible[0] == 1
    steps = L.greedy(table, [a, b], 2)
    assert sorted(steps[-1]) == [0, 1]
    assert table.predict(steps[-1]).home_visible[0] == 1  # b hides a once both are on
    assert np.allclose(table.predict([0, 1]).sigma, table.predict([1]).sigma)


def test_overlapping_plates_are_detected():
    a = L.Candidate("l", np.eye(4), 0.08)
    b = L.Candidate("l", np.eye(4), 0.08)
    b.T[:3, 3] = [0.05, 0, 0]
    c = L.Candidate("l", np.eye(4), 0.08)
    c.T[:3, 3] = [0.2, 0, 0]
    assert L.plates_overlap(a, b) and not L.plates_overlap(a, c)
    assert not L.plates_overlap(a, L.Candidate("other", b.T, 0.08))


def test_greedy_layout_observes_every_joint_from_any_camera():
    s = validate_scenario({"name": "p", "robot": "planar3", "duration_s": 2.0})
    w = World(s)
    try:
        model = RobotModel(w.spec)
        poses = L.random_poses(w.spec, s.home_deg, 6, 20, 0)
        cams = L.shell_cameras(
            model, poses[0], 6, 0, r_min=3.0, r_max=4.0, elev_deg=(40, 85), poses=poses
        )
        plates = L.candidates(w, 0.08, "DICT_4X4_50")
        table = L.InfoTable(w, plates, cams, poses)
    finally:
        w.close()
    steps = L.greedy(table, plates, 8)
    worst = [L.objective(table.predict(st)) for st in steps]
    assert all(b <= a + 1e-12 for a, b in zip(worst, worst[1:]))  # never worse with a plate more
    final = table.predict(steps[-1])
    assert np.degrees(final.worst()).max() < 1.0, np.degrees(final.sigma)
    assert (final.home_visible >= 3).all()
    chosen = [plates[k] for k in steps[-1]]
    assert not any(L.plates_overlap(a, b) for i, a in enumerate(chosen) for b in chosen[i + 1 :])


def test_prediction_within_a_factor_of_a_measured_run():
    """The advisor's predicted 1-sigma against the estimator's RMSE on real renders (noisy, the
    default layout, a camera on the shell), on the joints the trajectory moves."""
    from visarm_bench import estimation as B
    from visarm_core.robots import get_robot
    from visarm_core.scenario import as_dict

    spec = get_robot("iiwa")
    cams = [
        as_dict(c) for c in L.shell_cameras(RobotModel(spec), np.radians(spec.home_deg), 1, 123)
    ]
    tr = {"name": "m", "amplitude_deg": [15, 10, 0, 15, 15, 0, 20], "period_s": 4.0}
    s = B.scenario_for(tr, 2.0, 1, "noisy", cameras=cams)
    data = B.render_and_track(s, seed=5)
    meas = np.array(
        B.estimate_all(s, data, B.perturbed_markers(s.markers, 0.002, 6), ("reprojection",))[
            "reprojection"
        ]["joint_rmse_deg"]
    )
    pred = np.array(B.predicted_sigma_deg(s, data))
    moving = np.array(tr["amplitude_deg"]) > 0
    ratio = meas[moving] / pred[moving]
    # the error a calibration leaves is one random draw of the plates' mounting errors, the
    # prediction its 1-sigma: the typical joint within 2x, none beyond 5x
    assert 0.5 < np.median(ratio) < 2.0, (meas, pred)
    assert np.all((ratio > 1 / 5) & (ratio < 5)), (meas, pred)


def test_markers_print_and_check(tmp_path):
    from visarm_bringup.cli import main

    layout = tmp_path / "l.yaml"
    layout.write_text(
        "markers:\n- {id: 0, link: planar_link_1, size_m: 0.08, xyz: [0.5, 0, "
        "0.06]}\n"
        "- {id: 1, link: planar_link_2, size_m: 0.08, xyz: [0.5, 0, 0.06]}\n"
        "- {id: 2, link: planar_link_3, size_m: 0.08, xyz: [0.5, 0, 0.06]}\n"
    )
    pdf = tmp_path / "plates.pdf"
    assert main(["markers", "print", str(layout), "--out", str(pdf)]) == 0
    assert pdf.read_bytes()[:4] == b"%PDF"
    scen = tmp_path / "s.yaml"
    scen.write_text("name: s\nrobot: planar3\nduration_s: 2\n")
    assert (
        main(
            ["markers", "check", str(layout), "--scenario", str(scen), "--png-dir", str(tmp_path)]
        )
        == 0
    )
    assert (tmp_path / "l_cam0_home.png").stat().st_size > 1000
    assert main(["markers", "check", str(tmp_path / "missing.yaml"), "--scenario", str(scen)]) == 2


def test_markers_suggest_adds_floor_plates_for_a_cold_start(tmp_path):
    """``--floor-plates``: the arm's plates, then a ring on the floor (link base) with the next
    ids; the written layout loads as a scenario's markers and recalls how it was made."""
    from visarm_bringup.cli import main

    out = tmp_path / "l.yaml"
    args = ["markers", "suggest", "planar3", "--count", "3", "--out", str(out)]
    assert main(args + ["--shell-count", "4", "--poses", "2", "--floor-plates", "4"]) == 0
    s = validate_scenario(
        {"name": "f", "robot": "planar3", "duration_s": 1.0, "markers": str(out)}
    )
    assert [m.id for m in s.markers] == list(range(7))
    assert [m.link for m in s.markers[3:]] == ["base"] * 4
    assert {m.size_m for m in s.markers[3:]} == {0.12}
    assert "--floor-plates 4" in out.read_text().splitlines()[0]
    assert main(args + ["--floor-plates", "40"]) == 2


def test_twin_plates_decide_the_kinematic_twins(iiwa_world):
    """A view with plates only on the flange cannot tell the iiwa from its roll-pitch-roll
    twins (``decided_frac`` 0); the greedy's twin plates (``decide_from``) raise the share of
    views that can, which the sigma objective alone does not aim at."""
    w = iiwa_world
    spec = w.spec
    model = RobotModel(spec)
    poses = L.random_poses(spec, spec.home_deg, 3, 20, 0)
    cams = L.shell_cameras(model, poses[0], 6, 0, poses=poses)
    plates = [
        c
        for link in ("lbr_iiwa_link_1", "lbr_iiwa_link_3", "lbr_iiwa_link_5", "lbr_iiwa_link_7")
        for c in L.link_candidates(w, link, 0.08, "DICT_4X4_50")
    ]
    table = L.InfoTable(w, plates, cams, poses)
    flange = [k for k, c in enumerate(plates) if c.link == "lbr_iiwa_link_7"]
    assert np.all(table.predict(flange).decided_frac == 0)
    plain = L.greedy(table, plates, 6)[-1]
    table.blocked[:] = False  # the greedy marks the views its plates hide: start again
    twins = L.greedy(table, plates, 6, decide_from=3)[-1]
    assert plain[:3] == twins[:3]  # the first plates are the accuracy's
    d_plain, d_twins = (table.predict(c).decided_frac.mean() for c in (plain, twins))
    assert d_twins > d_plain and d_twins >= 0.5, (d_plain, d_twins)
