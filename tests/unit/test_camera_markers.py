"""Rendering and markers: every configured marker is found by OpenCV where the model says."""
import cv2
import numpy as np
import pytest

from visarm_core import markers as mk
from visarm_core.camera import PinholeCamera
from visarm_core.scenario import load_scenario, validate_scenario
from visarm_core.sim_world import World
from tests.conftest import SCENARIOS


def _detect(img, dict_name):
    det = cv2.aruco.ArucoDetector(mk.dictionary(dict_name), cv2.aruco.DetectorParameters())
    corners, ids, _ = det.detectMarkers(cv2.cvtColor(img, cv2.COLOR_RGB2GRAY))
    return {} if ids is None else {int(i): c[0] for i, c in zip(ids.ravel(), corners)}


@pytest.mark.parametrize("path", [p for p in SCENARIOS if p.stem in ("default", "wall_planar3", "base_shake")],
                         ids=lambda p: p.stem)
def test_every_marker_detected_at_home_where_projected(path):
    s = load_scenario(path)
    w = World(s, markers=True, renderer="tiny")
    try:
        for k, c in enumerate(s["cameras"]):
            cam = PinholeCamera.from_scenario(c)
            found = _detect(w.render(cam), s["marker_dictionary"])
            if k == 0:  # the main camera sees every marker at home; others see most of them
                assert set(found) == {m["id"] for m in s["markers"]}, f"camera {c['name']}"
            else:
                assert len(found) >= 4 and set(found) <= {m["id"] for m in s["markers"]}, f"camera {c['name']}"
            for m in [m for m in s["markers"] if m["id"] in found]:
                T = w.marker_pose(m["id"])
                pts = mk.corners_local(m["size_m"]) @ T[:3, :3].T + T[:3, 3]
                # corner order and position agree with the model (texture orientation, intrinsics)
                assert np.max(np.abs(cam.project(pts) - found[m["id"]])) < 2.0
    finally:
        w.close()


def test_projection_matches_opengl_matrices():
    s = validate_scenario({"name": "t", "robot": "iiwa", "duration_s": 1.0})
    cam = PinholeCamera.from_scenario(s["cameras"][0])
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
