"""One codec per overloaded message: what a standard message means on a visarm topic.

visarm carries a few meanings in standard messages (no custom interfaces, so that bags read
anywhere): the lockstep acknowledgement in a ``TimeReference``, the explorer's command, the
reference's probing flag and the estimate's observability flags in ``JointState`` fields. Each
is encoded and decoded here and nowhere else; decoders raise :class:`ValueError` naming the
problem, so that one bad message is one clear warning in the node that received it.
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseArray, PoseWithCovarianceStamped
from sensor_msgs.msg import JointState, TimeReference
from std_msgs.msg import Header, String

from visarm_core import cdr
from visarm_core.authority import CommandAuthority
from visarm_core.estimation import base_transform
from visarm_core.pipeline import View

from .convert import (
    T_from_pose,
    from_time,
    joint_state,
    pose_from_T,
    pose_stamped,
    stamp_ns,
    to_time,
)


# ----------------------------------------------------------------- joint vectors by name
def joint_order(msg_names, names) -> list[int]:
    """Indices into ``msg_names`` of each of ``names``; ValueError naming a missing joint."""
    msg_names = list(msg_names)
    try:
        return [msg_names.index(n) for n in names]
    except ValueError:
        missing = [n for n in names if n not in msg_names]
        raise ValueError(f"joint(s) {missing} not in the message's names {msg_names}") from None


def joint_vector(
    msg: JointState, names, field: str = "position", order: list[int] | None = None
) -> np.ndarray:
    """``msg.<field>`` in the order of ``names`` [rad, rad/s or N m] (``order``: the
    :func:`joint_order` of the message, when known); ValueError when a joint is missing, the
    field is shorter than the names or a value is not finite."""
    values = getattr(msg, field)
    if len(values) != len(msg.name):
        raise ValueError(f"{len(msg.name)} joint names but {len(values)} {field} values")
    v = np.asarray(values, float)[joint_order(msg.name, names) if order is None else order]
    if not np.all(np.isfinite(v)):
        raise ValueError(f"non-finite {field} value(s)")
    return v


# ----------------------------------------------------------------- lockstep acknowledgement
ACK_READY, ACK_DONE = "ready", "done"


@dataclass(frozen=True)
class Ack:
    """A lockstep acknowledgement: ``ready`` (announcing ``source``) or ``done`` with tick
    ``tick_ns``; ``output_ns`` the stamp of the last message ``source`` published (None: none
    yet), ``outputs`` its cumulative count of data messages (None: not counted)."""

    source: str
    kind: str
    tick_ns: int = -1
    output_ns: int | None = None
    outputs: int | None = None


def ack_ready(source: str) -> TimeReference:
    """The ``ready`` announcement of participant ``source``."""
    msg = TimeReference(source=source)
    msg.header.frame_id = ACK_READY
    return msg


def ack_done(
    source: str, tick: Time, last_output: Time | None = None, outputs: int | None = None
) -> TimeReference:
    """``source`` is done with the tick stamped ``tick``; see :class:`Ack`."""
    msg = TimeReference(source=source)
    msg.header.frame_id = ACK_DONE if outputs is None else f"{ACK_DONE}:{int(outputs)}"
    msg.header.stamp = tick
    if last_output is not None:
        msg.time_ref = last_output
    else:
        msg.time_ref.sec = -1
    return msg


def decode_ack(msg: TimeReference) -> Ack:
    """The :class:`Ack` of a message on ``/sim/lockstep/ack``; ValueError when malformed."""
    kind, sep, count = msg.header.frame_id.partition(":")
    if kind == ACK_READY and not sep:
        return Ack(msg.source, ACK_READY)
    if kind != ACK_DONE:
        raise ValueError(f"unknown lockstep ack '{msg.header.frame_id}' from '{msg.source}'")
    if sep and not count.isdigit():
        raise ValueError(f"bad output count in lockstep ack '{msg.header.frame_id}'")
    out = None if msg.time_ref.sec < 0 else stamp_ns(msg.time_ref)
    return Ack(msg.source, ACK_DONE, stamp_ns(msg.header.stamp), out, int(count) if sep else None)


# ----------------------------------------------------------------- the explorer's command
EXPLORE, IDLE = "explore", "idle"


@dataclass(frozen=True)
class ExplorerCommand:
    """The explorer's word for one tick: ``q`` [rad] to command while exploring (None: idle, the
    controller runs its task) and how many constraints it has published so far (the controller
    waits for them before following)."""

    q: np.ndarray | None
    constraints_published: int


def explorer_command(names, t: float, q, constraints_published: int) -> JointState:
    """The explorer's command for tick ``t`` [s]: ``q`` [rad] or None (idle)."""
    frame = f"{EXPLORE if q is not None else IDLE}:{int(constraints_published)}"
    return joint_state(names, t, position=q, frame_id=frame)


def decode_explorer_command(msg: JointState, names) -> ExplorerCommand:
    """The :class:`ExplorerCommand` in ``names`` order; ValueError when malformed."""
    kind, _, n = msg.header.frame_id.partition(":")
    if kind not in (EXPLORE, IDLE) or not n.isdigit():
        raise ValueError(f"unknown explorer command '{msg.header.frame_id}'")
    q = joint_vector(msg, names) if kind == EXPLORE else None
    return ExplorerCommand(q, int(n))


# ----------------------------------------------------------------- the controller's reference
REFERENCE, PROBING = "reference", "exploring"


def reference(names, t, q, qd, probing: bool) -> JointState:
    """The desired joint state at ``t`` [s] (``q`` [rad], ``qd`` [rad/s]); ``probing``: the
    explorer is moving the arm (contacts it makes are the ones it looks for)."""
    return joint_state(names, t, q, qd, frame_id=PROBING if probing else REFERENCE)


def is_probing(msg: JointState) -> bool:
    """Whether a reference was the explorer's probing motion."""
    return msg.header.frame_id == PROBING


# ----------------------------------------------------------------- the state estimate
ESTIMATE, RECALIBRATED = "estimate", "estimate_recalibrated"


def estimate(names, t, q, qd, observable, recalibrated: bool = False) -> JointState:
    """The estimate at ``t`` [s] (or its image's stamp): ``q`` [rad], ``qd`` [rad/s],
    ``effort`` = 1 observable / 0 not (held); ``recalibrated``: the first estimate since the
    estimator refined its calibration (extrinsics, placements, arm model): a step from the one
    before may be that, not motion."""
    frame = RECALIBRATED if recalibrated else ESTIMATE
    return joint_state(names, t, q, qd, np.asarray(observable, float), frame_id=frame)


def estimate_std(names, t, q_std, qd_std, observable) -> JointState:
    """The estimate's 1-sigma: ``position`` [rad], ``velocity`` [rad/s], ``effort`` as above."""
    return joint_state(names, t, q_std, qd_std, np.asarray(observable, float), frame_id="std")


def observable_of(msg: JointState, order) -> np.ndarray | None:
    """The per-joint observability flags an estimate carries in its ``effort`` (1 seen / 0 not:
    that joint holds its last value), in ``order`` (indices into ``msg.name``); None when it
    carries none (bags recorded before the flags)."""
    if len(msg.effort) != len(msg.name):
        return None
    return np.asarray(msg.effort, float)[order] > 0.5


@dataclass(frozen=True)
class Estimate:
    """A decoded estimate: ``q`` [rad], ``qd`` [rad/s] (None when absent) and the flags."""

    t: float
    q: np.ndarray
    qd: np.ndarray | None
    observable: np.ndarray | None
    recalibrated: bool = False


def decode_estimate(msg: JointState, names, velocity: bool = False) -> Estimate:
    """The :class:`Estimate` in ``names`` order (``velocity``: it must carry velocities);
    ValueError when malformed."""
    order = joint_order(msg.name, names)
    q = joint_vector(msg, names, order=order)
    qd = joint_vector(msg, names, "velocity", order) if len(msg.velocity) or velocity else None
    flags = observable_of(msg, order)
    return Estimate(from_time(msg.header.stamp), q, qd, flags, msg.header.frame_id == RECALIBRATED)


# ----------------------------------------------------------------- marker detections
# The tracker's two messages per frame travel as CDR packed here (bytes: a publisher sends them
# as they are, a raw subscription hands them over as they came): 30 markers' corners and poses
# are 150 nested message objects each way in rclpy, their CDR two arrays.
def _cdr_of(msg) -> bytes:
    """The CDR of a message: bytes as they are, a message object serialised."""
    if isinstance(msg, (bytes, bytearray, memoryview)):
        return bytes(msg)
    from rclpy.serialization import serialize_message

    return serialize_message(msg)


# ----------------------------------------------------------------- camera images
# camera_sim's images travel as CDR packed here and the tracker reads them as CDR: a 640 x 480
# rgb8 Image object costs 1.6 ms to fill and 0.6 ms to deserialise in rclpy, its CDR one copy.
@dataclass(frozen=True)
class ImageView:
    """A ``sensor_msgs/Image`` read from its CDR: its fields, ``data`` a view of the bytes."""

    header: Header
    height: int
    width: int
    encoding: str
    is_bigendian: int
    step: int
    data: memoryview


def image(rgb: np.ndarray, stamp: Time, frame_id: str) -> bytes:
    """CDR of an rgb8 ``sensor_msgs/Image`` of an H x W x 3 uint8 array."""
    h, w = rgb.shape[:2]
    body = cdr.header(stamp.sec, stamp.nanosec, frame_id)
    cdr.pad(body, 4)
    body += struct.pack("<II", h, w)
    cdr.put_string(body, "rgb8")
    body += b"\0"  # is_bigendian
    cdr.pad(body, 4)
    body += struct.pack("<II", 3 * w, 3 * w * h)  # step, then the data's length
    return b"".join((cdr.LE, body, np.ascontiguousarray(rgb, np.uint8).data))


def decode_image(msg):
    """An Image as CDR (a raw subscription's bytes) -> :class:`ImageView`; an object (an Image
    or a CompressedImage) as it is. ValueError when the bytes are not an Image."""
    if not isinstance(msg, (bytes, bytearray, memoryview)):
        return msg
    r = cdr.Reader(msg)
    sec, nsec, frame_id = r.header()
    height, width, encoding = r.u32(), r.u32(), r.string()
    bigendian, step = r.u8(), r.u32()
    stamp = Header(stamp=Time(sec=sec, nanosec=nsec), frame_id=frame_id)
    return ImageView(stamp, height, width, encoding, bigendian, step, r.octets())


def header_stamp(msg) -> Time:
    """The header stamp of a message with a header, as an object or as CDR (ValueError when
    the bytes are not such a message)."""
    if not isinstance(msg, (bytes, bytearray, memoryview)):
        return msg.header.stamp
    sec, nsec, _ = cdr.Reader(msg).header()
    return Time(sec=sec, nanosec=nsec)


def marker_corners(header, marker_ids: list[int], corners: dict[int, np.ndarray]) -> bytes:
    """CDR of a ``PolygonStamped``: every configured marker's 4 corners [px] (top-left,
    top-right, bottom-right, bottom-left) as points ``x, y``, ``z`` = the marker id, or
    ``(0, 0, -1)`` when not seen; ``header``: the image's."""
    pts = np.zeros((len(marker_ids), 4, 3), np.float32)
    pts[:, :, 2] = -1.0
    for k, mid in enumerate(marker_ids):
        c = corners.get(mid)
        if c is not None:
            pts[k, :, :2], pts[k, :, 2] = c, mid
    body = cdr.header(header.stamp.sec, header.stamp.nanosec, header.frame_id)
    cdr.put_array(body, pts.reshape(-1, 3), "<f4", 4)
    return cdr.LE + bytes(body)


def decode_marker_corners(msg, marker_ids: list[int]) -> dict[int, np.ndarray]:
    """``{id: 4x2}`` [px] of the markers seen in a :func:`marker_corners` message (CDR or
    object)."""
    r = cdr.Reader(_cdr_of(msg))
    r.header()
    pts = r.array("f4", 3, 4)
    if len(pts) != 4 * len(marker_ids):
        raise ValueError(f"marker_corners has {len(pts)} points, expected {4 * len(marker_ids)}")
    pts = pts.reshape(len(marker_ids), 4, 3).astype(float)
    ids = np.asarray(marker_ids, float)
    seen = np.all(np.round(pts[:, :, 2]) == ids[:, None], axis=1)
    seen &= np.all(np.isfinite(pts[:, :, :2]), axis=(1, 2))
    return {marker_ids[k]: pts[k, :, :2] for k in np.flatnonzero(seen)}


def marker_poses(header, marker_ids: list[int], poses: dict[int, np.ndarray]) -> bytes:
    """CDR of a ``PoseArray``: every configured marker's ``T_cam_marker``; all zeros (the
    quaternion not a rotation) where it was not seen or its pose is ambiguous."""
    from visarm_core.transforms import pos_quat_from_T

    rows = np.zeros((len(marker_ids), 7))
    for k, mid in enumerate(marker_ids):
        if (T := poses.get(mid)) is not None:
            rows[k, :3], rows[k, 3:] = pos_quat_from_T(T)
    body = cdr.header(header.stamp.sec, header.stamp.nanosec, header.frame_id)
    cdr.put_array(body, rows, "<f8", 8)
    return cdr.LE + bytes(body)


def decode_marker_poses(msg, marker_ids: list[int]) -> dict[int, np.ndarray]:
    """``{id: T_cam_marker}`` of the valid poses (unit quaternion) of a :func:`marker_poses`
    message (CDR or object)."""
    from visarm_core.transforms import T_from_pos_quat

    r = cdr.Reader(_cdr_of(msg))
    r.header()
    rows = r.array("f8", 7, 8)
    if len(rows) != len(marker_ids):
        raise ValueError(f"marker_poses has {len(rows)} poses, expected {len(marker_ids)}")
    unit = np.abs(np.linalg.norm(rows[:, 3:], axis=1) - 1.0) < 1e-3
    unit &= np.all(np.isfinite(rows[:, :3]), axis=1)
    return {marker_ids[k]: T_from_pos_quat(rows[k, :3], rows[k, 3:]) for k in np.flatnonzero(unit)}


def camera_info_K(msg) -> np.ndarray:
    """The 3 x 3 intrinsics ``k`` [px] of a ``sensor_msgs/CameraInfo``, an object or its CDR
    (a raw subscription's: the fields before ``k`` read past); ValueError when malformed."""
    return camera_info_K_size(msg)[0]


def camera_info_K_size(msg) -> tuple[np.ndarray, tuple[int, int]]:
    """``(K, (width, height))`` of a ``sensor_msgs/CameraInfo`` in one read (see
    :func:`camera_info_K`)."""
    if not isinstance(msg, (bytes, bytearray, memoryview)):
        if len(msg.k) != 9:
            raise ValueError(f"camera_info: K has {len(msg.k)} numbers, not 9")
        return np.array(msg.k, float).reshape(3, 3), (int(msg.width), int(msg.height))
    r = cdr.Reader(msg)
    r.header()
    height, width = r.u32(), r.u32()
    r.string()  # distortion_model
    r.array("f8", 1, 8)  # d
    return r.fixed("f8", 9).reshape(3, 3), (int(width), int(height))


def tracker_view(parts: dict, marker_ids: list[int], poses: bool = True) -> View:
    """One camera's tracker output of one image (``parts``: its ``info``, ``corners`` and
    ``poses`` messages, objects or CDR) as the pipeline's :class:`visarm_core.pipeline.View`;
    ``poses`` False: the plates' poses left undecoded (an estimator on corners alone); ValueError
    when a message is malformed."""
    K, size = camera_info_K_size(parts["info"])
    corners = decode_marker_corners(parts["corners"], marker_ids)
    marker_poses = decode_marker_poses(parts["poses"], marker_ids) if poses else {}
    return View(K, corners, marker_poses, size=size if all(size) else None)


# ----------------------------------------------------------------- the base estimate
def base_estimate(b: np.ndarray, std: np.ndarray, stamp) -> PoseWithCovarianceStamped:
    """The base displacement ``b = (v [m], w [rad])`` and its 1-sigma (covariance diagonal =
    sigma^2, -1 where not estimated), relative to the calibrated base pose."""
    R, v = base_transform(b)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, v
    msg = PoseWithCovarianceStamped()
    msg.header.stamp, msg.header.frame_id = stamp, "base_calibrated"
    msg.pose.pose = pose_from_T(T)
    msg.pose.covariance = (
        np.diag(np.where(np.isfinite(std), np.square(std), -1.0)).reshape(-1).tolist()
    )
    return msg


# ----------------------------------------------------------------- diagnostics
LEVELS = {
    "ok": DiagnosticStatus.OK,
    "warn": DiagnosticStatus.WARN,
    "error": DiagnosticStatus.ERROR,
}


def diagnostics(
    name: str,
    message: str,
    values: dict,
    t: float | None = None,
    hardware_id: str = "",
    level: str = "ok",
) -> DiagnosticArray:
    """One node's ``/diagnostics`` status (``level`` ok | warn | error), ``values`` as strings,
    stamped ``t`` [s] when given."""
    st = DiagnosticStatus(level=LEVELS[level], name=name, message=message, hardware_id=hardware_id)
    st.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
    msg = DiagnosticArray(status=[st])
    if t is not None:
        msg.header.stamp = to_time(t)
    return msg


def decode_diagnostics(msg: DiagnosticArray) -> list[tuple[str, str, str, dict]]:
    """``(name, level ok|warn|error|stale, message, values)`` of each status of a
    :func:`diagnostics` message (or any node's)."""

    def code(level) -> int:  # rclpy gives a byte, the bag's CDR decoder an integer
        return level[0] if isinstance(level, (bytes, bytearray)) else int(level)

    names = {code(v): k for k, v in LEVELS.items()}
    return [
        (
            st.name,
            names.get(code(st.level), "stale"),
            st.message,
            {kv.key: kv.value for kv in st.values},
        )
        for st in msg.status
    ]


def health(statuses) -> dict:
    """Per node, from its ``(name, level, message, values)`` statuses in order: the last level,
    message and values, and how many reports were warn / error (``visarm run``'s health
    summary)."""
    out: dict = {}
    for name, level, message, values in statuses:
        h = out.setdefault(name, {"level": level, "message": message, "warn": 0, "error": 0})
        h["level"], h["message"], h["values"] = level, message, dict(values)
        if level in ("warn", "error"):
            h[level] += 1
    return out


# ----------------------------------------------------------------- the arm's commands
SIGNED = "cmd:"


def sign_command(msg: JointState, authority: CommandAuthority) -> JointState:
    """Sign a command (its stamp, names and values as they are now) with the run's key."""
    tag = authority.tag(stamp_ns(msg.header.stamp), list(msg.name), msg.position, msg.effort)
    msg.header.frame_id = SIGNED + tag
    return msg


def joint_command(
    names, stamp: Time, kind: str, values, authority: CommandAuthority
) -> JointState:
    """A command for the arm (``kind`` ``position`` [rad] or ``effort`` [N m]) stamped
    ``stamp`` (the tick it answers), signed with the run's ``authority``."""
    msg = JointState(name=list(names))
    msg.header.stamp = stamp
    setattr(msg, kind, [float(x) for x in values])
    return sign_command(msg, authority)


def command_signed(msg: JointState, authority: CommandAuthority) -> bool:
    """Whether a command carries a valid signature of the run's ``authority``."""
    fid = msg.header.frame_id
    if not fid.startswith(SIGNED):
        return False
    tag = fid[len(SIGNED) :]
    return authority.check(
        stamp_ns(msg.header.stamp), list(msg.name), msg.position, msg.effort, tag
    )


# ----------------------------------------------------------------- ros2_control commands
def ros2_control_topic(controller: str, interface: str) -> tuple[str, type]:
    """The topic and message type a ros2_control controller takes commands on: ``interface``
    position or effort: ``<controller>/commands`` (forward_command_controller's
    Float64MultiArray); trajectory: ``<controller>/joint_trajectory`` (JointTrajectory). Relative
    to the node's namespace, as a namespaced ros2_control's controllers are (``/<controller>``
    in the root namespace; a ``controller`` given in full, ``/ns/name``, is kept)."""
    from std_msgs.msg import Float64MultiArray
    from trajectory_msgs.msg import JointTrajectory

    if interface == "trajectory":
        return f"{controller}/joint_trajectory", JointTrajectory
    return f"{controller}/commands", Float64MultiArray


def ros2_control_command(interface: str, values, order: list[str], names, period_s: float):
    """``values`` (model order, ``names``) as the driver takes them, in its joint ``order``: a
    Float64MultiArray, or a one-point JointTrajectory reached in ``period_s`` [s]."""
    from std_msgs.msg import Float64MultiArray
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    data = [float(values[list(names).index(j)]) for j in order]
    if interface != "trajectory":
        return Float64MultiArray(data=data)
    ns = int(round(period_s * 1e9))
    point = JointTrajectoryPoint(positions=data)
    point.time_from_start.sec, point.time_from_start.nanosec = divmod(ns, 1_000_000_000)
    return JointTrajectory(joint_names=list(order), points=[point])


def decode_ros2_control(msg, interface: str, order: list[str]) -> JointState:
    """A driver's command as the equivalent unsigned JointState (``position`` or ``effort``,
    joint names from ``order`` or the trajectory's), for :func:`parse_joint_command`'s checks;
    ValueError when the message cannot be one (a trajectory without exactly one point)."""
    kind = "effort" if interface == "effort" else "position"
    if interface == "trajectory":
        if len(msg.points) != 1:
            raise ValueError(f"a trajectory of {len(msg.points)} points (this arm takes one)")
        names, data = list(msg.joint_names), list(msg.points[0].positions)
    else:
        names, data = list(order), list(msg.data)
        if len(data) != len(names):
            raise ValueError(f"{len(data)} values for {len(names)} joints")
    out = JointState(name=names)
    setattr(out, kind, [float(x) for x in data])
    return out


def extrinsics(T: dict[str, np.ndarray], cameras: list[str]) -> PoseArray:
    """The camera extrinsics ``cT_0`` (base -> camera, 4x4), one pose per camera in the
    scenario's camera order."""
    msg = PoseArray()
    msg.header.frame_id = "base"
    msg.poses = [pose_from_T(T[n]) for n in cameras]
    return msg


def decode_extrinsics(msg: PoseArray, cameras: list[str]) -> dict[str, np.ndarray]:
    """``{camera: cT_0}`` of an :func:`extrinsics` message (cameras in the scenario's order);
    ValueError when it does not have one pose per camera."""
    if len(msg.poses) != len(cameras):
        raise ValueError(f"expected {len(cameras)} camera poses, got {len(msg.poses)}")
    return {c: T_from_pose(p) for c, p in zip(cameras, msg.poses)}


def event(d: dict) -> String:
    """An event (ground truth's, a detected contact): a JSON object with at least ``t`` [s]
    and ``kind``, in a ``std_msgs/String``."""
    return String(data=json.dumps(d))


def decode_event(msg: String) -> dict:
    """The object of an :func:`event` message; ValueError when it is not JSON, not an object,
    or lacks a numeric ``t``."""
    try:
        d = json.loads(msg.data)
    except ValueError as e:
        raise ValueError(f"not JSON: {e}") from None
    if not isinstance(d, dict) or isinstance(d.get("t"), bool):
        raise ValueError("expected a JSON object with 't'")
    if not isinstance(d.get("t"), (int, float)) or not math.isfinite(d["t"]):
        raise ValueError(f"'t' must be a finite number, got {d.get('t')!r}")
    return d


def ground_truth(names, t: float, T_base: np.ndarray, q, qd, tau) -> tuple:
    """The simulator's TRUE state at ``t`` [s] (for rendering, metrics and tests only): the
    base pose in the world (PoseStamped) and the joints (JointState: q [rad], qd [rad/s],
    effort = the torques applied [N m], frame ``ground_truth``)."""
    return pose_stamped(T_base, t, "world"), joint_state(
        names, t, q, qd, tau, frame_id="ground_truth"
    )
