"""Cold start (ROS-free): extrinsics from base plates, the joints from one view with no prior,
and "not converged" — never a wrong answer — when the view cannot decide."""

from __future__ import annotations

import numpy as np
import pytest

from visarm_core.camera import PinholeCamera
from visarm_core.cold_start import (
    ArmGeometry,
    base_extrinsic,
    base_plate_ids,
    expected_plates,
    flips,
    halton,
    solve_joints,
    twin_closure,
    twin_triples,
)
from visarm_core.estimation import MarkerModel, Observation, project
from visarm_core.layout import base_plates
from visarm_core.model import RobotModel
from visarm_core.robots import get_robot
from visarm_core.scenario import validate_scenario
from visarm_core.sim_world import World

SPEC = get_robot("iiwa")


@pytest.fixture(scope="module")
def cell():
    s = validate_scenario({"name": "t", "robot": "iiwa", "duration_s": 1.0})
    w = World(s, markers=False)
    extra = base_plates(w, 4, 0.08, s.marker_dictionary, max(m.id for m in s.markers) + 1)
    w.close()
    s = s.replace(markers=list(s.markers) + extra)
    mm = MarkerModel(RobotModel(SPEC), s.markers)
    cam = PinholeCamera.from_scenario(s.cameras[0])
    return s, mm, cam, np.linalg.inv(cam.T_world_cam), [m.id for m in extra]


def _view(mm, cam, T, q, ids):
    """Exact corners of the plates ``ids`` facing the camera."""
    P, _ = mm.corners_and_jacobian(q, ids)
    pc = (P @ T[:3, :3].T + T[:3, 3]).reshape(len(ids), 4, 3)
    n = np.cross(pc[:, 1] - pc[:, 0], pc[:, 3] - pc[:, 0])
    facing = np.sum(n * pc.mean(1), 1) > 0  # n = -z of the plate: its face toward the camera
    uv = project(cam.K, T, P)[0].reshape(len(ids), 4, 2)
    return {i: uv[k] for k, i in enumerate(ids) if facing[k] and np.all(pc[k, :, 2] > 0.1)}


def test_base_plates_ring_the_base_and_give_the_extrinsic_at_any_pose(cell):
    s, mm, cam, T, base = cell
    assert len(base) == 4 and all(mm.depends[i] == 0 for i in base)
    q = np.radians([60, -40, 30, 70, -20, 40, 10])
    T_est, rms, n = base_extrinsic(mm, SPEC.base_link, cam.K, _view(mm, cam, T, q, mm.ids))
    assert n >= 1 and rms < 0.1
    assert np.abs(T_est - T).max() < 1e-6
    with pytest.raises(ValueError, match="no base plate visible"):
        base_extrinsic(mm, SPEC.base_link, cam.K, {})


def test_floor_plates_ring_the_base_facing_up_and_out_and_give_the_extrinsic():
    """The floor ring: plates on the base's plane, clear of its footprint, facing up and away
    from the arm; from them alone (the arm anywhere) the camera's extrinsic."""
    from visarm_core.layout import floor_plates
    from visarm_core.transforms import make_T

    s = validate_scenario({"name": "t", "robot": "iiwa", "duration_s": 1.0})
    w = World(s, markers=False)
    ring = floor_plates(w, 6, 0.12, 60)
    w.close()
    assert [m.id for m in ring] == list(range(60, 66)) and {m.link for m in ring} == {"base"}
    for m in ring:
        T = make_T(m.xyz, m.rpy)
        radial = T[:2, 3] / np.linalg.norm(T[:2, 3])
        assert abs(T[2, 3] - 0.01) < 1e-9 and 0.2 < np.linalg.norm(T[:2, 3]) < 0.6
        assert T[2, 2] > 0.9 and T[:2, 2] @ radial > 0.2  # up, leaning away from the arm
    s = s.replace(markers=list(s.markers) + ring)
    mm = MarkerModel(RobotModel(SPEC), s.markers)
    cam = PinholeCamera.from_scenario(s.cameras[0])
    T = np.linalg.inv(cam.T_world_cam)
    view = _view(mm, cam, T, np.zeros(7), [m.id for m in ring])
    T_est, rms, n = base_extrinsic(mm, SPEC.base_link, cam.K, view)
    assert n >= 3 and rms < 0.1 and np.abs(T_est - T).max() < 1e-6


def test_the_shipped_cold_start_layout_carries_its_floor_ring():
    """``iiwa_cold_start.yaml``: the twins' layout kept as mounted (ids and poses), plates added,
    a floor ring of its own; its ids need the 100-marker dictionary, and without it the
    scenario says so."""
    from visarm_core.paths import config_dir
    from visarm_core.scenario import ScenarioError

    d = {"name": "t", "robot": "iiwa", "duration_s": 1.0}
    path = str(config_dir() / "markers" / "iiwa_cold_start.yaml")
    cold = validate_scenario({**d, "markers": path, "marker_dictionary": "DICT_4X4_100"})
    twins = validate_scenario({**d, "markers": str(config_dir() / "markers" / "iiwa_twins.yaml")})
    assert cold.markers[: len(twins.markers)] == twins.markers
    base = [m for m in cold.markers if m.link == "base"]
    assert len(base) == 6 and len(cold.markers) == 54
    mm = MarkerModel(RobotModel(SPEC), cold.markers)
    assert sorted(base_plate_ids(mm, SPEC.base_link)) == [m.id for m in base]
    with pytest.raises(ScenarioError, match="DICT_4X4_100"):
        validate_scenario({**d, "markers": path})


def test_joints_from_one_view_with_every_plate_seen(cell):
    s, mm, cam, T, base = cell
    q = np.radians([30, 35, -20, -70, 25, 60, -40])
    P, _ = mm.corners_and_jacobian(q, mm.ids)  # every plate seen: a view that decides
    corners = dict(zip(mm.ids, project(cam.K, T, P)[0].reshape(len(mm.ids), 4, 2)))
    r = solve_joints(mm, [Observation("cam0", cam.K, T, corners)], SPEC.lower, SPEC.upper)
    assert r.converged, r.reason
    assert np.degrees(np.abs(r.q - q)).max() < 0.01


def test_an_answer_the_view_pins_down_loosely_is_not_converged(cell, monkeypatch):
    import visarm_core.cold_start as cold_start

    s, mm, cam, T, base = cell
    q = np.radians([30, 35, -20, -70, 25, 60, -40])
    P, _ = mm.corners_and_jacobian(q, mm.ids)
    o = Observation("cam0", cam.K, T, dict(zip(mm.ids, project(cam.K, T, P)[0].reshape(-1, 4, 2))))
    r = solve_joints(mm, [o], SPEC.lower, SPEC.upper)
    assert r.converged, r.reason
    # the same fit, with every joint asked to be known from the view better than it is
    monkeypatch.setattr(cold_start, "CONVERGED_STD_DEG", 1e-3)
    r = solve_joints(mm, [o], SPEC.lower, SPEC.upper)
    assert not r.converged and "known only to" in r.reason, r.reason


def test_a_view_that_cannot_decide_is_not_converged(cell):
    s, mm, cam, T, base = cell
    q = np.radians([30, 35, -20, -70, 25, 60, -40])
    wrist = [i for i in mm.ids if mm.depends[i] >= 6]  # only plates on links 6 and 7
    P, _ = mm.corners_and_jacobian(q, wrist)
    corners = dict(zip(wrist, project(cam.K, T, P)[0].reshape(len(wrist), 4, 2)))
    r = solve_joints(mm, [Observation("cam0", cam.K, T, corners)], SPEC.lower, SPEC.upper)
    assert not r.converged and r.reason != "converged"


def _elbow_twin_hidden(mm, cam, T, geometry, rng):
    """A seeded pose whose view fits its elbow twin (``q3 + pi, -q4, q5 + pi``) exactly (no
    plate of links 3 and 4 in it, none of them plain to see at the pose), while the twin would
    show one of them plainly: ``(q, its view as an Observation)``."""
    deciders = {i for i in mm.ids if mm.depends[i] in (3, 4)}
    for _ in range(300):
        q = rng.uniform(SPEC.lower, SPEC.upper) * 0.9
        x = q.copy()
        x[2], x[3], x[4] = q[2] - np.sign(q[2]) * np.pi, -q[3], q[4] - np.sign(q[4]) * np.pi
        view = {i: c for i, c in _view(mm, cam, T, q, mm.ids).items() if i not in deciders}
        o = Observation("cam0", cam.K, T, view, size=(cam.width, cam.height))
        plain = expected_plates(mm, geometry, o, q)
        if (
            len(view) >= 8
            and not plain - set(view)
            and expected_plates(mm, geometry, o, x) & (deciders)
        ):
            return q, o
    raise AssertionError("no such pose in 300 draws")


def test_a_twin_that_would_show_plates_the_view_lacks_is_ruled_out(cell):
    s, mm, cam, T, base = cell
    geometry = ArmGeometry(mm)
    q, o = _elbow_twin_hidden(mm, cam, T, geometry, np.random.default_rng(0))
    # the corners alone cannot tell the pose from its twin
    r = solve_joints(mm, [o], SPEC.lower, SPEC.upper)
    assert not r.converged and r.reason.startswith("ambiguous"), r.reason
    # what the view does not show can: the twin would show a plate of link 3 or 4 plainly
    r = solve_joints(mm, [o], SPEC.lower, SPEC.upper, geometry=geometry)
    assert r.converged and r.ruled_out >= 1, r.reason
    assert np.degrees(np.abs(r.q - q)).max() < 0.01
    # a plate every candidate would show, missing from the view, decides nothing: not converged
    lost = max(expected_plates(mm, geometry, o, q) & set(base_plate_ids(mm, SPEC.base_link)))
    o.corners = {i: c for i, c in o.corners.items() if i != lost}
    r = solve_joints(mm, [o], SPEC.lower, SPEC.upper, geometry=geometry)
    assert not r.converged and r.reason.startswith("ambiguous"), r.reason


def test_the_plates_named_plain_to_see_are_detected_in_real_renders():
    """:func:`expected_plates` against the real renderer and detector (noisy): every plate it
    names at a pose is detected there (the plates around them, the arm's links in the way, the
    image border and the size taken into account) — and it names some."""
    from visarm_core.camera import PixelNoise
    from visarm_core.layout import floor_plates
    from visarm_core.scenario import dictionary_size
    from visarm_core.tracking import MarkerTracker

    s = validate_scenario({"name": "t", "robot": "iiwa", "duration_s": 1.0})
    probe = World(s, markers=False)
    extra = floor_plates(probe, 6, 0.12, max(m.id for m in s.markers) + 1)
    probe.close()
    s = s.replace(markers=list(s.markers) + extra)
    if max(m.id for m in s.markers) >= dictionary_size(s.marker_dictionary):
        s = s.replace(marker_dictionary="DICT_4X4_100")
    world = World(s, markers=True, renderer="auto")
    cam = PinholeCamera.from_scenario(s.cameras[0])
    K = cam.K_rendered(world.renderer_name)
    mm = MarkerModel(RobotModel(SPEC), s.markers)
    geometry, T = ArmGeometry(mm), np.linalg.inv(cam.T_world_cam)
    tracker = MarkerTracker(s.marker_dictionary, {m.id: m.size_m for m in s.markers}, K)
    rng, named = np.random.default_rng(3), 0
    try:
        for k in range(12):
            q = rng.uniform(SPEC.lower, SPEC.upper) * 0.8
            world.set_joint_positions(q)
            seen = tracker.detect(PixelNoise(2.0, np.random.default_rng(k))(world.render(cam)))
            o = Observation("cam0", K, T, {}, size=(cam.width, cam.height))
            plain = expected_plates(mm, geometry, o, q)
            assert plain <= set(seen), (k, sorted(plain - set(seen)))
            named += len(plain - set(base_plate_ids(mm, SPEC.base_link)))
    finally:
        world.close()
    assert named >= 3  # plates on the arm among them, not only the floor's


def test_the_twin_closure_reaches_twins_of_twins():
    model = RobotModel(SPEC)
    q = np.radians([10, 30, -20, -70, 25, 60, -40])
    once = flips(q, SPEC.lower, SPEC.upper, twin_triples(model))
    every = twin_closure([q], SPEC.lower, SPEC.upper, twin_triples(model), np.radians(3.0))
    assert len(every) > len(once)
    ee = model.ee_position(q)
    assert all(np.linalg.norm(model.ee_position(t) - ee) < 1e-9 for t in every)
    assert all(np.all((t >= SPEC.lower) & (t <= SPEC.upper)) for t in every)


def test_kinematic_twins_keep_the_links_after_the_triple():
    model = RobotModel(SPEC)
    q = np.radians([10, 30, -20, -70, 25, 60, -40])
    twins = flips(q, SPEC.lower, SPEC.upper)
    assert twins and all(np.all((t >= SPEC.lower) & (t <= SPEC.upper)) for t in twins)
    ee = model.ee_position(q)
    # the iiwa's roll-pitch-roll triples: a flip leaves the end effector where it was
    assert any(np.linalg.norm(model.ee_position(t) - ee) < 1e-9 for t in twins)
    # only the true triples: every such twin keeps the end effector, and fewer are tried
    q = np.radians([10, -70, -20, 80, 25, 60, -40])  # q2, q4 + 180 within their limits
    real, every = (
        flips(q, SPEC.lower, SPEC.upper, twin_triples(model)),
        flips(q, SPEC.lower, SPEC.upper),
    )
    ee = model.ee_position(q)
    assert real and len(real) < len(every)
    assert all(np.linalg.norm(model.ee_position(t) - ee) < 1e-9 for t in real)


def test_halton_points_fill_the_unit_cube():
    h = halton(64, 7, seed=1)
    assert h.shape == (64, 7) and h.min() >= 0 and h.max() < 1
    assert np.all(np.abs(h.mean(0) - 0.5) < 0.1)


def test_the_pipeline_starts_cold_away_from_home(cell):
    from visarm_core.pipeline import PipelineParams, View, pipeline_from_params

    s, mm, cam, T, base = cell
    q = np.radians([30, 35, -20, -70, 25, 60, -40])  # nowhere near home
    P, _ = mm.corners_and_jacobian(q, mm.ids)
    view = View(cam.K, dict(zip(mm.ids, project(cam.K, T, P)[0].reshape(len(mm.ids), 4, 2))))
    pipe = pipeline_from_params(s, PipelineParams())
    e = pipe.add_frame(1.8e9, {"cam0": view})  # the first frame: extrinsic and joints
    assert pipe.calibrated and e is not None
    assert np.degrees(np.abs(e.q - q)).max() < 0.05
    log = " ".join(t for _, t in pipe.pop_log())
    assert "base plate" in log and "cold start" in log
    # that first estimate is the search's own verified fit, and the filter goes on from it (its
    # first update would count the placement prior, wide before any refinement, and move off)
    seen = [Observation("cam0", cam.K, pipe.T["cam0"], view.corners)]
    fit = solve_joints(pipe.mm, seen, SPEC.lower, SPEC.upper, q_home=pipe.q_home)
    assert np.array_equal(e.q, fit.q) and np.array_equal(pipe.est.filter.x[: len(q)], fit.q)
    home = pipeline_from_params(s, PipelineParams(cold_start="never"))
    assert home.add_frame(0.0, {"cam0": view}) is None and not home.calibrated  # home hold


def test_twin_triples_are_the_roll_pitch_roll_triples():
    """The iiwa's shoulder, elbow and wrist are roll-pitch-roll triples (their flips keep every
    later link in place); the Panda's elbow and wrist are offset (only its shoulder is one); a
    planar arm has none. The deciders of a triple are the plates on the links it moves."""
    from visarm_core.cold_start import twin_deciders, twin_triples

    model = RobotModel(SPEC)
    assert twin_triples(model) == [0, 2, 4]
    assert twin_triples(RobotModel(get_robot("panda"))) == [0]
    assert twin_triples(RobotModel(get_robot("planar3"))) == []
    s = validate_scenario({"name": "t", "robot": "iiwa", "duration_s": 1.0})
    mm = MarkerModel(model, s.markers)
    dec = twin_deciders(mm, [0, 2, 4])
    links = [{s.markers[k].link for k in np.flatnonzero(row)} for row in dec]
    assert links == [
        {"lbr_iiwa_link_1", "lbr_iiwa_link_2"},
        {"lbr_iiwa_link_3", "lbr_iiwa_link_4"},
        {"lbr_iiwa_link_5", "lbr_iiwa_link_6"},
    ]


def test_seeds_from_a_plate_pose_put_its_link_where_the_view_says(cell):
    """The plate seen furthest down the arm gives its link's pose by PnP; the seeds are joint
    configurations that put that link there (one of them, with exact corners, to the mm)."""
    from visarm_core.cold_start import link_pose_seeds

    s, mm, cam, T, base = cell
    q = np.radians([-60, 50, 40, -80, 30, -45, 70])
    corners = _view(mm, cam, T, q, mm.ids)
    obs = [Observation("cam0", cam.K, T, corners)]
    seeds = link_pose_seeds(mm, obs, SPEC.lower, SPEC.upper)
    deepest = max((i for i in corners if mm.depends[i] > 0), key=lambda i: mm.depends[i])
    link = mm.link[deepest]
    model = RobotModel(SPEC)
    truth = model.frame_pose(q, link)
    err = [np.linalg.norm(model.frame_pose(x, link)[:3, 3] - truth[:3, 3]) for x in seeds]
    assert len(seeds) >= 2 and min(err) < 1e-3, err
    assert np.all((seeds >= SPEC.lower) & (seeds <= SPEC.upper))
    only_base = [Observation("cam0", cam.K, T, {i: corners[i] for i in base if i in corners})]
    assert link_pose_seeds(mm, only_base, SPEC.lower, SPEC.upper).shape == (0, SPEC.n)


def test_seeds_chained_down_the_arm_fix_every_joint_before_each_seen_link(cell):
    """Each seen link's plate pose fixes the joints before it in turn: with exact corners one
    chained seed is the pose itself, elbow included (the deepest link's pose alone leaves a
    redundant arm's self-motion free)."""
    from visarm_core.cold_start import CHAIN_KEEP, chain_seeds

    s, mm, cam, T, base = cell
    q = np.radians([-60, 50, 40, -80, 30, -45, 70])
    corners = _view(mm, cam, T, q, mm.ids)
    assert len({mm.depends[i] for i in corners} - {0}) >= 3  # several links seen
    obs = [Observation("cam0", cam.K, T, corners)]
    seeds = chain_seeds(mm, obs, SPEC.lower, SPEC.upper)
    assert 1 <= len(seeds) <= CHAIN_KEEP
    assert np.all((seeds >= SPEC.lower) & (seeds <= SPEC.upper))
    deepest = max(mm.depends[i] for i in corners)
    err = np.degrees(np.abs(seeds[:, :deepest] - q[:deepest])).max(1)
    assert err.min() < 0.5, err
    only_base = [Observation("cam0", cam.K, T, {i: corners[i] for i in base if i in corners})]
    assert chain_seeds(mm, only_base, SPEC.lower, SPEC.upper).shape == (0, SPEC.n)
