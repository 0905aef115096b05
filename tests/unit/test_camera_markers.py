"""Rendering and markers: the markers a camera should see are found by OpenCV where the model
says."""

import cv2
import numpy as np
import pytest

from tests.conftest import SCENARIOS
from visarm_core import markers as mk
from visarm_core.camera import PinholeCamera
from visarm_core.scenario import load_scenario, validate_scenario
from visarm_core.sim_world import World


def _detect(img, dict_name):
    det = cv2.aruco.ArucoDetector(mk.dictionary(dict_name), cv2.aruco.DetectorParameters())
    corners, ids, _ = det.detectMarkers(cv2.cvtColor(img, cv2.COLOR_RGB2GRAY))
    return {} if ids is None else {int(i): c[0] for i, c in zip(ids.ravel(), corners)}


@pytest.mark.parametrize(
    "path",
    [p for p in SCENARIOS if p.stem in ("default", "wall_planar3", "base_shake")],
    ids=lambda p: p.stem,
)
def test_every_marker_detected_at_home_where_projected(path):
    from visarm_core.layout import predict_layout

    s = load_scenario(path)
    _, table = predict_layout(s, poses=np.radians([s.home_deg]))
    ids = [m.id for m in s.markers]
    w = World(s, markers=True, renderer="tiny")
    try:
        for k, c in enumerate(s.cameras):
            cam = PinholeCamera.from_scenario(c)
            found = _detect(w.render(cam), s.marker_dictionary)
            # collars: a camera sees the plates facing it (the advisor's visibility model says
            # which)
            expected = {ids[j] for j in np.flatnonzero(table.seen[k, 0])}
            assert set(found) <= set(ids) and len(found) >= min(4, len(ids)), f"camera {c['name']}"
            assert len(expected & set(found)) >= 0.8 * len(expected), (
                c.name,
                sorted(expected),
                sorted(found),
            )
            for m in [m for m in s.markers if m.id in found]:
                T = w.marker_pose(m.id)
                pts = mk.corners_local(m.size_m) @ T[:3, :3].T + T[:3, 3]
                # corner order and position agree with the model (texture orientation,
                # intrinsics); raw corners, no subpixel refinement: 2 px + 10 % of the side
                uv = cam.project(pts)
                side = np.min(np.linalg.norm(uv - np.roll(uv, 1, axis=0), axis=1))
                assert np.max(np.abs(uv - found[m.id])) < 2.0 + 0.1 * side
    finally:
        w.close()


def test_projection_matches_opengl_matrices():
    s = validate_scenario({"name": "t", "robot": "iiwa", "duration_s": 1.0})
    cam = PinholeCamera.from_scenario(s.cameras[0])
    V = np.array(cam.gl_view_matrix()).reshape(4, 4).T
    P = np.array(cam.gl_projection_matrix()).reshape(4, 4).T
    rng = np.random.default_rng(3)
    pts = rng.uniform([-0.3, -0.3, 0.2], [0.6, 0.3, 1.0], (20, 3))
    clip = (P @ V @ np.c_[pts, np.ones(len(pts))].T).T
    ndc = clip[:, :2] / clip[:, 3:4]
    u = (ndc[:, 0] + 1) / 2 * cam.width - 0.5
    v = (1 - ndc[:, 1]) / 2 * cam.height - 0.5
    np.testing.assert_allclose(cam.project(pts), np.c_[u, v], atol=1e-6)


def test_marker_texture_decodes_to_its_id():
    for i in (0, 7, 42):
        tex = mk.marker_texture("DICT_4X4_50", i, px_per_cell=8)
        assert list(_detect(tex, "DICT_4X4_50")) == [i]


def _synthetic_marker(corners: np.ndarray, size=(120, 120), ss=8, noise=0.0, seed=0) -> np.ndarray:
    """A marker (id 3) warped onto ``corners`` [px] of a grey image, area-sampled ``ss`` x
    ``ss``."""
    tex = cv2.cvtColor(mk.marker_texture("DICT_4X4_50", 3, px_per_cell=16), cv2.COLOR_RGB2GRAY)
    cell = 16  # the black square spans [cell, 7 cell] of the 8-cell plate
    src = np.float32([[cell, cell], [7 * cell, cell], [7 * cell, 7 * cell], [cell, 7 * cell]])
    # supersampled: pixel centre (u, v) of the output covers [(u - 0.5) ss, (u + 0.5) ss)
    dst = np.float32((corners + 0.5) * ss - 0.5)
    H = cv2.getPerspectiveTransform(src - 0.5, dst)  # texture pixel centres at integers
    big = cv2.warpPerspective(
        tex, H, (size[0] * ss, size[1] * ss), flags=cv2.INTER_LINEAR, borderValue=150
    )
    img = big.reshape(size[1], ss, size[0], ss).mean((1, 3))
    img = img + noise * np.random.default_rng(seed).standard_normal(img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


@pytest.mark.parametrize("noise", [0.0, 2.0])
def test_edge_fit_corners_are_subpixel_exact(noise):
    from visarm_core.tracking import MarkerTracker, refine_corners_by_edges

    rng = np.random.default_rng(5)
    errs_edge, errs_cv = [], []
    for _ in range(10):
        c0 = rng.uniform(45, 55, 2)
        a, side = rng.uniform(0, np.pi / 2), rng.uniform(18, 26)
        R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        sq = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * side / 2
        true = c0 + sq @ R.T + rng.normal(0, 0.4, (4, 2))  # a little perspective
        img = _synthetic_marker(true, noise=noise, seed=int(rng.integers(1000)))
        for refinement, errs in (("edges", errs_edge), ("subpix", errs_cv)):
            det = MarkerTracker(
                "DICT_4X4_50", {3: 0.08}, np.eye(3), corner_refinement=refinement
            ).detect(img)
            assert 3 in det
            errs.append(np.linalg.norm(det[3].corners - true, axis=1))
    rms_edge, rms_cv = (float(np.sqrt(np.mean(np.square(e)))) for e in (errs_edge, errs_cv))
    assert rms_edge < 0.08, rms_edge
    assert rms_edge < 0.5 * rms_cv, (rms_edge, rms_cv)
    # too small to fit: the detector's corners come back unchanged, flagged
    tiny = np.array([[[10, 10], [15, 10], [15, 15], [10, 15]]], float)
    out, ok = refine_corners_by_edges(np.zeros((40, 40), np.uint8), tiny)
    assert not ok[0] and np.array_equal(out, tiny)


def test_edge_fit_corners_of_an_oblique_blurred_plate_stay_subpixel():
    """A plate seen at about 65 deg (squashed to 0.4 across one side) and blurred by 0.7 px (a
    render's texture filtering, a lens's defocus): each edge's profile spans 0.6 of a cell
    across it, where the cell is measured along the edge's normal. Sized by the edge's own
    length the profiles reached the data cells and the link beyond the quiet zone, and their
    blurred steps pulled the corners 0.06-0.09 px RMS here (seeded, 2 px pixel noise)."""
    from visarm_core.tracking import MarkerTracker

    rng = np.random.default_rng(5)
    errs = []
    for _ in range(40):
        c0 = rng.uniform(55, 65, 2)
        a, side = rng.uniform(0, np.pi / 2), rng.uniform(30, 40)
        R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        sq = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * [1.0, 0.4] * side / 2
        true = c0 + sq @ R.T + rng.normal(0, 0.3, (4, 2))
        img = cv2.GaussianBlur(_synthetic_marker(true).astype(np.float32), (0, 0), 0.7)
        img = np.clip(img + 2.0 * rng.standard_normal(img.shape), 0, 255).astype(np.uint8)
        det = MarkerTracker("DICT_4X4_50", {3: 0.08}, np.eye(3)).detect(img)
        if 3 in det:
            errs.append(np.linalg.norm(det[3].corners - true, axis=1))
    assert len(errs) >= 35
    rms = float(np.sqrt(np.mean(np.square(errs))))
    assert rms < 0.045, rms


def test_edge_fit_corrects_a_detector_corner_off_along_an_acute_corners_bisector():
    """A plate seen obliquely is a parallelogram whose edges meet at 25 deg, where the detector's
    corner is least sure along its edges: 4.5 px along one is 1.9 px from the other. The fit
    finds the true corner and must not refuse it as a fit gone astray: a 3 px limit on the
    corner's move refused it and gave back the detector's (in a run, a one-frame jump of the
    estimate; seeded turns and scales, 2 px noise)."""
    from visarm_core.tracking import refine_corners_by_edges

    rng = np.random.default_rng(7)
    for _ in range(8):
        # a parallelogram like the iiwa's flange plate seen from in front: sides (59, 31) and
        # (50, 2.5) px, 25 deg apart, turned and scaled a little
        a = rng.uniform(-0.3, 0.3)
        R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]) * rng.uniform(0.9, 1.1)
        e1, e2 = R @ [59.0, 31.0], R @ [-50.0, -2.5]
        true = np.array([90.0, 45.0]) - (e1 + e2) / 2 + np.array([[0, 0], e1, e1 + e2, e2])
        img = _synthetic_marker(true, size=(180, 110), noise=2.0, seed=int(rng.integers(1000)))
        k = int(rng.integers(4))  # corners of 25 or 155 deg
        along = true[(k + 1) % 4] - true[k]
        quad = true.copy()
        quad[k] += 4.5 * along / np.linalg.norm(along)  # the detector's, off along an edge
        out, ok = refine_corners_by_edges(img, quad[None])
        assert ok[0]
        assert np.abs(out[0] - true).max() < 0.3, np.abs(out[0] - true).max()


def test_the_edge_fits_closed_form_line_direction_is_eighs():
    """The line direction of an edge fit, the square root of sum(w z^2) of its centred points
    as complex numbers, is the principal eigenvector of their 2 x 2 scatter by numpy's eigh, up
    to sign (seeded random, thin and round scatters, exact degenerate ones)."""
    from visarm_core.tracking import principal_direction

    rng = np.random.default_rng(11)
    A = rng.normal(size=(500, 2, 2)) * rng.uniform(1e-3, 10, (500, 1, 1))
    C = A @ np.swapaxes(A, 1, 2)
    C[:5] = [np.diag([2.0, 1.0]), np.diag([1.0, 2.0]), np.diag([0.0, 3.0]), np.eye(2), 0 * C[0]]
    u = principal_direction((C[:, 0, 0] - C[:, 1, 1]) + 2j * C[:, 0, 1])
    v = np.stack([u.real, u.imag], 1)
    ref = np.linalg.eigh(C)[1][..., 1]
    assert np.allclose(np.abs(u), 1.0)
    distinct = np.abs(np.diff(np.linalg.eigvalsh(C), axis=1))[:, 0] > 1e-9
    assert np.allclose(np.abs(np.sum(v * ref, 1))[distinct], 1.0, atol=1e-9)
    assert u[3] == 1j and u[4] == 1j


def test_bad_corner_refinement_is_a_clear_error():
    from visarm_core.tracking import MarkerTracker

    with pytest.raises(ValueError, match="corner_refinement must be one of edges, subpix"):
        MarkerTracker("DICT_4X4_50", {3: 0.08}, np.eye(3), corner_refinement="bogus")


def test_annotation_draws_on_a_copy_and_the_skeleton_projects_the_links():
    from visarm_core.camera import PinholeCamera
    from visarm_core.model import RobotModel
    from visarm_core.robots import get_robot
    from visarm_core.scenario import CameraConfig
    from visarm_core.tracking import annotate, skeleton_px

    model = RobotModel(get_robot("iiwa"))
    cam = PinholeCamera.from_scenario(
        CameraConfig(
            name="c", position=[1.0, 1.5, 1.1], look_at=[0.25, 0.0, 0.6], width=320, height=240
        )
    )
    q = np.radians([0, 20, 0, -60, 0, 50, 0])
    uv = skeleton_px(model, q, np.linalg.inv(cam.T_world_cam), cam.K)
    links = [model.frame_pose(q, n)[:3, 3] for n in model.spec.link_names]
    assert np.allclose(uv, cam.project(np.array(links)))
    assert uv.shape == (7, 2) and np.all((uv > 0) & (uv < [320, 240]))
    rgb = np.zeros((240, 320, 3), np.uint8)
    out = annotate(rgb, {}, cam.K, {}, uv)
    assert not rgb.any() and out[..., 1].any()  # the skeleton drawn, the input untouched


def test_pixel_noise_is_gaussian_seeded_and_new_each_frame():
    from visarm_core.camera import PixelNoise

    img = np.full((120, 160, 3), 128, np.uint8)
    a = PixelNoise(2.0, np.random.default_rng(7))
    f1, f2 = a(img).astype(float) - 128, a(img).astype(float) - 128
    assert abs(f1.std() - 2.0) < 0.05 and abs(f1.mean()) < 0.02
    assert np.corrcoef(f1.ravel(), f2.ravel())[0, 1] < 0.05  # a new draw each frame
    b = PixelNoise(2.0, np.random.default_rng(7))
    assert np.array_equal(b(img).astype(float) - 128, f1)  # same seed, same frames
    assert PixelNoise(0.0, np.random.default_rng(7))(img) is img
    dark = PixelNoise(50.0, np.random.default_rng(1))(np.zeros_like(img))
    assert dark.dtype == np.uint8 and dark.min() == 0 and dark.max() > 100  # saturated, no wrap


def test_the_egl_render_has_no_shadow_pass_as_asked():
    """render() asks for no shadows; the EGL plugin's shadow-map flag is found and cleared, so
    switching it back on changes the image (shadows), and off again restores it exactly."""
    import pkgutil

    from visarm_core import egl_plugin

    loader = pkgutil.get_loader("eglRenderer")
    assert loader is not None, "PyBullet's EGL plugin ships with the pybullet wheel"
    path = loader.get_filename()
    assert egl_plugin.elf_symbol(path, egl_plugin.SYMBOL)[1] == 1  # a bool in the file
    assert egl_plugin.elf_symbol(path, b"no_such_symbol_anywhere") is None
    s = load_scenario(SCENARIOS[0].parent / "default.yaml")
    w = World(s, markers=True, renderer="egl")
    try:
        cam = PinholeCamera.from_scenario(s.cameras[0])
        assert w.egl_shadows_off and egl_plugin.shadow_pass(path) is False
        plain = w.render(cam)
        assert egl_plugin.set_shadow_pass(path, True) and egl_plugin.shadow_pass(path)
        shaded = w.render(cam)
        assert egl_plugin.set_shadow_pass(path, False)
        again = w.render(cam)
    finally:
        egl_plugin.set_shadow_pass(path, False)
        w.close()
    changed = np.abs(shaded.astype(int) - plain.astype(int)).max(axis=2) > 10
    assert 1e-4 < changed.mean() < 0.1, changed.mean()  # the arm's shadows, nothing else
    assert np.array_equal(plain, again)


def test_detection_in_the_predicted_box_finds_what_the_whole_image_shows():
    """With a prediction the tracker detects in the box the predicted plates span: over a
    seeded motion of the default scenario it finds the markers the whole image shows, at the
    same corners (the detector's borderline candidates aside), in a box smaller than the image.
    A prediction that misses the arm falls back to the whole image at once, and every
    ROI_WHOLE_EVERY-th image is whole."""
    from visarm_core.estimation import MarkerModel
    from visarm_core.model import RobotModel
    from visarm_core.robots import get_robot
    from visarm_core.tracking import MarkerTracker, predicted_box
    from visarm_core.trajectory import make_trajectory

    s = load_scenario(next(p for p in SCENARIOS if p.name == "default.yaml"))
    world = World(s, markers=True, renderer="auto")
    cam = PinholeCamera.from_scenario(s.cameras[0])
    K = cam.K_rendered(world.renderer_name)
    sizes = {m.id: m.size_m for m in s.markers}
    mm = MarkerModel(RobotModel(get_robot(s.robot)), s.markers)
    T_cb = np.linalg.inv(cam.T_world_cam)  # the iiwa's base is the world's origin
    traj = make_trajectory(s)
    t = np.arange(0.0, 4.0, 0.1)
    try:
        imgs, qs = [], []
        for tk in t:
            qs.append(traj.sample(tk)[0])
            world.set_joint_positions(qs[-1])
            imgs.append(world.render(cam))
    finally:
        world.close()
    whole = MarkerTracker(s.marker_dictionary, sizes, K, roi=False)
    boxed = MarkerTracker(s.marker_dictionary, sizes, K)
    same, diffs, fractions = 0, [], []
    for k, img in enumerate(imgs):
        # the estimate of 0.1 s before: what the node has (the motion moves the plates)
        pred = {i: T_cb @ T for i, T in mm.marker_poses(qs[max(k - 1, 0)]).items()}
        a, b = whole.detect(img, pred), boxed.detect(img, pred)
        box = predicted_box(pred, sizes, K, img.shape[:2], 16.0)
        fractions.append((box[2] - box[0]) * (box[3] - box[1]) / (640 * 480))
        same += set(a) == set(b)
        diffs += [np.abs(a[i].corners - b[i].corners).max() for i in set(a) & set(b)]
    assert boxed.roi_frames >= len(imgs) - 2, (boxed.roi_frames, boxed.full_frames)
    assert max(fractions) < 0.5, max(fractions)
    assert same >= 0.9 * len(imgs), same
    assert np.median(diffs) < 1e-3 and np.percentile(diffs, 90) < 0.05, np.percentile(diffs, 90)

    # a prediction far from the arm (the plates 2 m to its side): the whole image at once
    lost = MarkerTracker(s.marker_dictionary, sizes, K)
    shift = np.eye(4)
    shift[0, 3] = 2.0
    far = {i: shift @ T for i, T in pred.items()}
    assert set(lost.detect(imgs[-1], far)) == set(whole.detect(imgs[-1])) != set()
    assert (lost.roi_frames, lost.full_frames) == (0, 1)
    # a box every image but each ROI_WHOLE_EVERY-th
    n = MarkerTracker.ROI_WHOLE_EVERY
    for _ in range(2 * n):
        lost.detect(imgs[-1], pred)
    assert lost.full_frames == 1 + 2, (lost.roi_frames, lost.full_frames)
