"""Camera models (ROS-free): every distortion model against OpenCV's projection, the ROS
calibration file, CameraInfo both ways, and rendering through a lens then undistorting the
tracked corners: the estimate as exact as a pinhole camera's."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from visarm_core.lens import MODELS, Lens, LensError, load_calibration
from visarm_core.sim_camera import LensRender

K = np.array([[420.0, 0, 322.5], [0, 418.0, 238.0], [0, 0, 1]])
P = np.c_[np.array([[400.0, 0, 320.0], [0, 400.0, 240.0], [0, 0, 1]]), np.zeros(3)]
D = {
    "plumb_bob": [-0.25, 0.06, 0.0005, -0.0004, 0.0],
    "rational_polynomial": [-0.2, 0.03, 0.001, 0.0005, 0.0, 0.01, 0.002, 0.0],
    "equidistant": [0.05, -0.01, 0.002, -0.0005],
}
CAL = """image_width: 640
image_height: 480
camera_name: cam0
camera_matrix: {rows: 3, cols: 3, data: [420.0, 0, 322.5, 0, 418.0, 238.0, 0, 0, 1]}
distortion_model: MODEL
distortion_coefficients: {rows: 1, cols: N, data: COEFFS}
rectification_matrix: {rows: 3, cols: 3, data: [1, 0, 0, 0, 1, 0, 0, 0, 1]}
projection_matrix: {rows: 3, cols: 4, data: [400.0, 0, 320.0, 0, 0, 400.0, 240.0, 0, 0, 0, 1, 0]}
"""


def _cal(tmp_path, model="plumb_bob", coeffs=None):
    c = D[model] if coeffs is None else coeffs
    text = CAL.replace("MODEL", model).replace("COEFFS", str(list(c))).replace("N", str(len(c)))
    p = tmp_path / f"{model}.yaml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("model", sorted(MODELS))
def test_each_model_projects_as_opencv_and_undistorts_back(model):
    lens = Lens(640, 480, K, model, np.array(D[model]), P)
    rng = np.random.default_rng(1)
    pts = np.c_[rng.uniform(-0.6, 0.6, (200, 2)), np.ones(200)] * rng.uniform(0.5, 3, (200, 1))
    zero = np.zeros(3)
    if model == "equidistant":
        ref = cv2.fisheye.projectPoints(pts.reshape(-1, 1, 3), zero, zero, K, lens.D)[0]
    else:
        ref = cv2.projectPoints(pts, zero, zero, K, lens.D)[0]
    uv = lens.project(pts)
    assert np.abs(uv - ref.reshape(-1, 2)).max() < 1e-9
    assert np.abs(lens.rays(uv) - pts[:, :2] / pts[:, 2:]).max() < 1e-9
    ideal = (pts[:, :2] / pts[:, 2:]) * np.diag(P)[:2] + P[:2, 2]
    assert np.abs(lens.undistort(uv) - ideal).max() < 1e-6  # in P's pinhole camera


def test_the_calibration_file_and_its_errors(tmp_path):
    lens = load_calibration(_cal(tmp_path))
    assert (lens.width, lens.height, lens.model) == (640, 480, "plumb_bob")
    assert np.allclose(lens.K, K) and np.allclose(lens.P, P) and lens.distorted
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        CAL.replace("MODEL", "kannala_brandt").replace("COEFFS", "[0]").replace("N", "1")
    )
    with pytest.raises(LensError, match="unknown distortion_model 'kannala_brandt'"):
        load_calibration(bad)
    with pytest.raises(LensError, match="plumb_bob takes 5 coefficients, got 4"):
        load_calibration(_cal(tmp_path, "plumb_bob", [0.1, 0, 0, 0]))
    p = tmp_path / "nosize.yaml"
    p.write_text(CAL.replace("image_width: 640\n", ""))
    with pytest.raises(LensError, match="image_width and image_height"):
        load_calibration(p)


def test_a_scenario_camera_takes_its_lens_from_the_file(tmp_path):
    from visarm_core.scenario import ScenarioError, load_scenario

    _cal(tmp_path)
    scen = tmp_path / "s.yaml"
    cam = "{name: cam0, position: [1, 1.5, 1.1], look_at: [0.25, 0, 0.6], calibration_file: %s}"
    scen.write_text(f"name: s\nrobot: iiwa\nduration_s: 1\ncameras: [{cam % 'plumb_bob.yaml'}]\n")
    c = load_scenario(scen).cameras[0]
    assert c.calibration_file == str(tmp_path / "plumb_bob.yaml")  # relative to the scenario
    assert (c.width, c.height) == (640, 480)
    assert abs(c.fov_deg - np.degrees(2 * np.arctan(240 / 400))) < 1e-9  # P's
    scen.write_text(scen.read_text().replace("calibration_file", "width: 800, calibration_file"))
    with pytest.raises(ScenarioError, match="width: 800 differs from the calibration file's 640"):
        load_scenario(scen)


def test_camera_info_carries_the_lens_both_ways():
    from visarm_ros.convert import camera_info_of, ideal_info, lens_of

    lens = Lens(640, 480, K, "equidistant", np.array(D["equidistant"]), P)
    info = camera_info_of(lens, 1.5, "cam0_optical")
    back = lens_of(info)
    assert back.model == "equidistant" and np.allclose(back.D, lens.D)
    assert np.allclose(back.K, K) and np.allclose(back.P, P)
    flat = lens_of(ideal_info(info, lens.ideal_K))
    assert not flat.distorted and np.allclose(flat.K, P[:, :3])
    assert lens_of(info, rectified=True).undistort(np.array([[10.0, 20.0]]))[0].tolist() == [
        10.0,
        20.0,
    ]


@pytest.fixture(scope="module")
def rendered():
    """A frame of the iiwa at home through a strongly distorted lens (k1 = -0.25)."""
    from visarm_core.camera import PinholeCamera
    from visarm_core.robots import deg_to_q, get_robot
    from visarm_core.scenario import validate_scenario
    from visarm_core.sim_world import World

    s = validate_scenario({"name": "l", "robot": "iiwa", "duration_s": 1.0})
    lens = Lens(640, 480, K, "plumb_bob", np.array(D["plumb_bob"]), P)
    world = World(s, markers=True, renderer="auto")
    cam = PinholeCamera.from_scenario(s.cameras[0])
    q = deg_to_q(get_robot("iiwa"), s.home_deg)
    world.set_joint_positions(q)
    img = LensRender.for_renderer(lens, cam.T_world_cam, world.renderer_name)(world)
    world.close()
    return s, lens, cam, q, img


def test_the_lens_canvas_fits_the_renderer_and_blanks_the_folded_field():
    from visarm_core.sim_world import EGL_MAX_SIZE

    strong = Lens(640, 480, K, "plumb_bob", np.array([-0.25, 0, 0, 0, 0]), P)
    for renderer in ("egl", "tiny"):
        r = LensRender.for_renderer(strong, np.eye(4), renderer)
        assert 0.5 < r.valid.mean() < 1.0  # k1 alone folds back in the image's corners
        if renderer == "egl":
            assert r.canvas.width <= EGL_MAX_SIZE[0] and r.canvas.height <= EGL_MAX_SIZE[1]
    tiny = LensRender(strong, np.eye(4), max_size=(320, 240))
    assert tiny.canvas.width <= 320 and tiny.canvas.height <= 240
    assert LensRender(Lens(640, 480, K, "", np.zeros(0), P), np.eye(4)).valid.all()


def test_the_predicted_box_through_a_lens_holds_what_the_whole_image_shows(rendered):
    """With a prediction, the tracker's box comes from the plates projected through the lens
    (not its ideal pinhole camera): the markers and corners the whole distorted image gives."""
    from visarm_core.estimation import MarkerModel
    from visarm_core.model import RobotModel
    from visarm_core.robots import get_robot
    from visarm_core.tracking import MarkerTracker

    s, lens, cam, q, img = rendered
    mm = MarkerModel(RobotModel(get_robot("iiwa")), s.markers)
    T = np.linalg.inv(cam.T_world_cam)
    pred = {i: T @ T_bm for i, T_bm in mm.marker_poses(q).items()}
    sizes = {m.id: m.size_m for m in s.markers}
    whole = MarkerTracker(s.marker_dictionary, sizes, None, lens=lens, roi=False).detect(img)
    tracker = MarkerTracker(s.marker_dictionary, sizes, None, lens=lens)
    boxed = tracker.detect(img, pred)
    assert tracker.roi_frames == 1 and len(whole) >= 4
    assert set(boxed) == set(whole)
    diff = max(np.abs(boxed[i].corners - whole[i].corners).max() for i in whole)
    assert diff < 1e-3, diff


def test_corners_tracked_through_a_lens_land_where_the_ideal_camera_sees_them(rendered):
    from visarm_core.estimation import MarkerModel
    from visarm_core.model import RobotModel
    from visarm_core.robots import get_robot
    from visarm_core.tracking import MarkerTracker

    s, lens, cam, q, img = rendered
    mm = MarkerModel(RobotModel(get_robot("iiwa")), s.markers)
    T = np.linalg.inv(cam.T_world_cam)
    sizes = {m.id: m.size_m for m in s.markers}
    err = {}
    for name, tracker in (
        ("lens", MarkerTracker(s.marker_dictionary, sizes, None, lens=lens)),
        ("ignored", MarkerTracker(s.marker_dictionary, sizes, lens.K)),
    ):
        det = tracker.detect(img)
        assert len(det) >= 4
        e = []
        for i, d in det.items():
            pc = mm.corners_and_jacobian(q, [i])[0] @ T[:3, :3].T + T[:3, 3]
            ideal = (pc[:, :2] / pc[:, 2:]) * np.diag(P)[:2] + P[:2, 2]
            e.append(d.corners - ideal)
        err[name] = np.abs(np.concatenate(e)).max()
        if name == "lens":  # no shift either (a resampled canvas moved every corner 0.5 px)
            assert np.abs(np.concatenate(e).mean(0)).max() < 0.1, np.concatenate(e).mean(0)
    assert err["lens"] < 0.5, err  # sub-pixel in the ideal camera
    assert err["ignored"] > 2.0, err  # what a pinhole model would have believed


def test_the_estimate_through_a_distorted_lens_is_as_exact_as_a_pinholes():
    """Home views calibrate the camera, then a moved pose is estimated — all through a k1 =
    -0.25 lens, rendered, tracked (corners undistorted into P) and estimated in P."""
    from visarm_core.camera import PinholeCamera
    from visarm_core.pipeline import PipelineParams, View, pipeline_from_params
    from visarm_core.robots import deg_to_q, get_robot
    from visarm_core.scenario import validate_scenario
    from visarm_core.sim_world import World
    from visarm_core.tracking import MarkerTracker

    s = validate_scenario({"name": "l", "robot": "iiwa", "duration_s": 5.0})
    spec = get_robot("iiwa")
    lens = Lens(640, 480, K, "plumb_bob", np.array(D["plumb_bob"]), P)
    world = World(s, markers=True, renderer="auto")
    cam = PinholeCamera.from_scenario(s.cameras[0])
    render = LensRender.for_renderer(lens, cam.T_world_cam, world.renderer_name)
    tracker = MarkerTracker(
        s.marker_dictionary, {m.id: m.size_m for m in s.markers}, None, lens=lens
    )
    pipe = pipeline_from_params(s, PipelineParams(refine_frames=0))
    home = deg_to_q(spec, s.home_deg)
    moved = home + np.radians([8, -5, 4, 6, -5, 7, 10])
    e = None
    try:
        for k in range(24):  # 0.8 s at 30 Hz: home for the hold, then the moved pose
            q = home if k / 30 < s.home_hold_s else moved
            world.set_joint_positions(q)
            det = tracker.detect(render(world))
            e = pipe.add_frame(
                k / 30, {"cam0": View(tracker.K, {i: d.corners for i, d in det.items()})}
            )
    finally:
        world.close()
    assert pipe.calibrated and e is not None
    assert np.degrees(np.abs(e.q - moved)).max() < 0.5, np.degrees(e.q - moved)


def test_stretch_is_how_much_undistortion_magnifies_a_pixel():
    strong = Lens(640, 480, K, "plumb_bob", np.array([-0.25, 0, 0, 0, 0]), P)
    Kp = strong.ideal_K
    centre, edge = Kp[:2, 2], Kp[:2, 2] + [0.9 * Kp[0, 0], 0.0]
    s = strong.stretch(np.array([centre, edge]))
    assert abs(s[0] - Kp[0, 0] / K[0, 0]) < 0.01  # at the axis: only P's scale over K's
    # off the axis: the radial derivative of the undistortion, 1 / (1 - 3 * 0.25 * r^2)
    r = 0.9
    assert abs(s[1] - (Kp[0, 0] / K[0, 0]) / (1 - 0.75 * r**2)) < 0.05, s
    flat = Lens.pinhole(K, 640, 480)
    assert flat.stretch(np.array([centre, edge])).tolist() == [1.0, 1.0]
