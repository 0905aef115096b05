"""Topic names, types and QoS of the visarm graph — the single source of truth.

The README topic table is generated from :data:`TOPICS` (``visarm topics``).
Sensor streams (images, camera info) use the sensor-data QoS (best effort)
on both ends; state, commands and ground truth are reliable.
"""

from __future__ import annotations

import importlib
import re
from dataclasses import dataclass

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

from visarm_core.bag import qos_metadata

#: reliable, volatile, deep queue (10 s of ticks, so a busy recorder loses nothing): state,
# commands, ground truth
RELIABLE = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
#: sensor data: best effort, shallow queue (images, camera info)
SENSOR = qos_profile_sensor_data
#: lockstep tick: reliable and transient-local so a late joiner sees the current tick
LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
#: /clock as rclpy's TimeSource subscribes to it
CLOCK = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT
)


#: a real-time input's queue: a few messages (frames arriving together stay paired)
SHALLOW_DEPTH = 3


def with_depth(qos: QoSProfile, depth: int) -> QoSProfile:
    """``qos``'s reliability and durability with a keep-last queue of ``depth`` messages."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=qos.reliability,
        durability=qos.durability,
    )


def shallow(qos: QoSProfile) -> QoSProfile:
    """``qos`` keeping only the newest :data:`SHALLOW_DEPTH` messages: a real-time input a slow
    node skips ahead on instead of working through a backlog of stale ones."""
    return with_depth(qos, SHALLOW_DEPTH)


QOS = {"reliable": RELIABLE, "sensor": SENSOR, "latched": LATCHED, "clock": CLOCK}

GROUND_TRUTH_PREFIX = "/sim/ground_truth/"
JOINT_COMMANDS = "/arm/joint_commands"
REFERENCE = "/controller/reference"
GT_JOINTS = "/sim/ground_truth/joint_states"
GT_BASE = "/sim/ground_truth/base_pose"
GT_EVENTS = "/sim/ground_truth/events"
TICK = "/sim/lockstep/tick"
ACK = "/sim/lockstep/ack"  # + "/<node>": each participant's own acknowledgements
DIAGNOSTICS = "/diagnostics"
CLOCK_TOPIC = "/clock"
ESTIMATE = "/state_estimator/joint_states"
CONTACT_STATE = "/contact/state"
CONTACT_RESIDUAL = "/contact/residual"
CONTACT_EVENTS = "/contact/events"
EXPLORER_COMMAND = "/constraint_explorer/command"
EXPLORER_CONSTRAINT = "/constraint_explorer/constraint"
EXPLORER_SERVICE = "/constraint_explorer/explore"
ESTIMATE_STD = "/state_estimator/joint_std"
EXTRINSICS = "/state_estimator/extrinsics"
BASE_ESTIMATE = "/state_estimator/base_pose"


def ack_topic(node: str) -> str:
    """``/sim/lockstep/ack/<node>``: one participant's acknowledgements (its own topic, so a
    downstream node hears only the participants it waits for, not every one's every tick)."""
    return f"{ACK}/{node}"


def camera_topic(camera: str, leaf: str) -> str:
    """``/cameras/<camera>/<leaf>``: every per-camera topic."""
    return f"/cameras/{camera}/{leaf}"


def _name(camera) -> str:
    """A camera's name: ``camera`` itself, or its scenario entry's ``name``."""
    return camera if isinstance(camera, str) else camera.name


def image_topic(camera) -> str:
    """Raw image (Image, sensor QoS) of ``camera`` (a name, or a scenario camera: its
    ``image_topic`` when it sets one, a real driver's)."""
    return getattr(camera, "image_topic", "") or camera_topic(_name(camera), "image_raw")


def compressed_image_topic(camera) -> str:
    """The same image compressed (CompressedImage; image_transport's ``<image>/compressed``)."""
    return image_topic(camera) + "/compressed"


def camera_inputs(transport: str = "raw") -> tuple:
    """``(key, message type, topic of the camera's name)`` of what a tracker reads per camera:
    its CameraInfo and its image (``raw``: Image; ``compressed``: CompressedImage)."""
    from sensor_msgs.msg import CameraInfo, CompressedImage, Image

    if transport == "compressed":
        return (
            ("info", CameraInfo, camera_info_topic),
            ("image", CompressedImage, compressed_image_topic),
        )
    return (("info", CameraInfo, camera_info_topic), ("image", Image, image_topic))


def camera_info_topic(camera) -> str:
    """CameraInfo published with each image (``camera`` as for :func:`image_topic`)."""
    return getattr(camera, "camera_info_topic", "") or camera_topic(_name(camera), "camera_info")


def marker_poses_topic(camera: str) -> str:
    """Marker poses (PoseArray, scenario marker order)."""
    return camera_topic(camera, "marker_poses")


def marker_corners_topic(camera: str) -> str:
    """Refined marker corners (PolygonStamped)."""
    return camera_topic(camera, "marker_corners")


def tracker_info_topic(camera: str) -> str:
    """CameraInfo the tracker used for a frame (reliable, same stamp as the detections)."""
    return camera_topic(camera, "marker_camera_info")


def annotated_topic(camera: str) -> str:
    """Annotated image for operators."""
    return camera_topic(camera, "image_annotated")


@dataclass(frozen=True)
class TopicSpec:
    """One row of the topic table."""

    name: str
    type: str
    qos: str
    publisher: str
    subscribers: str
    about: str


TOPICS: tuple[TopicSpec, ...] = (
    TopicSpec(
        CLOCK_TOPIC,
        "rosgraph_msgs/msg/Clock",
        "clock",
        "sim_hardware",
        "recorder, nodes with use_sim_time (controller, explorer in real time)",
        "simulation time, one message per control tick",
    ),
    TopicSpec(
        TICK,
        "rosgraph_msgs/msg/Clock",
        "latched",
        "sim_hardware",
        "lockstep participants",
        "the tick the simulator waits on (lockstep)",
    ),
    TopicSpec(
        ACK + "/<node>",
        "sensor_msgs/msg/TimeReference",
        "reliable",
        "each lockstep participant",
        "sim_hardware, the participants downstream of it",
        "'done with tick': header.stamp = tick, time_ref = stamp of last output, source = node",
    ),
    TopicSpec(
        GT_JOINTS,
        "sensor_msgs/msg/JointState",
        "reliable",
        "sim_hardware",
        "camera_sim, recorder, metrics",
        "TRUE joint position/velocity/effort - never for the pipeline",
    ),
    TopicSpec(
        GT_BASE,
        "geometry_msgs/msg/PoseStamped",
        "reliable",
        "sim_hardware",
        "camera_sim, recorder, metrics",
        "TRUE robot base pose in the world (base motion)",
    ),
    TopicSpec(
        GT_EVENTS,
        "std_msgs/msg/String",
        "reliable",
        "sim_hardware",
        "recorder, metrics",
        "TRUE events, JSON {t, kind, ...}: push_start, brake_engaged, brake_blocking, "
        "surface_contact",
    ),
    TopicSpec(
        "/cameras/<cam>/image_raw",
        "sensor_msgs/msg/Image",
        "sensor",
        "camera_sim (or a camera driver)",
        "marker_tracker, recorder",
        "rgb8 from camera_sim; a driver's rgb/bgr(a) 8/16, mono 8/16, Bayer, UYVY/YUYV with any "
        "row padding; frame_id <cam>_optical",
    ),
    TopicSpec(
        "/cameras/<cam>/image_raw/compressed",
        "sensor_msgs/msg/CompressedImage",
        "sensor",
        "a camera driver (image_transport)",
        "marker_tracker (image_transport: compressed); record it with extra_topics",
        "jpeg or png of the same image",
    ),
    TopicSpec(
        "/cameras/<cam>/camera_info",
        "sensor_msgs/msg/CameraInfo",
        "sensor",
        "camera_sim",
        "recorder (later: marker_tracker)",
        "K, P, plumb_bob with zero distortion",
    ),
    TopicSpec(
        "/cameras/<cam>/marker_poses",
        "geometry_msgs/msg/PoseArray",
        "reliable",
        "marker_tracker",
        "state_estimator (methods full, chained), recorder",
        "one pose per configured marker (scenario order); zero quaternion = not seen",
    ),
    TopicSpec(
        "/cameras/<cam>/marker_corners",
        "geometry_msgs/msg/PolygonStamped",
        "reliable",
        "marker_tracker",
        "state_estimator, recorder",
        "4 corners [px] per configured marker; z = id, or -1 if not seen",
    ),
    TopicSpec(
        "/cameras/<cam>/marker_camera_info",
        "sensor_msgs/msg/CameraInfo",
        "reliable",
        "marker_tracker",
        "state_estimator",
        "the CameraInfo each detection used (same stamp)",
    ),
    TopicSpec(
        "/cameras/<cam>/image_annotated",
        "sensor_msgs/msg/Image",
        "sensor",
        "marker_tracker",
        "operators",
        "detections, marker axes, estimated skeleton",
    ),
    TopicSpec(
        ESTIMATE,
        "sensor_msgs/msg/JointState",
        "reliable",
        "state_estimator",
        "controller, recorder",
        "estimated q [rad], qd [rad/s], effort = 1 observable / 0 not (held), stamped with "
        "the image time; "
        "only fresh estimates",
    ),
    TopicSpec(
        ESTIMATE_STD,
        "sensor_msgs/msg/JointState",
        "reliable",
        "state_estimator",
        "recorder",
        "position = 1-sigma [rad], velocity = 1-sigma [rad/s], effort = 1 observable / 0 not",
    ),
    TopicSpec(
        EXTRINSICS,
        "geometry_msgs/msg/PoseArray",
        "latched",
        "state_estimator",
        "marker_tracker, recorder",
        "camera <- base transform per camera (scenario camera order), from the home view",
    ),
    TopicSpec(
        BASE_ESTIMATE,
        "geometry_msgs/msg/PoseWithCovarianceStamped",
        "reliable",
        "state_estimator",
        "recorder",
        "estimated base displacement from its calibrated pose [m] (only when the base is "
        "estimated); "
        "covariance: 1-sigma^2, -1 on the diagonal where not estimated",
    ),
    TopicSpec(
        CONTACT_STATE,
        "std_msgs/msg/Bool",
        "reliable",
        "contact_detector",
        "recorder",
        "in contact",
    ),
    TopicSpec(
        CONTACT_RESIDUAL,
        "sensor_msgs/msg/JointState",
        "reliable",
        "contact_detector",
        "recorder",
        "position = kinematic residual [rad/s], velocity = sheer difference q~ - q_des [rad]",
    ),
    TopicSpec(
        CONTACT_EVENTS,
        "std_msgs/msg/String",
        "reliable",
        "contact_detector",
        "recorder",
        "JSON {t, joints (1-based), first, stop, extends} once per contact (+ once per "
        "joint joining it)",
    ),
    TopicSpec(
        EXPLORER_COMMAND,
        "sensor_msgs/msg/JointState",
        "reliable",
        "constraint_explorer",
        "controller, recorder",
        "per tick: position = exploratory command [rad] while exploring, empty when idle; "
        "frame_id = explore|idle:<constraints published>",
    ),
    TopicSpec(
        EXPLORER_CONSTRAINT,
        "std_msgs/msg/Float64MultiArray",
        "latched",
        "constraint_explorer",
        "controller, recorder",
        "[space 0 joint/1 cartesian, kind 0 none/1 bilateral/2 "
        "unilateral, k, d, "
        "confidence, L (k x d row-major)]; one per exploration space",
    ),
    TopicSpec(
        JOINT_COMMANDS,
        "sensor_msgs/msg/JointState",
        "reliable",
        "controller",
        "sim_hardware, recorder",
        "position [rad] or effort [N m] command, header.stamp = tick it answers",
    ),
    TopicSpec(
        REFERENCE,
        "sensor_msgs/msg/JointState",
        "reliable",
        "controller",
        "recorder",
        "desired q [rad], qd [rad/s] at the stamp",
    ),
    TopicSpec(
        DIAGNOSTICS,
        "diagnostic_msgs/msg/DiagnosticArray",
        "reliable",
        "every node (1 Hz wall time)",
        "recorder, operators",
        "each node's level and why: calibration, lost / blind joints, holds, markers in view, "
        "dropped images, commands refused or limited, recording",
    ),
)


def spec_of(topic: str) -> TopicSpec | None:
    """The table row of a concrete topic name (``<cam>`` / ``<node>`` rows match any camera or
    node), or None."""
    for t in TOPICS:
        if t.name == topic or (
            "<" in t.name and re.fullmatch(re.sub("<[a-z]+>", "[^/]+", t.name), topic)
        ):
            return t
    return None


def in_namespace(name: str) -> str:
    """``name`` as a node creates it, so a graph composes under a namespace: a name of the graph
    (the topic table's, the explorer's service) loses its leading slash and resolves in the
    node's namespace (``/state_estimator/joint_states`` is ``/arm_left/state_estimator/...``
    under ``--namespace arm_left``, itself in the root namespace); any other name (a camera
    driver's image topic or a ros2_control controller given in full) is kept as given."""
    if name.startswith("/") and (name == EXPLORER_SERVICE or spec_of(name) is not None):
        return name[1:]
    return name


def message_class(type_name: str):
    """Python message class of a ROS type name like ``sensor_msgs/msg/Image``."""
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def qos(name: str) -> QoSProfile:
    """QoS profile by its table name (``reliable``, ``sensor``, ``latched``, ``clock``)."""
    return QOS[name]


def markdown_table() -> str:
    """The README topic table."""
    rows = [
        "| topic | type | QoS | publisher | subscribers | content |",
        "|---|---|---|---|---|---|",
    ]
    for t in TOPICS:
        rows.append(
            f"| `{t.name}` | `{t.type}` | {t.qos} | {t.publisher} | {t.subscribers} | {t.about} |"
        )
    return "\n".join(rows)


#: the offered-QoS metadata a bag stores for each QoS name (rosbag2's YAML)
BAG_QOS = {
    "reliable": qos_metadata(True, False, 1000),
    "sensor": qos_metadata(False, False, 5),
    "latched": qos_metadata(True, True, 1),
    "clock": qos_metadata(False, False, 1),
}


def recorded_topics(cameras: list[str], images: bool) -> list[tuple[str, str, str]]:
    """(topic, type, qos) of everything visarm records for a run with these ``cameras``
    (the raw images only with ``images``; never the operators' annotated view, published only
    while someone watches it, a driver's compressed stream, nor the lockstep's own traffic)."""
    out = []
    for t in TOPICS:
        if "<cam>" in t.name:
            if (
                "image_annotated" in t.name
                or t.name.endswith("/compressed")  # a driver's, not the simulator's
                or (not images and "image_raw" in t.name)
            ):
                continue
            out += [(t.name.replace("<cam>", c), t.type, t.qos) for c in cameras]
        elif t.name != TICK and not t.name.startswith(ACK):
            out.append((t.name, t.type, t.qos))
    return out


def parse_topic_specs(entries: list[str]) -> list[tuple[str, str, str]]:
    """(topic, type, qos) of ``'name|type|qos'`` entries (empty ones skipped); ValueError
    naming the entry otherwise."""
    out = []
    for e in entries:
        if not e:
            continue
        parts = e.split("|")
        if len(parts) != 3 or not all(parts):
            raise ValueError(f"extra_topics entry '{e}' is not 'name|type|qos'")
        if parts[2] not in QOS:
            raise ValueError(f"extra_topics entry '{e}': qos must be one of {', '.join(QOS)}")
        out.append(tuple(parts))
    return out


def recorder_qos(name: str) -> QoSProfile:
    """The QoS the recorder subscribes with: the publisher's policy, and for sensor streams a
    deeper local queue (bursts of images are not dropped on the recorder's side)."""
    qos = QOS[name]
    return with_depth(qos, 100) if name == "sensor" else qos
