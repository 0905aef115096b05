"""No image kills the tracker: 50 malformed images of 10 kinds (empty, truncated, unknown
encodings, absurd sizes, broken intrinsics) into a real marker_tracker process; it reports each
cause once, keeps running and tracks the next good image."""

from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_msgs.msg import PoseArray
from sensor_msgs.msg import CameraInfo, Image

from tests.integration.graph import Graph
from visarm_ros import topics
from visarm_ros.convert import camera_info, image_from_rgb, stamp_ns, to_time

SCENARIO = {"name": "faults", "robot": "iiwa", "duration_s": 60.0}
K = np.array([[300.0, 0, 159.5], [0, 300.0, 119.5], [0, 0, 1]])


def _good(t):
    return image_from_rgb(np.full((240, 320, 3), 128, np.uint8), t, "cam0_optical")


def _kinds():
    """(what, image, camera info) makers of 10 malformed kinds."""

    def img(**kw):
        def make(t):
            m = _good(t)
            for k, v in kw.items():
                setattr(m, k, v)
            return m

        return make

    def info(Kx=K, d=None):
        def make(t):
            i = camera_info(Kx, 320, 240, t, "cam0_optical")
            if d is not None:
                i.d = d
            return i

        return make

    good_info = info()
    return [
        ("zero height", img(height=0), good_info),
        ("zero width", img(width=0), good_info),
        ("truncated", img(data=bytes(100)), good_info),
        ("unknown encoding", img(encoding="nv21"), good_info),
        ("16-bit", img(encoding="16UC1"), good_info),
        ("step too small", img(step=10), good_info),
        ("8000x6000", img(width=8000, height=6000, step=24000), good_info),
        ("NaN intrinsics", _good, info(np.full((3, 3), math.nan))),
        ("zero focal", _good, info(np.diag([0.0, 0.0, 1.0]))),
        ("NaN distortion", _good, info(d=[math.nan] * 5)),
    ]


@pytest.fixture(scope="module")
def tracker(tmp_path_factory):
    g = Graph(tmp_path_factory.mktemp("images"), SCENARIO, {"marker_tracker": {"lockstep": False}})
    pub_img = g.node.create_publisher(Image, topics.image_topic("cam0"), topics.SENSOR)
    pub_info = g.node.create_publisher(CameraInfo, topics.camera_info_topic("cam0"), topics.SENSOR)
    out = []
    g.node.create_subscription(
        PoseArray,
        topics.marker_poses_topic("cam0"),
        lambda m: out.append(stamp_ns(m.header.stamp)),
        topics.RELIABLE,
    )
    g.start()
    try:
        g.spin_until(lambda: pub_img.get_subscription_count() > 0, 60, "the tracker")
        t = 1.0

        def send(make_img, make_info):
            nonlocal t
            t += 0.05
            i = make_info(t)
            m = make_img(t)
            i.header.stamp = m.header.stamp = to_time(t)
            pub_info.publish(i)
            pub_img.publish(m)
            for _ in range(3):  # paced: a sensor-QoS queue never overflows, even on a busy host
                g.executor.spin_once(timeout_sec=0.02)
            return stamp_ns(to_time(t))

        def good_until_answered(what):
            # best-effort streams: until both subscriptions are matched a frame may be lost,
            # so good frames go until one is answered
            sent = []
            for _ in range(600):
                sent.append(send(_good, lambda t: camera_info(K, 320, 240, t, "cam0_optical")))
                g.spin_until(lambda: True, 1, what)
                for _ in range(5):
                    g.executor.spin_once(timeout_sec=0.02)
                if set(sent) & set(out):
                    return
            raise AssertionError(f"no answer to {what}:\n{g.logs()[-3000:]}")

        good_until_answered("a good frame")  # the tracker is up and answering
        for _ in range(5):
            for _what, make_img, make_info in _kinds():
                send(make_img, make_info)
        good_until_answered("a good frame after the bad ones")
        alive = g.sup.poll() is None
    finally:
        codes = g.stop()
    return alive, codes, g.logs(), out


def test_no_malformed_image_stops_the_tracker(tracker):
    alive, codes, logs, _ = tracker
    assert alive and codes.get("marker_tracker") in (0, None), logs[-3000:]
    assert "Traceback" not in logs, logs[-3000:]


def test_each_cause_is_reported_once(tracker):
    _, _, logs, _ = tracker
    lines = [x for x in logs.splitlines() if "image dropped" in x]
    assert len(lines) == 10, "\n".join(lines)  # one per cause, not one per image (50)
    assert any("larger than max_image_pixels" in x or "too short" in x for x in lines)
    assert any("empty image" in x for x in lines) and any(
        "invalid camera_info" in x for x in lines
    )
