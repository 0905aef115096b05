"""MCAP bag round trip: our writer, read back with rosbags and with mcap_ros2."""

import numpy as np
import pytest

from visarm_core.bag import (
    BagError,
    BagWriter,
    _typestore,
    bag_topics,
    header_stamp_ns,
    qos_metadata,
    read_bag,
    tf_message,
)

# Serialized with rosbags' own CDR serializer. (rclpy.serialization pads some
# messages with 4 trailing bytes that rosbags' strict size check refuses; the
# bytes received over DDS do not have them — the integration test reads a
# live recording with rosbags.)
TS = _typestore()


def serialize_message(m):
    return bytes(TS.serialize_cdr(m, m.__msgtype__))


def joint_state(names, t, pos, vel):
    JS, H, T = (
        TS.types[x]
        for x in (
            "sensor_msgs/msg/JointState",
            "std_msgs/msg/Header",
            "builtin_interfaces/msg/Time",
        )
    )
    ns = int(round(t * 1e9))
    return JS(
        header=H(stamp=T(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=""),
        name=names,
        position=np.array(pos, float),
        velocity=np.array(vel, float),
        effort=np.array([], float),
    )


def image_from_rgb(rgb, t, frame):
    Img, H, T = (
        TS.types[x]
        for x in ("sensor_msgs/msg/Image", "std_msgs/msg/Header", "builtin_interfaces/msg/Time")
    )
    ns = int(round(t * 1e9))
    return Img(
        header=H(stamp=T(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=frame),
        height=rgb.shape[0],
        width=rgb.shape[1],
        encoding="rgb8",
        is_bigendian=0,
        step=3 * rgb.shape[1],
        data=rgb.reshape(-1),
    )


def _write(path, n=20):
    w = BagWriter(path, "zstd", chunk_size=4096)
    w.add_topic("/js", "sensor_msgs/msg/JointState", qos_metadata(True, False, 10))
    w.add_topic("/img", "sensor_msgs/msg/Image")
    for i in range(n):
        cdr = serialize_message(joint_state(["a", "b"], i * 0.01, [i, -i], [0.5, 0.5]))
        w.write("/js", cdr, 1000 + i, header_stamp_ns(cdr))
        img = image_from_rgb(np.full((4, 5, 3), i, np.uint8), i * 0.01, "cam")
        w.write("/img", serialize_message(img), 1000 + i)
    w.close()


def test_round_trip_rosbags_decoder(tmp_path):
    p = tmp_path / "b.mcap"
    _write(p)
    assert bag_topics(p) == {"/js": "sensor_msgs/msg/JointState", "/img": "sensor_msgs/msg/Image"}
    msgs = list(read_bag(p))
    js = [m for m in msgs if m.topic == "/js"]
    assert len(js) == 20 and len(msgs) == 40
    assert list(js[7].msg.position) == [7.0, -7.0] and js[7].publish_time_ns == 70_000_000
    assert bytes(msgs[-1].msg.data[:1]) == bytes([19])


def test_round_trip_mcap_ros2_decoder_and_foxglove_fields(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    p = tmp_path / "b.mcap"
    _write(p)
    with open(p, "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        header = r.get_header()
        assert header.profile == "ros2"
        summ = r.get_summary()
        assert {s.encoding for s in summ.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summ.channels.values()} == {"cdr"}
        assert (
            "offered_qos_profiles"
            in next(c for c in summ.channels.values() if c.topic == "/js").metadata
        )
        n = sum(1 for _ in r.iter_decoded_messages(topics=["/js"]))
    assert n == 20


def test_bad_files_give_clear_errors(tmp_path):
    with pytest.raises(BagError, match="not found"):
        list(read_bag(tmp_path / "missing.mcap"))
    (tmp_path / "x.mcap").write_text("hello")
    with pytest.raises(BagError, match="not an MCAP file"):
        list(read_bag(tmp_path / "x.mcap"))
    p = tmp_path / "b.mcap"
    _write(p, n=200)
    data = p.read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) // 2])
    with pytest.raises(BagError):
        list(read_bag(tmp_path / "cut.mcap"))


def test_rosbags_anyreader_reads_our_mcap(tmp_path):
    from rosbags.highlevel import AnyReader

    p = tmp_path / "b.mcap"
    _write(p)
    with AnyReader([p]) as r:
        assert r.message_count == 40
        js = [r.deserialize(raw, c.msgtype) for c, _, raw in r.messages() if c.topic == "/js"]
    assert list(js[3].position) == [3.0, -3.0]


def test_truncated_bag_yields_its_readable_part_then_a_clear_error(tmp_path):
    p = tmp_path / "b.mcap"
    _write(p, n=200)
    data = p.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    got = []
    with pytest.raises(BagError, match="truncated|corrupt"):
        for m in read_bag(cut):
            got.append(m)
    assert 20 < len(got) < 400  # whole chunks before the cut are recovered
    assert bag_topics(cut) == {
        "/js": "sensor_msgs/msg/JointState",
        "/img": "sensor_msgs/msg/Image",
    }


def test_split_by_size_gives_complete_bags(tmp_path):
    p = tmp_path / "s.mcap"
    w = BagWriter(p, "none", chunk_size=2048, split_bytes=6000)
    w.add_topic("/js", "sensor_msgs/msg/JointState", qos_metadata(True, False, 10))
    w.attach("scenario.yaml", b"name: x\n")
    for i in range(300):
        cdr = serialize_message(joint_state(["a", "b"], i * 0.01, [i, -i], [0.5, 0.5]))
        w.write("/js", cdr, 1000 + i, header_stamp_ns(cdr))
    w.close()
    assert len(w.files) > 2 and w.files[1].name == "s_001.mcap"
    total = 0
    from visarm_core.bag import bag_attachment

    for f in w.files:
        assert bag_topics(f) == {"/js": "sensor_msgs/msg/JointState"}
        assert bag_attachment(f, "scenario.yaml") == b"name: x\n"
        total += sum(1 for _ in read_bag(f))
    assert total == 300


def test_shipped_sample_bag_decodes_everywhere_foxglove_style():
    """The recorder's own output (bags/sample.mcap): every message decodes with mcap_ros2 (what
    Foxglove's ROS 2 decoding does from the embedded ros2msg text) and with rosbags; schemas carry
    their full dependency text, channels their QoS metadata, images the fields the Image panel
    reads."""
    from pathlib import Path

    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    sample = Path(__file__).resolve().parents[2] / "bags" / "sample.mcap"
    with open(sample, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summ = reader.get_summary()
        for sch in summ.schemas.values():
            assert sch.encoding == "ros2msg" and "/msg/" in sch.name
        for ch in summ.channels.values():
            assert ch.message_encoding == "cdr" and "offered_qos_profiles" in ch.metadata
        img = next(
            s for s in summ.schemas.values() if s.name == "sensor_msgs/msg/Image"
        ).data.decode()
        assert "MSG: std_msgs/Header" in img and "MSG: builtin_interfaces/Time" in img
        n_mcap, img_seen = 0, False
        for _, ch, _, msg in reader.iter_decoded_messages():
            n_mcap += 1
            if ch.topic == "/cameras/cam0/image_raw" and not img_seen:
                img_seen = True
                assert (
                    msg.encoding == "rgb8"
                    and len(msg.data) == msg.step * msg.height == 640 * 3 * 480
                )
    with AnyReader([sample]) as r:
        n_rosbags = sum(
            1 for c, _, raw in r.messages() if r.deserialize(raw, c.msgtype) is not None
        )
    assert img_seen and n_mcap == n_rosbags == summ.statistics.message_count > 3000


def test_nonstandard_types_decode_from_the_bag_schema_and_undecodable_ones_are_skipped(
    tmp_path, capsys
):
    from mcap.writer import Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    text = "float64 value\nstring label\n"
    own = get_typestore(Stores.ROS2_JAZZY)
    own.register(get_types_from_msg(text, "my_pkg/msg/Reading"))
    cdr = bytes(
        own.serialize_cdr(
            own.types["my_pkg/msg/Reading"](value=2.5, label="ok"), "my_pkg/msg/Reading"
        )
    )
    p = tmp_path / "c.mcap"
    with open(p, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2")
        good = w.register_channel(
            "/reading", "cdr", w.register_schema("my_pkg/msg/Reading", "ros2msg", text.encode())
        )
        bad = w.register_channel(
            "/bad", "cdr", w.register_schema("bad_pkg/msg/X", "ros2msg", b"::: not a msg :::")
        )
        for i in range(3):
            w.add_message(good, log_time=i, data=cdr, publish_time=i)
            w.add_message(bad, log_time=i, data=b"\x00\x01\x00\x00", publish_time=i)
        w.finish()
    msgs = list(read_bag(p))
    assert [m.topic for m in msgs] == ["/reading"] * 3
    assert msgs[0].msg.value == 2.5 and msgs[0].msg.label == "ok"
    err = capsys.readouterr().err
    assert err.count("topic /bad: message type 'bad_pkg/msg/X' cannot be decoded") == 1


def _rosbags_tf(transforms, stamp_ns):
    """The same TFMessage built as rosbags message objects (the reference serialiser)."""
    from visarm_core.transforms import quat_from_R

    t = TS.types
    stamp = t["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)
    out = []
    for parent, child, T in transforms:
        x, y, z, w = quat_from_R(T[:3, :3])
        out.append(
            t["geometry_msgs/msg/TransformStamped"](
                header=t["std_msgs/msg/Header"](stamp=stamp, frame_id=parent),
                child_frame_id=child,
                transform=t["geometry_msgs/msg/Transform"](
                    translation=t["geometry_msgs/msg/Vector3"](*map(float, T[:3, 3])),
                    rotation=t["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w),
                ),
            )
        )
    return serialize_message(t["tf2_msgs/msg/TFMessage"](transforms=out))


@pytest.mark.parametrize("seed", range(5))
def test_tf_message_bytes_equal_the_reference_serialiser(seed):
    """Frame names of every length mod 4 (the alignment cases), random poses; and none."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    tfs = []
    for i in range(int(rng.integers(0, 9))):
        T = np.eye(4)
        T[:3, :3] = Rotation.random(random_state=int(rng.integers(1 << 30))).as_matrix()
        T[:3, 3] = rng.normal(size=3)
        names = ["a" * int(rng.integers(0, 12)) + str(i), "estimate/link_" + "x" * (i % 4)]
        tfs.append((names[0], names[1], T))
    stamp = int(rng.integers(0, 2**31)) * 10**9 + int(rng.integers(0, 10**9))
    mine = tf_message(tfs, stamp)
    assert mine == _rosbags_tf(tfs, stamp)
    msg = TS.deserialize_cdr(mine, "tf2_msgs/msg/TFMessage")
    assert [x.child_frame_id for x in msg.transforms] == [c for _, c, _ in tfs]


def test_bags_carry_chunk_and_data_crcs_that_a_reader_checks(tmp_path):
    """Written with CRCs (chunks and the data section); a flipped byte in a chunk is caught by
    the standard reader when it validates them."""
    from mcap.reader import make_reader
    from mcap.records import DataEnd
    from mcap.stream_reader import StreamReader

    p = tmp_path / "crc.mcap"
    w = BagWriter(p, "none", chunk_size=1024)
    w.add_topic("/js", "sensor_msgs/msg/JointState")
    for k in range(200):
        w.write(
            "/js", serialize_message(joint_state(["a", "b"], k / 100, [k, 1.0], [0.0, 2.0])), k
        )
    w.close()
    ends = [r for r in StreamReader(open(p, "rb")).records if isinstance(r, DataEnd)]
    assert ends and ends[0].data_section_crc != 0
    assert sum(1 for _ in make_reader(open(p, "rb"), validate_crcs=True).iter_messages()) == 200
    data = bytearray(p.read_bytes())
    i = data.index(b"\x00\x00\x00\x00\x00\x00\xf0?")  # a 1.0 of the message data, in a chunk
    data[i + 7] ^= 0x01
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(Exception, match="(?i)crc"):
        list(make_reader(open(bad, "rb"), validate_crcs=True).iter_messages())


def test_a_crash_loses_at_most_the_chunk_duration_of_a_slow_stream(tmp_path):
    """A slow stream (no images) fills a 1 MB chunk in minutes: the chunk is also closed once
    ``chunk_s`` old, so a bag never closed (a kill) still holds all but the last moments."""
    import shutil
    import time

    from mcap import records
    from mcap.stream_reader import StreamReader

    p = tmp_path / "slow.mcap"
    w = BagWriter(p, "zstd", chunk_s=0.05)
    w.add_topic("/js", "sensor_msgs/msg/JointState")
    for k in range(12):
        w.write("/js", serialize_message(joint_state(["a"], k / 100, [k], [0.0])), k)
        time.sleep(0.03)
    shutil.copy(p, tmp_path / "cut.mcap")  # the file as a kill -9 would leave it
    n = 0
    try:
        for rec in StreamReader(open(tmp_path / "cut.mcap", "rb")).records:
            n += isinstance(rec, records.Message)
    except Exception:  # noqa: BLE001 - the open end of an unfinished file
        pass
    assert n >= 10, n  # all but what came in the last 0.05 s
    w.close()


def test_zstd_chunks_are_compressed_at_the_writers_level(tmp_path):
    """Chunks are zstd at :data:`visarm_core.bag.ZSTD_LEVEL` (mcap's own writer would use level
    3: 5x the CPU for a 640 x 480 frame); bags still decode everywhere."""
    import zstandard
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    from visarm_core.bag import ZSTD_LEVEL

    p = tmp_path / "level.mcap"
    w = BagWriter(p, "zstd", chunk_size=256 * 1024)
    w.add_topic("/img", "sensor_msgs/msg/Image")
    y, x = np.mgrid[0:240, 0:320]  # a gradient with pixel noise: levels 1 and 3 differ on it
    noise = np.random.default_rng(3).integers(0, 6, (240, 320, 3), dtype=np.uint8)
    rgb = ((x + y) // 4 % 200).astype(np.uint8)[..., None] + noise
    for i in range(4):
        w.write("/img", serialize_message(image_from_rgb(rgb, i * 0.1, "cam")), 1000 + i)
    w.close()
    chunks = [
        r for r in StreamReader(open(p, "rb"), emit_chunks=True).records if isinstance(r, Chunk)
    ]
    assert chunks and all(c.compression == "zstd" for c in chunks)
    for c in chunks:
        raw = zstandard.decompress(c.data, c.uncompressed_size)
        ours = zstandard.ZstdCompressor(level=ZSTD_LEVEL).compress(raw)
        assert c.data == ours and c.data != zstandard.compress(raw)
    assert len(list(read_bag(p))) == 4


def test_the_transforms_of_a_state_are_thinned_to_the_rate_a_viewer_needs():
    """Ground truth at the 100 Hz tick, /tf at 30 Hz: the first stamp of each 1/30 s per
    source (so 30 a second, on the camera's frame stamps), every one at rate 0 or unstamped."""
    from visarm_core.model import RobotModel
    from visarm_core.robots import get_robot
    from visarm_core.scenario import validate_scenario
    from visarm_core.tf_tree import ArmTransforms

    s = validate_scenario({"name": "tf", "robot": "iiwa", "duration_s": 1.0})
    tf = ArmTransforms(RobotModel(get_robot("iiwa")), s, rate_hz=30.0)
    ticks = [10_000_000 * k for k in range(100)]  # 1 s of ticks [ns]
    kept = [t for t in ticks if tf.due("truth", t)]
    assert len(kept) == 30 and kept[:4] == [0, 40_000_000, 70_000_000, 100_000_000]
    frames = [round(1e9 * np.ceil(100 * k / 30 - 1e-9) / 100) for k in range(30)]
    assert kept == frames  # the ticks the camera renders at
    assert all(tf.due("other", t) for t in frames)  # per source
    assert not tf.due("truth", kept[-1]) and tf.due("truth", None)
    every = ArmTransforms(RobotModel(get_robot("iiwa")), s)
    assert all(every.due("truth", t) for t in ticks)


def test_shipped_msgdefs_are_rosbags_and_cover_what_the_graph_records():
    """``msgdefs.json`` (what the recorder and the viewer bridge read instead of building
    rosbags' store at start) equals the store's definitions, and holds every type the graph
    records or serves; regenerate it with ``generate_msgdefs`` when rosbags changes."""
    import json

    from visarm_core.bag import MSGDEFS_FILE, generate_msgdefs, msgdef
    from visarm_core.tf_tree import TF_TOPICS
    from visarm_ros import topics

    shipped = json.loads(MSGDEFS_FILE.read_text())
    assert shipped == generate_msgdefs(shipped)
    wanted = {t for _, t, _ in topics.recorded_topics(["cam0", "cam1"], True)}
    wanted |= {t for _, t, _ in topics.recorded_topics(["cam0"], False)}
    wanted |= {t for _, t, _ in TF_TOPICS}
    assert wanted <= set(shipped), wanted - set(shipped)
    # a type outside the file comes from the store
    assert msgdef("geometry_msgs/msg/Twist").startswith("geometry_msgs/Vector3 linear")


@pytest.mark.parametrize("text", ["", "a", "ab", "abc", "abcd", "<robot name='x'>\n</robot>" * 9])
def test_string_message_bytes_equal_the_reference_serialiser(text):
    from visarm_core.bag import string_message

    ref = serialize_message(TS.types["std_msgs/msg/String"](data=text))
    assert string_message(text) == ref
    assert TS.deserialize_cdr(string_message(text), "std_msgs/msg/String").data == text
