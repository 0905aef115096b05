"""The message codecs and the lockstep gate and coordinator, without DDS (no rclpy.init)."""

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from sensor_msgs.msg import JointState, TimeReference

from visarm_ros import codecs
from visarm_ros.convert import to_time
from visarm_ros.lockstep import LockstepCoordinator, UpstreamGate

NAMES = ["j1", "j2", "j3"]


def test_joint_vector_reorders_by_name_and_names_what_is_wrong():
    msg = JointState(name=["j3", "j1", "j2"], position=[3.0, 1.0, 2.0])
    assert codecs.joint_vector(msg, NAMES).tolist() == [1.0, 2.0, 3.0]
    with pytest.raises(ValueError, match=r"\['j4'\] not in"):
        codecs.joint_vector(msg, NAMES + ["j4"])
    with pytest.raises(ValueError, match="3 joint names but 2 position"):
        codecs.joint_vector(JointState(name=NAMES, position=[1.0, 2.0]), NAMES)
    with pytest.raises(ValueError, match="non-finite"):
        codecs.joint_vector(JointState(name=NAMES, position=[1.0, np.nan, 2.0]), NAMES)
    with pytest.raises(ValueError, match="velocity"):
        codecs.joint_vector(msg, NAMES, "velocity")


@pytest.mark.parametrize("outputs", [None, 0, 17])
@pytest.mark.parametrize("last", [None, Time(sec=2, nanosec=5)])
def test_ack_round_trip(outputs, last):
    tick = to_time(1.25)
    a = codecs.decode_ack(codecs.ack_done("camera_sim", tick, last, outputs))
    assert (a.source, a.kind, a.tick_ns, a.outputs) == (
        "camera_sim",
        "done",
        1_250_000_000,
        outputs,
    )
    assert a.output_ns == (None if last is None else 2_000_000_005)
    r = codecs.decode_ack(codecs.ack_ready("tracker"))
    assert (r.source, r.kind) == ("tracker", "ready")


@pytest.mark.parametrize("frame", ["", "Done", "done:x", "ready:3", "finished"])
def test_malformed_ack_is_a_value_error(frame):
    msg = TimeReference(source="x")
    msg.header.frame_id = frame
    with pytest.raises(ValueError):
        codecs.decode_ack(msg)


def test_explorer_command_round_trip():
    q = np.array([0.1, -0.2, 0.3])
    c = codecs.decode_explorer_command(codecs.explorer_command(NAMES, 1.0, q, 2), NAMES)
    assert np.allclose(c.q, q) and c.constraints_published == 2
    idle = codecs.decode_explorer_command(codecs.explorer_command(NAMES, 1.0, None, 0), NAMES)
    assert idle.q is None and idle.constraints_published == 0
    bad = codecs.explorer_command(NAMES, 1.0, q, 1)
    bad.header.frame_id = "explore"
    with pytest.raises(ValueError, match="unknown explorer command"):
        codecs.decode_explorer_command(bad, NAMES)
    short = codecs.explorer_command(NAMES, 1.0, q, 1)
    short.position = [0.0]
    with pytest.raises(ValueError):
        codecs.decode_explorer_command(short, NAMES)


def test_reference_probing_flag():
    q = np.zeros(3)
    assert codecs.is_probing(codecs.reference(NAMES, 0.5, q, q, probing=True))
    assert not codecs.is_probing(codecs.reference(NAMES, 0.5, q, q, probing=False))


def test_estimate_round_trip_with_and_without_flags():
    q, qd = np.array([0.1, 0.2, 0.3]), np.array([1.0, 2.0, 3.0])
    msg = codecs.estimate(NAMES, 2.5, q, qd, [True, False, True])
    msg.name = list(reversed(msg.name))
    msg.position, msg.velocity = list(q[::-1]), list(qd[::-1])
    msg.effort = list(msg.effort[::-1])
    e = codecs.decode_estimate(msg, NAMES)
    assert e.t == pytest.approx(2.5) and np.allclose(e.q, q) and np.allclose(e.qd, qd)
    assert e.observable.tolist() == [True, False, True]
    msg.effort = []  # bags recorded before the flags
    assert codecs.decode_estimate(msg, NAMES).observable is None
    std = codecs.estimate_std(NAMES, 2.5, q, qd, [1, 1, 1])
    assert std.header.frame_id == "std" and list(std.effort) == [1.0, 1.0, 1.0]


def _done(source, t, outputs=None, last=None):
    return codecs.ack_done(source, to_time(t), last, outputs)


def test_coordinator_counts_ready_and_done():
    c = LockstepCoordinator(None, ["a", "b"], observers=["rec"])
    c.on_ack(codecs.ack_ready("a"))
    c.on_ack(_done("b", 0.0))
    assert not c.all_ready() and c.missing() == ["rec"]
    c.on_ack(codecs.ack_ready("rec"))
    assert c.all_ready()
    t1 = 10_000_000
    c.on_ack(_done("a", 0.01, last=to_time(0.01)))
    assert not c.all_done(t1)
    c.on_ack(_done("b", 0.01))
    assert c.all_done(t1) and c.output_ns == {"a": t1, "b": -1}
    c.on_ack(_done("a", 0.0))  # a late duplicate does not move it back
    assert c.done_ns["a"] == t1
    bad = TimeReference(source="a")
    bad.header.frame_id = "garbage"
    c.on_ack(bad)
    assert c.rejected == 1 and c.all_done(t1)
    c.on_ack(_done("stranger", 5.0))  # not a participant: ignored
    assert "stranger" not in c.done_ns


def test_coordinator_steps_once_everyone_is_done_and_the_command_is_in():
    c = LockstepCoordinator(None, ["camera_sim", "controller"])
    t1 = 10_000_000
    c.on_ack(_done("camera_sim", 0.01))
    assert not c.ready_to_step(t1, "controller", -1)  # the controller has not acked
    c.on_ack(_done("controller", 0.01, last=to_time(0.01)))
    assert not c.ready_to_step(t1, "controller", -1)  # its command (stamp t1) not in yet
    assert c.ready_to_step(t1, "controller", t1)
    # a source that is no participant (open loop from a file...) is not waited for
    assert c.ready_to_step(t1, "nobody", -1)


def test_coordinator_names_who_a_stalled_tick_waits_for():
    c = LockstepCoordinator(None, ["camera_sim", "controller"])
    t1 = 10_000_000
    c.on_ack(_done("camera_sim", 0.01))
    assert c.stalled(t1, "controller", -1, after_s=10.0, now=0.0) == []
    assert c.stalled(t1, "controller", -1, after_s=10.0, now=9.0) == []
    (w,) = c.stalled(t1, "controller", -1, after_s=10.0, now=10.5)
    assert w[0] == "warn" and "controller (no tick done yet)" in w[1] and "camera_sim" not in w[1]
    assert c.stalled(t1, "controller", -1, after_s=10.0, now=15.0) == []  # not every resend
    c.on_ack(_done("controller", 0.01, last=to_time(0.01)))
    (w,) = c.stalled(t1, "controller", -1, after_s=10.0, now=21.0)
    assert "command of controller stamped 0.010 s" in w[1] and "waited 21 s" in w[1]
    assert c.stalled(t1, "controller", t1, after_s=10.0, now=40.0) == []  # nothing is late
    assert c.stalled(2 * t1, "controller", t1, after_s=10.0, now=41.0) == []  # a new tick


def test_extrinsics_codec_round_trip_and_count():
    T = {"a": np.eye(4), "b": np.eye(4)}
    T["b"][:3, 3] = [0.1, -0.2, 1.5]
    dec = codecs.decode_extrinsics(codecs.extrinsics(T, ["a", "b"]), ["a", "b"])
    assert np.allclose(dec["b"], T["b"]) and np.allclose(dec["a"], np.eye(4))
    with pytest.raises(ValueError, match="expected 3 camera poses"):
        codecs.decode_extrinsics(codecs.extrinsics(T, ["a", "b"]), ["a", "b", "c"])


def test_upstream_gate_waits_for_every_ack_and_every_announced_message():
    ready = []
    g = UpstreamGate(None, ["cam", "track"], ready.append)
    g.on_ack(_done("cam", 0.01, outputs=2))
    assert ready == []  # track has not acked
    g.on_ack(_done("track", 0.01, outputs=1))
    assert ready == []  # 2 + 1 messages announced, none processed
    g.processed("cam")
    g.processed("cam")
    assert ready == []
    g.processed("track")
    assert [s.nanosec for s in ready] == [10_000_000]
    # a re-sent tick is answered again (a downstream that missed our ack gets it again)
    g.on_ack(_done("cam", 0.01, outputs=2))
    assert len(ready) == 2
    ready.clear()
    # a message lost in transport: after the timeout the gate goes on
    g.timeout_s = -1.0  # already overdue
    g.on_ack(_done("cam", 0.02, outputs=3))
    g.on_ack(_done("track", 0.02, outputs=1))
    assert ready == []
    g.watchdog()
    assert [s.nanosec for s in ready] == [20_000_000]


def test_marker_detections_round_trip():
    from std_msgs.msg import Header

    ids = [3, 7, 9]
    c7 = np.array([[1.0, 2.0], [3.0, 2.0], [3.0, 4.0], [1.0, 4.0]])
    T9 = np.eye(4)
    T9[:3, 3] = [0.1, 0.2, 1.5]
    h = Header(frame_id="cam0_optical")
    corners = codecs.decode_marker_corners(codecs.marker_corners(h, ids, {7: c7, 9: c7}), ids)
    assert sorted(corners) == [7, 9] and np.allclose(corners[7], c7)
    poses = codecs.decode_marker_poses(codecs.marker_poses(h, ids, {9: T9}), ids)
    assert sorted(poses) == [9] and np.allclose(poses[9], T9)
    with pytest.raises(ValueError, match="expected 8"):
        codecs.decode_marker_corners(codecs.marker_corners(h, ids, {}), ids[:2])


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("frame_id", ["", "c", "cam0_optical", "camera_with_a_longer_name"])
def test_marker_detections_cdr_is_what_rclpy_serialises(seed, frame_id):
    """The packed CDR of corners and poses deserialises with rclpy to the same values, and
    rclpy's serialisation of those messages decodes to the same detections (every string
    length: the alignment after the frame id differs)."""
    from geometry_msgs.msg import PolygonStamped, PoseArray
    from rclpy.serialization import deserialize_message, serialize_message
    from std_msgs.msg import Header

    from visarm_core.transforms import T_from_pos_quat

    rng = np.random.default_rng(seed)
    ids = sorted(rng.choice(50, 6, replace=False).tolist())
    seen = ids[::2]
    corners = {i: rng.uniform(0, 640, (4, 2)).astype(np.float32).astype(float) for i in seen}
    poses = {i: T_from_pos_quat(rng.normal(size=3), rng.normal(size=4)) for i in seen[1:]}
    h = Header(frame_id=frame_id)
    h.stamp.sec, h.stamp.nanosec = int(rng.integers(0, 2**31)), int(rng.integers(0, 10**9))
    cdr_c, cdr_p = codecs.marker_corners(h, ids, corners), codecs.marker_poses(h, ids, poses)
    msg_c, msg_p = (
        deserialize_message(cdr_c, PolygonStamped),
        deserialize_message(cdr_p, PoseArray),
    )
    for m in (msg_c, msg_p):
        assert (m.header.frame_id, m.header.stamp.sec) == (frame_id, h.stamp.sec)
        assert m.header.stamp.nanosec == h.stamp.nanosec
    assert codecs.header_stamp(cdr_c) == h.stamp == codecs.header_stamp(cdr_p)
    pts = msg_c.polygon.points
    assert len(pts) == 4 * len(ids) and len(msg_p.poses) == len(ids)
    for k, i in enumerate(ids):
        zs = {p.z for p in pts[4 * k : 4 * k + 4]}
        assert zs == ({float(i)} if i in corners else {-1.0})
    for via in (msg_c, serialize_message(msg_c), cdr_c):  # object, rclpy's bytes, ours
        got = codecs.decode_marker_corners(via, ids)
        assert sorted(got) == seen and all(np.allclose(got[i], corners[i]) for i in seen)
    for via in (msg_p, serialize_message(msg_p), cdr_p):
        got = codecs.decode_marker_poses(via, ids)
        assert sorted(got) == seen[1:] and all(np.allclose(got[i], poses[i]) for i in seen[1:])


def test_malformed_marker_detections_are_value_errors():
    from std_msgs.msg import Header

    ids = [1, 2]
    good = codecs.marker_corners(Header(frame_id="cam0"), ids, {1: np.zeros((4, 2))})
    for bad in (b"", b"\x01\x02", good[:-5], b"\x07\x07\x00\x00" + good[4:], good[:12]):
        with pytest.raises(ValueError):
            codecs.decode_marker_corners(bad, ids)
    with pytest.raises(ValueError):
        codecs.header_stamp(b"\0\x01\0\0\x01")
    poses = codecs.marker_poses(Header(), ids, {})
    with pytest.raises(ValueError, match="expected 3"):
        codecs.decode_marker_poses(poses, ids + [5])
    assert codecs.decode_marker_poses(poses, ids) == {}


def test_event_codec_round_trip_and_malformed_events():
    from std_msgs.msg import String

    ev = {"t": 1.25, "kind": "push_start", "link": "link_4"}
    assert codecs.decode_event(codecs.event(ev)) == ev
    for bad, why in (
        ("{not json", "not JSON"),
        ("[1, 2]", "JSON object"),
        ('{"kind": "x"}', "'t' must be"),
        ('{"t": true}', "JSON object"),
        ('{"t": "soon"}', "'t' must be"),
    ):
        with pytest.raises(ValueError, match=why):
            codecs.decode_event(String(data=bad))


def test_recorded_topics_and_extra_topic_specs():
    from visarm_ros import topics

    with_images = {t for t, _, _ in topics.recorded_topics(["left", "right"], True)}
    without = {t for t, _, _ in topics.recorded_topics(["left", "right"], False)}
    assert "/cameras/left/image_raw" in with_images and "/cameras/right/image_raw" in with_images
    assert with_images - without == {"/cameras/left/image_raw", "/cameras/right/image_raw"}
    assert not any("annotated" in t or t in (topics.TICK, topics.ACK) for t in with_images)
    assert topics.parse_topic_specs(["/a|std_msgs/msg/String|reliable", ""]) == [
        ("/a", "std_msgs/msg/String", "reliable")
    ]
    for bad in ("/a|std_msgs/msg/String", "/a|T|fast", "||reliable"):
        with pytest.raises(ValueError, match="extra_topics entry"):
            topics.parse_topic_specs([bad])


@pytest.mark.parametrize("interface", ["position", "effort", "trajectory"])
def test_ros2_control_command_round_trip_in_the_drivers_order(interface):
    from visarm_ros.convert import parse_joint_command

    order = ["j3", "j1", "j2"]
    values = np.array([0.1, -0.2, 0.3])
    topic, cls = codecs.ros2_control_topic("fwd", interface)
    msg = codecs.ros2_control_command(interface, values, order, NAMES, 0.01)
    assert isinstance(msg, cls)
    assert topic == ("fwd/joint_trajectory" if interface == "trajectory" else "fwd/commands")
    data = msg.points[0].positions if interface == "trajectory" else msg.data
    assert list(data) == [0.3, 0.1, -0.2]  # j3, j1, j2
    if interface == "trajectory":
        assert msg.points[0].time_from_start.nanosec == 10_000_000
    js = codecs.decode_ros2_control(msg, interface, order)
    lim = np.full(3, 1.0)
    mode, got = parse_joint_command(js, NAMES, -lim, lim, lim)
    assert mode == ("effort" if interface == "effort" else "position")
    assert np.allclose(got, values)


def test_malformed_ros2_control_commands_are_value_errors():
    from std_msgs.msg import Float64MultiArray
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    with pytest.raises(ValueError, match="2 values for 3 joints"):
        codecs.decode_ros2_control(Float64MultiArray(data=[0.0, 1.0]), "position", NAMES)
    two = JointTrajectory(joint_names=NAMES, points=[JointTrajectoryPoint()] * 2)
    with pytest.raises(ValueError, match="2 points"):
        codecs.decode_ros2_control(two, "trajectory", NAMES)


def test_a_stamp_passed_on_keeps_its_nanoseconds():
    from visarm_ros.convert import joint_state, stamp_ns, time_from_ns

    wall = time_from_ns(1_797_346_239_296_584_961)  # float seconds cannot hold this one
    assert stamp_ns(codecs.estimate(NAMES, wall, [0] * 3, [0] * 3, [1] * 3).header.stamp) == (
        1_797_346_239_296_584_961
    )
    assert stamp_ns(joint_state(NAMES, 1.5).header.stamp) == 1_500_000_000


@pytest.mark.parametrize("frame_id", ["", "c", "abcd", "cam0_optical"])
def test_the_image_cdr_is_an_image_rclpy_reads_and_reads_back(frame_id):
    """camera_sim's CDR Image: rclpy deserialises it to the same fields and pixels (every
    header length, hence every padding); the tracker's reading of rclpy's own bytes and of ours
    gives the same pixels; bytes that are no Image are a ValueError."""
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import Image

    from visarm_ros.convert import image_from_rgb, rgb_from_image

    rgb = np.random.default_rng(3).integers(0, 256, (7, 5, 3), dtype=np.uint8)
    data = codecs.image(rgb, to_time(2.5), frame_id)
    m = deserialize_message(data, Image)
    assert (m.height, m.width, m.encoding, m.step, m.is_bigendian) == (7, 5, "rgb8", 15, 0)
    assert (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id) == (2, 5e8, frame_id)
    assert np.array_equal(np.frombuffer(m.data, np.uint8).reshape(7, 5, 3), rgb)
    theirs = serialize_message(image_from_rgb(rgb, 2.5, frame_id))
    for raw in (data, theirs):
        view = codecs.decode_image(raw)
        assert view.header.frame_id == frame_id and codecs.header_stamp(raw) == to_time(2.5)
        assert np.array_equal(rgb_from_image(view), rgb)
    assert codecs.decode_image(m) is m  # an object passes through
    with pytest.raises(ValueError):
        codecs.decode_image(data[: len(data) // 3])  # cut short
    with pytest.raises(ValueError):
        codecs.decode_image(b"\x07" + data[1:])  # not CDR


def test_an_estimate_after_a_recalibration_says_so():
    names = [f"j{i}" for i in range(3)]
    for flag in (False, True):
        m = codecs.estimate(names, to_time(1.0), np.zeros(3), np.zeros(3), [1, 1, 0], flag)
        e = codecs.decode_estimate(m, names)
        assert e.recalibrated is flag and e.observable.tolist() == [True, True, False]


@pytest.mark.parametrize("frame_id", ["", "cam0_optical", "a_longer_frame_name"])
@pytest.mark.parametrize("d", [[], [0.1, -0.2, 0.001, 0.002, 0.05], [0.1] * 8])
def test_camera_info_k_from_its_cdr_and_a_restamped_copy(frame_id, d):
    """K read from a CameraInfo's CDR (rclpy's serialisation, every frame_id length and
    distortion length: the alignment before K) is the object's; a restamped copy is the same
    message with the new stamp, as rclpy reads it; what is not such CDR is a ValueError."""
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import CameraInfo

    from visarm_core import cdr

    msg = CameraInfo(width=640, height=480, distortion_model="plumb_bob", d=d)
    msg.header.frame_id, msg.header.stamp = frame_id, Time(sec=3, nanosec=7)
    msg.k = [500.0, 0.0, 319.5, 0.0, 501.0, 239.5, 0.0, 0.0, 1.0]
    raw = serialize_message(msg)
    assert np.array_equal(codecs.camera_info_K(raw), np.array(msg.k).reshape(3, 3))
    assert np.array_equal(codecs.camera_info_K(msg), codecs.camera_info_K(raw))
    assert codecs.camera_info_K_size(raw)[1] == codecs.camera_info_K_size(msg)[1] == (640, 480)
    again = deserialize_message(cdr.restamped(raw, 12, 345), CameraInfo)
    assert (again.header.stamp.sec, again.header.stamp.nanosec) == (12, 345)
    msg.header.stamp = Time(sec=12, nanosec=345)
    assert serialize_message(again) == serialize_message(msg)
    for bad in (raw[:40], b"\1\2\3\4" + raw[4:]):
        with pytest.raises(ValueError):
            codecs.camera_info_K(bad)
    with pytest.raises(ValueError):
        cdr.restamped(b"\0\0\0\0" + raw[4:], 1, 2)


def test_a_tracker_view_decodes_the_poses_only_for_an_estimator_that_reads_them():
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import CameraInfo
    from std_msgs.msg import Header

    from visarm_core.estimation import MarkerModel, make_estimator
    from visarm_core.model import RobotModel
    from visarm_core.robots import get_robot

    ids, c = [3, 9], np.array([[1.0, 2.0], [3.0, 2.0], [3.0, 4.0], [1.0, 4.0]])
    T9 = np.eye(4)
    T9[:3, 3] = [0.1, 0.2, 1.5]
    info = CameraInfo(width=640, height=480)
    info.k = [500.0, 0.0, 319.5, 0.0, 501.0, 239.5, 0.0, 0.0, 1.0]
    parts = {
        "info": serialize_message(info),
        "corners": codecs.marker_corners(Header(), ids, {3: c, 9: c}),
        "poses": codecs.marker_poses(Header(), ids, {9: T9}),
    }
    full = codecs.tracker_view(parts, ids)
    assert sorted(full.corners) == [3, 9] and np.allclose(full.poses[9], T9)
    lean = codecs.tracker_view(parts, ids, poses=False)
    assert sorted(lean.corners) == [3, 9] and lean.poses == {}
    assert np.array_equal(lean.K, full.K) and full.size == (640, 480)
    # the estimator says which it needs: corners alone for ours, the poses for the baselines
    spec = get_robot("planar3")
    mm = MarkerModel(RobotModel(spec), [])
    assert not make_estimator("reprojection", mm, spec.lower, spec.upper).uses_poses
    assert make_estimator("full", mm, spec.lower, spec.upper).uses_poses
    assert make_estimator("chained", mm, spec.lower, spec.upper).uses_poses
