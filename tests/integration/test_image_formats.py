"""A real marker_tracker reads what camera drivers send: the iiwa at home rendered once, sent
as rgb8 and in other ROS encodings (row padding included) on ``image_raw``, and as jpeg / png on
``image_raw/compressed`` (``image_transport: compressed``): the same plates are found in each."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from geometry_msgs.msg import PolygonStamped
from sensor_msgs.msg import CameraInfo, CompressedImage, Image

from tests.integration.graph import Graph
from visarm_core.camera import PinholeCamera
from visarm_core.scenario import validate_scenario
from visarm_core.sim_world import World
from visarm_ros import topics
from visarm_ros.convert import camera_info, stamp_ns, to_time

pytestmark = pytest.mark.integration
SCENARIO = {"name": "formats", "robot": "iiwa", "duration_s": 60.0}


@pytest.fixture(scope="module")
def frame():
    s = validate_scenario(SCENARIO)
    world = World(s, markers=True, renderer="auto")
    try:
        cam = PinholeCamera.from_scenario(s.cameras[0])
        return world.render(cam), cam.K_rendered(world.renderer_name)
    finally:
        world.close()


def _raw(rgb: np.ndarray, encoding: str) -> Image:
    """``rgb`` in ``encoding``, rows padded by 8 bytes."""
    if encoding == "bgra8":
        a = np.concatenate([rgb[:, :, ::-1], np.full_like(rgb[:, :, :1], 255)], axis=2)
    elif encoding == "mono16":
        a = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype("<u2") * 16  # a 12-bit sensor
    elif encoding == "bayer_rggb8":
        a = np.zeros(rgb.shape[:2], np.uint8)
        for (dy, dx), c in zip([(0, 0), (0, 1), (1, 0), (1, 1)], (0, 1, 1, 2)):
            a[dy::2, dx::2] = rgb[dy::2, dx::2, c]
    else:
        a = rgb
    rows = np.ascontiguousarray(a).reshape(a.shape[0], -1).view(np.uint8)
    data = np.zeros((rows.shape[0], rows.shape[1] + 8), np.uint8)
    data[:, : rows.shape[1]] = rows
    return Image(
        height=rgb.shape[0],
        width=rgb.shape[1],
        encoding=encoding,
        step=data.shape[1],
        data=data.tobytes(),
    )


def _compressed(rgb: np.ndarray, fmt: str) -> CompressedImage:
    ok, buf = cv2.imencode(".jpg" if fmt == "jpeg" else ".png", rgb[:, :, ::-1])
    return CompressedImage(format=fmt, data=buf.tobytes())


def _seen(graph: Graph, msgs: list, image_topic: str, image_type, K) -> dict:
    """Plates the tracker found in each message (sent until it answers: best effort)."""
    h, w = 480, 640  # the scenario's default camera
    pub_img = graph.node.create_publisher(image_type, image_topic, topics.SENSOR)
    pub_info = graph.node.create_publisher(
        CameraInfo, topics.camera_info_topic("cam0"), topics.SENSOR
    )
    answers = {}
    graph.node.create_subscription(
        PolygonStamped,
        topics.marker_corners_topic("cam0"),
        lambda m: answers.setdefault(
            stamp_ns(m.header.stamp), sum(p.z >= 0 for p in m.polygon.points[::4])
        ),
        topics.RELIABLE,
    )
    graph.start()
    out, t = {}, 1.0
    try:
        graph.spin_until(lambda: pub_img.get_subscription_count() > 0, 60, "the tracker")
        for name, msg in msgs:
            for _ in range(100):
                t += 0.05
                stamp = to_time(t)
                info = camera_info(K, w, h, t, "cam0_optical")
                msg.header.stamp, msg.header.frame_id = stamp, "cam0_optical"
                pub_info.publish(info)
                pub_img.publish(msg)
                for _ in range(10):
                    graph.executor.spin_once(timeout_sec=0.02)
                if stamp_ns(stamp) in answers:
                    out[name] = answers[stamp_ns(stamp)]
                    break
        logs = graph.logs()
    finally:
        graph.stop()
    return out, logs


def test_every_encoding_shows_the_same_plates(tmp_path, frame):
    rgb, K = frame
    encodings = ["rgb8", "bgra8", "mono16", "bayer_rggb8"]
    g = Graph(tmp_path, SCENARIO, {"marker_tracker": {"lockstep": False}})
    seen, logs = _seen(
        g, [(e, _raw(rgb, e)) for e in encodings], topics.image_topic("cam0"), Image, K
    )
    assert set(seen) == set(encodings), (seen, logs[-3000:])
    assert seen["rgb8"] >= 4, seen
    for e in encodings:
        # bilinear demosaicing (image_proc's default) halves the colour resolution: the
        # smallest plates go first (this view: 4 of rgb8's 6; OpenCV's VNG reads 5 for 4 ms)
        assert seen[e] >= seen["rgb8"] - (2 if e.startswith("bayer") else 0), seen


def test_compressed_transport_shows_the_same_plates(tmp_path, frame):
    rgb, K = frame
    g = Graph(
        tmp_path,
        SCENARIO,
        {"marker_tracker": {"lockstep": False, "image_transport": "compressed"}},
    )
    seen, logs = _seen(
        g,
        [(f, _compressed(rgb, f)) for f in ("png", "jpeg")],
        topics.compressed_image_topic("cam0"),
        CompressedImage,
        K,
    )
    assert set(seen) == {"png", "jpeg"} and seen["png"] >= 4, (seen, logs[-3000:])
    assert seen["jpeg"] >= seen["png"] - 1, seen
