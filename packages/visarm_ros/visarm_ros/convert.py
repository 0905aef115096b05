"""numpy <-> message conversions (no cv_bridge on PyPI: this is ours)."""

from __future__ import annotations

import functools
import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose, PoseStamped
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from visarm_core.transforms import T_from_pos_quat, pos_quat_from_T


def to_time(t: float | Time) -> Time:
    """builtin_interfaces/Time from seconds (rounded to the nanosecond), or ``t`` itself when it
    is one: a stamp passed on keeps every nanosecond (float seconds of a wall-clock stamp do
    not: 1.8e9 s resolve to about 240 ns)."""
    if isinstance(t, Time):
        return t
    return time_from_ns(int(round(t * 1e9)))


def time_from_ns(ns: int) -> Time:
    """builtin_interfaces/Time from integer nanoseconds (the inverse of :func:`stamp_ns`)."""
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def from_time(stamp: Time) -> float:
    """Seconds from builtin_interfaces/Time."""
    return stamp.sec + stamp.nanosec * 1e-9


def steady_clock():
    """The wall-time (steady) clock for timers that must run whatever the sim time does
    (lockstep resends and watchdogs)."""
    from rclpy.clock import Clock, ClockType

    return Clock(clock_type=ClockType.STEADY_TIME)


def stamp_ns(stamp: Time) -> int:
    """Integer nanoseconds of a stamp (exact comparisons between nodes)."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def image_from_rgb(rgb: np.ndarray, t: float, frame_id: str) -> Image:
    """sensor_msgs/Image (rgb8) from an H x W x 3 uint8 array."""
    h, w = rgb.shape[:2]
    msg = Image(height=h, width=w, encoding="rgb8", is_bigendian=0, step=3 * w)
    msg.header.stamp, msg.header.frame_id = to_time(t), frame_id
    msg.data = np.ascontiguousarray(rgb, dtype=np.uint8).tobytes()
    return msg


def rgb_from_image(msg, max_pixels: int | None = None) -> np.ndarray:
    """H x W x 3 uint8 RGB array of a ``sensor_msgs/Image`` (any encoding
    :mod:`visarm_core.imaging` knows, row padding and byte order honoured) or
    ``sensor_msgs/CompressedImage`` (jpeg, png).

    Raises:
        ValueError: naming the cause (an unsupported encoding, an empty image, one of more
        than ``max_pixels`` pixels, a size mismatch, bytes that do not decode).
    """
    from visarm_core.imaging import decode_compressed, decode_raw

    if hasattr(msg, "format"):  # CompressedImage
        return decode_compressed(msg.format, msg.data, max_pixels)
    return decode_raw(
        msg.encoding, msg.width, msg.height, msg.step, msg.data, bool(msg.is_bigendian), max_pixels
    )


def camera_info(K: np.ndarray, width: int, height: int, t: float, frame_id: str) -> CameraInfo:
    """CameraInfo with intrinsics ``K`` [px], no distortion, P = [K | 0] (as given: unchecked)."""
    msg = CameraInfo(width=width, height=height, distortion_model="plumb_bob")
    msg.header.stamp, msg.header.frame_id = to_time(t), frame_id
    msg.k = [float(x) for x in np.asarray(K).reshape(-1)]
    msg.d = [0.0] * 5
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.p = [float(x) for x in np.c_[np.asarray(K).reshape(3, 3), np.zeros(3)].reshape(-1)]
    return msg


def camera_info_of(lens, t, frame_id: str) -> CameraInfo:
    """CameraInfo of a :class:`visarm_core.lens.Lens` (K, distortion model and D, P; R = I)."""
    msg = CameraInfo(width=lens.width, height=lens.height)
    msg.distortion_model = lens.model or "plumb_bob"
    msg.header.stamp, msg.header.frame_id = to_time(t), frame_id
    msg.k = [float(x) for x in np.asarray(lens.K).reshape(-1)]
    msg.d = [float(x) for x in lens.D] if lens.model else [0.0] * 5
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.p = [float(x) for x in np.asarray(lens.P).reshape(-1)]
    return msg


def ideal_info(msg: CameraInfo, K: np.ndarray) -> CameraInfo:
    """``msg`` as the ideal pinhole camera ``K`` [px] (no distortion, P = [K | 0]), same
    header and size: the camera the tracker's undistorted corners are in."""
    out = camera_info(K, msg.width, msg.height, 0.0, msg.header.frame_id)
    out.header = msg.header
    return out


def lens_of(msg: CameraInfo, rectified: bool = False):
    """The :class:`visarm_core.lens.Lens` a CameraInfo describes (an empty P: [K | 0]; an empty
    or all-zero D: no distortion); ValueError (LensError) naming what is wrong. The same
    calibration gives the same object (a CameraInfo comes with every image)."""
    key = (msg.width, msg.height, tuple(msg.k), tuple(msg.d), tuple(msg.p))
    return _lens(key + (msg.distortion_model, bool(rectified)))


@functools.lru_cache(maxsize=64)
def _lens(key: tuple):
    from visarm_core.lens import Lens, LensError

    width, height, k, d, p, model, rectified = key
    if len(k) != 9:
        raise LensError(f"invalid camera_info: K has {len(k)} numbers, not 9")
    K = np.asarray(k, float).reshape(3, 3)
    P = np.asarray(p, float).reshape(3, 4) if len(p) == 12 else np.c_[K, np.zeros(3)]
    if P[0, 0] == 0:
        P = np.c_[K, np.zeros(3)]
    D = np.asarray(d, float)
    model = model if len(D) and np.any(D != 0) else ""
    try:
        return Lens(int(width), int(height), K, model, D if model else np.zeros(0), P, rectified)
    except LensError as e:
        raise LensError(f"invalid camera_info: {e}") from None


def joint_state(
    names, t: float | Time, position=None, velocity=None, effort=None, frame_id: str = ""
) -> JointState:
    """sensor_msgs/JointState from arrays (omitted fields stay empty), stamped ``t`` [s] or
    with the stamp ``t``."""
    msg = JointState(name=list(names))
    msg.header.stamp, msg.header.frame_id = to_time(t), frame_id
    if position is not None:
        msg.position = [float(x) for x in position]
    if velocity is not None:
        msg.velocity = [float(x) for x in velocity]
    if effort is not None:
        msg.effort = [float(x) for x in effort]
    return msg


def pose_from_T(T: np.ndarray) -> Pose:
    """geometry_msgs/Pose from a 4x4 transform."""
    p, q = pos_quat_from_T(T)
    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in p)
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = (
        float(v) for v in q
    )
    return pose


def T_from_pose(pose: Pose) -> np.ndarray:
    """4x4 transform from geometry_msgs/Pose."""
    o = pose.orientation
    return T_from_pos_quat(
        [pose.position.x, pose.position.y, pose.position.z], [o.x, o.y, o.z, o.w]
    )


def pose_stamped(T: np.ndarray, t: float, frame_id: str) -> PoseStamped:
    """geometry_msgs/PoseStamped from a 4x4 transform."""
    msg = PoseStamped(pose=pose_from_T(T))
    msg.header.stamp, msg.header.frame_id = to_time(t), frame_id
    return msg


class CommandError(ValueError):
    """A joint command was rejected; the message says why."""


def parse_joint_command(
    msg: JointState, joint_names, lower, upper, torque_limit
) -> tuple[str, np.ndarray]:
    """Validate a JointState command; return ``("position"|"effort", values in model order)``.

    Rules: exactly one of ``position``/``effort`` filled; ``name`` empty (then
    values are in model order) or a permutation of the robot's joints; one
    value per joint; all finite; positions within [lower, upper] [rad];
    efforts within +-torque_limit [N m].

    Raises:
        CommandError: naming the first broken rule.
    """
    n = len(joint_names)
    has_p, has_e = len(msg.position) > 0, len(msg.effort) > 0
    if has_p == has_e:
        raise CommandError(
            "exactly one of position or effort must be set"
            if has_p
            else "command has neither position nor effort"
        )
    mode = "position" if has_p else "effort"
    vals = np.array(msg.position if has_p else msg.effort, dtype=float)
    if msg.name:
        names = list(msg.name)
        unknown = [x for x in names if x not in joint_names]
        if unknown:
            raise CommandError(f"unknown joint name(s) {unknown}")
        if len(set(names)) != len(names) or len(names) != n:
            raise CommandError(f"names must list each of the {n} joints once, got {len(names)}")
        if len(vals) != n:
            raise CommandError(f"{len(names)} names but {len(vals)} {mode} values")
        vals = vals[[names.index(j) for j in joint_names]]
    elif len(vals) != n:
        raise CommandError(f"expected {n} {mode} values, got {len(vals)}")
    if not np.all(np.isfinite(vals)):
        raise CommandError(f"non-finite {mode} value(s): {vals.tolist()}")
    if mode == "position":
        bad = np.nonzero((vals < lower - 1e-9) | (vals > upper + 1e-9))[0]
        if len(bad):
            j = int(bad[0])
            raise CommandError(
                f"{joint_names[j]} position {math.degrees(vals[j]):.1f} deg "
                "outside "
                f"[{math.degrees(lower[j]):.1f}, {math.degrees(upper[j]):.1f}] deg"
            )
    else:
        bad = np.nonzero(np.abs(vals) > torque_limit + 1e-9)[0]
        if len(bad):
            j = int(bad[0])
            raise CommandError(
                f"{joint_names[j]} effort {vals[j]:.1f} N m beyond limit {torque_limit[j]:.1f} N m"
            )
    return mode, vals


SPACES, KINDS = ("joint", "cartesian"), ("none", "bilateral", "unilateral")
CONSTRAINT_HEADER = 5


def constraint_msg(space: str, kind: str, L: np.ndarray, confidence: float) -> Float64MultiArray:
    """An estimated constraint as ``std_msgs/Float64MultiArray``.

    Layout: ``data = [space, kind, k, d, confidence, L (k x d, row-major)]`` with
    ``space`` 0 = joint, 1 = cartesian; ``kind`` 0 = none, 1 = bilateral (``L v = 0``),
    2 = unilateral (``L v >= 0``); ``layout.dim`` = ``header`` (5) and ``L`` (k x d).
    """
    L = np.atleast_2d(np.asarray(L, float))
    k, d = (0, L.shape[1]) if L.size == 0 else L.shape
    msg = Float64MultiArray()
    msg.layout.dim = [
        MultiArrayDimension(
            label="header:space,kind,k,d,confidence",
            size=CONSTRAINT_HEADER,
            stride=CONSTRAINT_HEADER + k * d,
        ),
        MultiArrayDimension(label="L", size=k, stride=k * d),
        MultiArrayDimension(label="d", size=d, stride=d),
    ]
    msg.data = [
        float(SPACES.index(space)),
        float(KINDS.index(kind)),
        float(k),
        float(d),
        float(confidence),
        *L.ravel().tolist(),
    ]
    return msg


def parse_constraint(msg: Float64MultiArray) -> tuple[str, str, np.ndarray, float]:
    """``(space, kind, L, confidence)`` of a :func:`constraint_msg`; ValueError naming the
    problem."""
    x = list(msg.data)
    if len(x) < CONSTRAINT_HEADER:
        raise ValueError(
            f"constraint message has {len(x)} values, needs at least {CONSTRAINT_HEADER}"
        )
    sp, kd, k, d = (int(round(v)) for v in x[:4])
    if (
        sp not in (0, 1)
        or kd not in (0, 1, 2)
        or k < 0
        or d <= 0
        or len(x) != CONSTRAINT_HEADER + k * d
    ):
        raise ValueError(
            f"malformed constraint message (space {sp}, kind {kd}, k {k}, d {d}, {len(x)} values)"
        )
    L = np.array(x[CONSTRAINT_HEADER:], float).reshape(k, d)
    if not np.all(np.isfinite(L)):
        raise ValueError("constraint message holds non-finite values")
    return SPACES[sp], KINDS[kd], L, float(x[4])
