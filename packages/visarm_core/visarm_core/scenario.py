"""Scenario files: one typed schema, validated with errors that name file and key.

A scenario (YAML in ``config/scenarios/``) configures a whole run: robot,
home pose, cameras, markers, reference trajectory, controller and the
simulated environment (surfaces, brakes, pushes, base motion, model error). The field
names are a contract; see README "Scenario format".

``load_scenario(path)`` returns a :class:`Scenario`: frozen dataclasses (one per section) with
every optional field filled with its default, so consumers never guess. Each field is defined
once with :func:`key` (default, description, unit, range, choices), as component parameters
are with :func:`visarm_core.params.param`; :func:`read_section` reads a mapping into a section
with the checks its definition names, and a section's ``check`` adds what depends on several
fields. :func:`as_dict` gives the plain mapping back (``dump_scenario``).
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import yaml

from .files import FileError, read_yaml, read_yaml_mapping
from .params import describe
from .robots import RobotError, deg_to_q, get_robot, robot_names


class ScenarioError(ValueError):
    """A scenario file is invalid; the message names the file and the key."""


_REQUIRED = object()
CONTROLLER_MODES = (
    "open_loop",
    "kinematic",
    "pd_gravity",
    "classical_id",
    "projected_id",
    "projected_osc",
)
TRAJECTORY_TYPES = ("sinusoid", "waypoints", "circle", "hold")
MARKER_DICTIONARIES = (
    "DICT_4X4_50",
    "DICT_4X4_100",
    "DICT_5X5_50",
    "DICT_6X6_50",
    "DICT_ARUCO_ORIGINAL",
)


def dictionary_size(name: str) -> int:
    """How many marker ids the ArUco dictionary ``name`` (one of :data:`MARKER_DICTIONARIES`)
    holds: ``DICT_4X4_100`` 100, ``DICT_ARUCO_ORIGINAL`` 1024."""
    tail = name.rsplit("_", 1)[-1]
    return int(tail) if tail.isdigit() else 1024


#: physical bounds of what a scenario may ask (documented in the README's scenario format)
MAX_PUSH_N = 5000.0  # [N] a push (a hydraulic arm's payload class; more throws any arm)
MAX_PUSH_S = 10.0  # [s]
MAX_BASE_AMPLITUDE_M = 0.1  # [m] base shaking, per axis
MAX_BASE_FREQUENCY_HZ = 20.0  # [Hz]
MAX_CAMERAS = 8
MAX_PIXEL_RATE = 120e6  # [px/s] summed over the cameras (width x height x rate)


# ---------------------------------------------------------------- checkers
def _num(
    where: str,
    v: Any,
    lo: float | None = None,
    hi: float | None = None,
    strict_lo: bool = False,
) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ScenarioError(f"{where}: expected a finite number, got {v!r}")
    v = float(v)
    if lo is not None and (v <= lo if strict_lo else v < lo):
        raise ScenarioError(f"{where}: must be {'>' if strict_lo else '>='} {lo}, got {v}")
    if hi is not None and v > hi:
        raise ScenarioError(f"{where}: must be <= {hi}, got {v}")
    return v


def _int(where: str, v: Any, lo: int | None = None, hi: int | None = None) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ScenarioError(f"{where}: expected an integer, got {v!r}")
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise ScenarioError(f"{where}: must be in [{lo}, {hi}], got {v}")
    return v


def _vec(where: str, v: Any, n: int | None = None) -> list[float]:
    if not isinstance(v, (list, tuple)):
        raise ScenarioError(f"{where}: expected a list of numbers, got {v!r}")
    if n is not None and len(v) != n:
        raise ScenarioError(f"{where}: expected {n} numbers, got {len(v)}")
    return [_num(f"{where}[{i}]", x) for i, x in enumerate(v)]


def _str(where: str, v: Any, choices: tuple[str, ...] | None = None) -> str:
    if not isinstance(v, str) or not v:
        raise ScenarioError(f"{where}: expected a non-empty string, got {v!r}")
    if choices is not None and v not in choices:
        raise ScenarioError(f"{where}: '{v}' is not one of {', '.join(choices)}")
    return v


def _list(where: str, v: Any, item: Callable[[str, Any], Any]) -> list:
    if v is None:
        return []
    if not isinstance(v, list):
        raise ScenarioError(f"{where}: expected a list, got {type(v).__name__}")
    return [item(f"{where}[{i}]", x) for i, x in enumerate(v)]


def _known_link(where: str, link: str, ctx: dict) -> None:
    links = ctx.get("links")
    if links is not None and link not in links:
        raise ScenarioError(f"{where}: unknown link '{link}' (links: {', '.join(links)})")


def _nonzero(where: str, v: list[float] | None) -> None:
    if v is not None and sum(x * x for x in v) < 1e-12:
        raise ScenarioError(f"{where}: must be non-zero")


# ---------------------------------------------------------------- the schema pattern
@dataclass(frozen=True)
class Key:
    """One scenario key's definition (see :func:`key`)."""

    required: bool
    description: str
    unit: str
    kind: str  # num | int | str | bool | vec | list | section | any
    low: float | None = None
    high: float | None = None
    strict_low: bool = False
    choices: tuple | None = None
    n: int | str | None = None  # vector length; "joints": the robot's joint count
    item: type | None = None  # the section type of a list / section

    def describe(self) -> str:
        """One line: description, unit, choices, range (as a parameter's)."""
        return describe(
            self.description, self.unit, self.low, self.high, self.choices, self.strict_low
        )


def key(
    default: Any = _REQUIRED,
    description: str = "",
    unit: str = "",
    *,
    kind: str | None = None,
    low: float | None = None,
    high: float | None = None,
    strict_low: bool = False,
    choices: tuple | None = None,
    n: int | str | None = None,
    item: type | None = None,
):
    """A section field holding one scenario key: its ``default`` (none: required),
    ``description`` and ``unit``, bounds ``low`` (``strict_low``: exclusive) / ``high``, the
    allowed ``choices``; ``kind`` when the default does not tell (``vec`` of ``n`` numbers,
    ``list`` / ``section`` of ``item``)."""
    required = default is _REQUIRED
    if kind is None:
        kind = {bool: "bool", int: "int", float: "num", str: "str"}.get(type(default), "any")
    spec = Key(required, description, unit, kind, low, high, strict_low, choices, n, item)
    meta = {"key": spec}
    if required:
        return dataclasses.field(default=None, metadata=meta)
    if isinstance(default, list):
        frozen = tuple(default)
        return dataclasses.field(default_factory=lambda: list(frozen), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


class Section:
    """A typed scenario section: its fields are :func:`key` definitions."""

    def check(self, where: str, ctx: dict) -> None:
        """Checks that involve several fields (or the robot, ``ctx``); ScenarioError."""


def keys(cls) -> dict[str, Key]:
    """``{name: Key}`` of a section type, in order."""
    return {f.name: f.metadata["key"] for f in dataclasses.fields(cls) if "key" in f.metadata}


def _value(spec: Key, where: str, v: Any, ctx: dict) -> Any:
    n = ctx.get("n") if spec.n == "joints" else spec.n
    if spec.kind == "num":
        return _num(where, v, spec.low, spec.high, spec.strict_low)
    if spec.kind == "int":
        return _int(where, v, spec.low, spec.high)
    if spec.kind == "str":
        if v == "" and not spec.required and spec.choices is None:  # optional, left empty
            return v
        return _str(where, v, spec.choices)
    if spec.kind == "bool":
        if not isinstance(v, bool):
            raise ScenarioError(f"{where}: expected true or false, got {v!r}")
        return v
    if spec.kind == "vec":
        out = _vec(where, v, n)
        if spec.low is not None or spec.high is not None:
            for i, x in enumerate(out):
                _num(f"{where}[{i}]", x, spec.low, spec.high, spec.strict_low)
        return out
    if spec.kind == "list":
        return _list(where, v, lambda w, x: read_section(spec.item, w, x, ctx))
    if spec.kind == "section":
        return read_section(spec.item, where, v, ctx)
    return v


def check_keys(where: str, d: Any, allowed, required=()) -> dict:
    """``d`` as a mapping with only ``allowed`` keys and every ``required`` one (a None value
    counts as absent); ScenarioError naming the key otherwise."""
    if not isinstance(d, dict):
        raise ScenarioError(f"{where}: expected a mapping, got {type(d).__name__}")
    for k in d:
        if k not in allowed:
            raise ScenarioError(f"{where}: unknown key '{k}' (allowed: {', '.join(allowed)})")
    for k in required:
        if d.get(k) is None:
            raise ScenarioError(f"{where}: missing required key '{k}'")
    return d


def read_section(cls: type, where: str, d: Any, ctx: dict | None = None, sep: str = "."):
    """A ``cls`` section of the mapping ``d`` (None: all defaults): unknown and missing keys,
    types, ranges and choices checked as the definitions say, then ``cls.check``; the errors
    name ``where`` and the key (``where`` + ``sep`` + key)."""
    ctx = ctx or {}
    spec = keys(cls)
    d = check_keys(where, {} if d is None else d, spec, [k for k, s in spec.items() if s.required])
    values = {}
    for name, s in spec.items():
        if d.get(name) is not None:
            values[name] = _value(s, f"{where}{sep}{name}", d[name], ctx)
    obj = cls(**values)
    obj.check(where, ctx)
    return obj


def as_dict(section) -> dict:
    """The plain mapping of a section (a scenario: what ``dump_scenario`` writes), keys whose
    value is None left out (None means "the default"): it validates back to the same section."""

    def plain(v):
        if dataclasses.is_dataclass(v):
            return {
                f.name: plain(getattr(v, f.name))
                for f in dataclasses.fields(v)
                if getattr(v, f.name) is not None
            }
        return [plain(x) for x in v] if isinstance(v, (list, tuple)) else v

    return plain(section)


# ---------------------------------------------------------------- sections
@dataclass(frozen=True)
class Window(Section):
    """A time window [s] (a camera's dropout)."""

    from_s: float = key(description="start", unit="s", kind="num", low=0.0)
    to_s: float = key(description="end", unit="s", kind="num", low=0.0)

    def check(self, where, ctx):
        if self.to_s <= self.from_s:
            raise ScenarioError(f"{where}: to_s must be after from_s")


_VEC3 = {"kind": "vec", "n": 3}


@dataclass(frozen=True)
class ImagingConfig(Section):
    """What a real camera's images suffer (camera_sim applies it; seeded per camera and frame):
    see :mod:`visarm_core.defects`."""

    hot_pixels: int = key(
        0, "saturated single pixels per frame (radiation specks)", low=0, high=100000
    )
    streaks: int = key(0, "bright streaks per frame (particle tracks)", low=0, high=1000)
    streak_px: float = key(12.0, "a streak's length", "px", low=1, high=500)
    gain: float = key(1.0, "intensity gain", low=0.05, high=20)
    gamma: float = key(1.0, "gamma applied to the intensities", low=0.1, high=10)
    illumination: float = key(
        0.0, "illumination change amplitude (fraction, sinusoidal)", low=0, high=0.9
    )
    illumination_period_s: float = key(
        10.0, "period of the illumination change", "s", low=0, strict_low=True, high=3600
    )
    smoke: int = key(0, "smoke or dust blobs drifting over the view", low=0, high=50)
    smoke_opacity: float = key(0.5, "the blobs' opacity", low=0, high=1)
    smoke_radius_px: float = key(60.0, "the blobs' radius", "px", low=1, high=2000)
    jpeg_quality: int = key(0, "JPEG compression quality (0: none)", low=0, high=100)
    drop_fraction: float = key(0.0, "frames lost at random", low=0, high=0.9)
    stamp_jitter_s: float = key(
        0.0,
        "a frame is taken up to this long before its stamp (uniform, per frame: a driver that "
        "stamps on arrival)",
        "s",
        low=0,
        high=0.1,
    )
    subframe_s: float = key(
        0.004,
        "time between the sub-frame renders that make motion blur and rolling shutter",
        "s",
        low=0.0005,
        high=0.05,
    )


@dataclass(frozen=True)
class CameraConfig(Section):
    """One camera: pose, intrinsics, rate, noise, dropouts."""

    name: str = key(description="camera name (a topic name: [a-z][a-z0-9_]*)", kind="str")
    position: list = key(description="optical centre in the world", unit="m", **_VEC3)
    look_at: list = key(description="the point it looks at", unit="m", **_VEC3)
    up: list = key([0.0, 0.0, 1.0], "the image's up direction", **_VEC3)
    width: int = key(640, "image width", "px", low=16, high=4096)
    height: int = key(480, "image height", "px", low=16, high=4096)
    fov_deg: float = key(60.0, "vertical field of view", "deg", low=1, high=170)
    rate_hz: float = key(30.0, "frame rate", "Hz", low=0, high=200, strict_low=True)
    pixel_noise_std: float = key(0.0, "Gaussian pixel noise 1-sigma (0-255 scale)", low=0)
    dropouts: list = key([], "windows with no image at all", kind="list", item=Window)
    image_topic: str = key(
        "", "the driver's image topic (default /cameras/<name>/image_raw)", kind="str"
    )
    camera_info_topic: str = key(
        "", "the driver's CameraInfo topic (default /cameras/<name>/camera_info)", kind="str"
    )
    calibration_file: str = key(
        "",
        "a ROS camera calibration YAML (relative to the scenario): the lens the simulator renders"
        " through; width, height and fov_deg come from it",
        kind="str",
    )
    rectified: bool = key(
        False, "its images are already rectified: corners taken as they are, in P", kind="bool"
    )
    exposure_s: float = key(
        0.0, "exposure time (motion blur; 0: an instant)", "s", low=0, high=0.1
    )
    readout_s: float = key(
        0.0,
        "rolling shutter: time from the first row's readout to the last's (0: global shutter). "
        "A frame is stamped when its last row is read (V4L2's default)",
        "s",
        low=0,
        high=0.1,
    )
    imaging: ImagingConfig = key(
        None,
        "imaging defects camera_sim renders (none: ideal)",
        kind="section",
        item=ImagingConfig,
    )

    def check(self, where, ctx):
        for k in ("image_topic", "camera_info_topic"):
            v = getattr(self, k)
            if v and not re.fullmatch(r"/?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*", v):
                raise ScenarioError(f"{where}.{k}: '{v}' is not a ROS topic name")
        if not re.fullmatch(r"[a-z][a-z0-9_]*", self.name):
            raise ScenarioError(
                f"{where}.name: '{self.name}' must match [a-z][a-z0-9_]* (it becomes a topic name)"
            )
        if sum((a - b) ** 2 for a, b in zip(self.position, self.look_at)) < 1e-12:
            raise ScenarioError(f"{where}: position and look_at coincide")


@dataclass(frozen=True)
class MarkerConfig(Section):
    """One marker plate on a link."""

    id: int = key(description="ArUco id", kind="int", low=0, high=999)
    link: str = key(description="the link it is fixed to", kind="str")
    size_m: float = key(
        description="black square's side",
        unit="m",
        kind="num",
        low=0,
        high=1,
        strict_low=True,
    )
    xyz: list = key([0.0, 0.0, 0.0], "position in the link frame", "m", **_VEC3)
    rpy: list = key(
        [0.0, 0.0, 0.0],
        "orientation in the link frame (roll, pitch, yaw)",
        "rad",
        **_VEC3,
    )

    def check(self, where, ctx):
        _known_link(f"{where}.link", self.link, ctx)


@dataclass(frozen=True)
class TrajectoryConfig(Section):
    """The reference: which keys a type takes is :data:`TRAJECTORY_KEYS`."""

    type: str = key("hold", "the reference's kind", choices=TRAJECTORY_TYPES)
    amplitude_deg: list | None = key(
        None, "sinusoid: amplitude per joint", "deg", kind="vec", n="joints"
    )
    period_s: Any = key(
        None, "sinusoid: period (one, or per joint); circle: period", "s", kind="any"
    )
    times_s: list | None = key(None, "waypoints: times, strictly increasing", "s", kind="vec")
    joints_deg: list | None = key(
        None, "waypoints: one row of joint angles per time", "deg", kind="any"
    )
    center: list | None = key(None, "circle: centre", "m", kind="vec", n=3)
    radius_m: float | None = key(None, "circle: radius", "m", kind="num", low=0, strict_low=True)
    normal: list | None = key(None, "circle: plane normal (default +z)", kind="vec", n=3)
    approach_s: float | None = key(
        None, "circle: time to reach the circle", "s", kind="num", low=0
    )


#: the keys of each trajectory type: required ones, and optional ones with their default
TRAJECTORY_KEYS = {
    "hold": ({}, {}),
    "sinusoid": ({"amplitude_deg", "period_s"}, {}),
    "waypoints": ({"times_s", "joints_deg"}, {}),
    "circle": (
        {"center", "radius_m", "period_s"},
        {"normal": [0.0, 0.0, 1.0], "approach_s": 1.0},
    ),
}


def _trajectory(where: str, d: Any, n: int) -> TrajectoryConfig:
    d = {} if d is None else d
    if not isinstance(d, dict):
        raise ScenarioError(f"{where}: expected a mapping, got {type(d).__name__}")
    kind = _str(f"{where}.type", d.get("type", "hold"), TRAJECTORY_TYPES)
    required, optional = TRAJECTORY_KEYS[kind]
    allowed = ["type"] + [k for k in keys(TrajectoryConfig) if k in required or k in optional]
    check_keys(where, d, allowed, [k for k in keys(TrajectoryConfig) if k in required])
    d = {**optional, **{k: v for k, v in d.items() if v is not None}}
    spec, ctx = keys(TrajectoryConfig), {"n": n}
    t = {k: _value(spec[k], f"{where}.{k}", v, ctx) for k, v in d.items() if k != "type"}
    if kind == "sinusoid":
        p = t["period_s"]
        p = [p] * n if isinstance(p, (int, float)) and not isinstance(p, bool) else p
        t["period_s"] = [
            _num(f"{where}.period_s[{i}]", x, 0, strict_lo=True)
            for i, x in enumerate(_vec(f"{where}.period_s", p, n))
        ]
    elif kind == "waypoints":
        times = t["times_s"]
        if len(times) < 1 or any(b <= a for a, b in zip(times, times[1:])):
            raise ScenarioError(f"{where}.times_s: must be a non-empty, strictly increasing list")
        rows = t["joints_deg"]
        if not isinstance(rows, list) or len(rows) != len(times):
            raise ScenarioError(f"{where}.joints_deg: need one row per time ({len(times)})")
        t["joints_deg"] = [_vec(f"{where}.joints_deg[{i}]", r, n) for i, r in enumerate(rows)]
    elif kind == "circle":
        _nonzero(f"{where}.normal", t["normal"])
        t["period_s"] = _num(f"{where}.period_s", t["period_s"], 0, strict_lo=True)
    return TrajectoryConfig(type=kind, **t)


def _trajectory_in_limits(where, t: TrajectoryConfig, spec, home_deg) -> None:
    """Every reference position within the joint limits: a sinusoid's home +- amplitude, every
    waypoint (a reference outside them would be clipped by the servo; it is refused here)."""
    from .robots import q_to_deg

    lo, hi = q_to_deg(spec, spec.lower), q_to_deg(spec, spec.upper)
    if t.type == "sinusoid":
        for i, a in enumerate(t.amplitude_deg):
            if home_deg[i] - abs(a) < lo[i] - 1e-6 or home_deg[i] + abs(a) > hi[i] + 1e-6:
                raise ScenarioError(
                    f"{where}.amplitude_deg[{i}]: home {home_deg[i]:g} +- {abs(a):g} leaves the "
                    f"joint limits [{lo[i]:.1f}, {hi[i]:.1f}]"
                )
    elif t.type == "waypoints":
        for k, row in enumerate(t.joints_deg):
            for i, v in enumerate(row):
                if not lo[i] - 1e-6 <= v <= hi[i] + 1e-6:
                    raise ScenarioError(
                        f"{where}.joints_deg[{k}][{i}]: {v:g} outside the joint limits "
                        f"[{lo[i]:.1f}, {hi[i]:.1f}]"
                    )


@dataclass(frozen=True)
class ControllerConfig(Section):
    """The control law and its gains (the controller node)."""

    mode: str = key("open_loop", "the control law", choices=CONTROLLER_MODES)
    rate_hz: float = key(100.0, "command rate", "Hz", low=1, high=1000)
    space: str = key(
        "joint",
        "kinematic mode: joint or Cartesian steps",
        choices=("joint", "cartesian"),
    )
    kp: float = key(4.0, "kinematic mode: correction gain", "1/s", low=0)
    kd: float = key(0.0, "kinematic mode: velocity gain", low=0)
    max_lead_deg: float = key(
        5.0,
        "kinematic mode: most the command leads the estimate",
        "deg",
        low=0,
        high=90,
        strict_low=True,
    )
    stale_timeout_s: float = key(
        0.1,
        "an estimate older than this means hold",
        "s",
        low=0,
        high=10,
        strict_low=True,
    )
    task_kp: float = key(25.0, "torque modes: task stiffness", "1/s^2", low=0, high=1e4)
    task_kd: float = key(10.0, "torque modes: task damping", "1/s", low=0, high=1e4)
    null_kp: float = key(
        25.0, "torque modes: null-space posture stiffness", "1/s^2", low=0, high=1e4
    )
    null_kd: float = key(10.0, "torque modes: null-space damping", "1/s", low=0, high=1e4)
    constraint_normal: list | None = key(
        None, "a surface under the end effector (normal)", kind="vec", n=3
    )
    contact_force_n: float = key(
        0.0, "projected modes: force pressed on the surface", "N", low=0, high=1000
    )
    task: str = key("position", "torque modes: the task", choices=("position", "pose"))

    def check(self, where, ctx):
        _nonzero(f"{where}.constraint_normal", self.constraint_normal)


@dataclass(frozen=True)
class ExplorationSettings(Section):
    """When and how the constraint explorer explores."""

    on_contact: bool = key(False, "explore after every detected contact")
    space: str = key("both", "what to explore", choices=("both", "joint", "cartesian"))
    joint_amplitude_deg: float = key(
        5.0, "joint moves' amplitude", "deg", low=0, high=30, strict_low=True
    )
    joint_mixed_moves: int = key(28, "random mixed joint directions", low=0, high=500)
    cartesian_amplitude_m: float = key(
        0.05, "Cartesian moves' amplitude", "m", low=0, high=0.5, strict_low=True
    )
    cartesian_grid: int = key(8, "Cartesian directions per circle", low=2, high=32)
    move_s: float = key(0.3, "one move", "s", low=0, high=10, strict_low=True)
    settle_s: float = key(0.3, "settling after a move", "s", low=0, high=10, strict_low=True)
    rest_s: float = key(0.3, "rest between moves", "s", low=0, high=10, strict_low=True)
    repeat_after_s: float = key(
        2.0, "no new exploration this soon after one", "s", low=0, high=3600
    )
    max_s: float = key(
        30.0, "time budget of one space's exploration: the first moves that fit", "s",
        low=1, high=3600,
    )  # fmt: skip
    implicated_only: bool = key(
        True, "joint space: explore only the joints the contact implicated (when few)"
    )
    max_implicated: int = key(
        2, "more joints implicated than this is ambiguous: every joint, implicated first",
        low=1, high=64,
    )  # fmt: skip


@dataclass(frozen=True)
class SurfaceConfig(Section):
    """A rigid slab the arm can touch."""

    point: list = key(description="a point on the surface", unit="m", **_VEC3)
    normal: list = key(description="its outward normal", **_VEC3)
    size_m: float = key(2.0, "side of the slab", "m", low=0, strict_low=True)
    friction: float = key(0.2, "friction coefficient", low=0, high=10)

    def check(self, where, ctx):
        _nonzero(f"{where}.normal", self.normal)


@dataclass(frozen=True)
class BrakeConfig(Section):
    """A joint brake (a constraint to discover)."""

    joint: int = key(description="joint number, 1-based (1 to the joint count)", kind="any")
    angle_deg: float = key(description="where it engages", unit="deg", kind="num")
    kind: str = key("unilateral", "blocks one side or both", choices=("unilateral", "bilateral"))
    from_s: float = key(0.0, "active from", "s", low=0)
    to_s: float | None = key(None, "active until (none: to the end)", "s", kind="num")
    side: str = key(
        "auto", "the side a unilateral brake blocks", choices=("auto", "lower", "upper")
    )

    def check(self, where, ctx):
        _int(f"{where}.joint", self.joint, 1, ctx.get("n"))
        if self.to_s is not None:
            _num(f"{where}.to_s", self.to_s, self.from_s, strict_lo=True)


@dataclass(frozen=True)
class PushConfig(Section):
    """An external push on a link (a contact to detect)."""

    time_s: float = key(description="start", unit="s", kind="num", low=0)
    link: str = key(description="the link pushed", kind="str")
    force_n: list = key(description="the force in the world frame", unit="N", **_VEC3)
    duration_s: float = key(0.2, "how long", "s", low=0, high=MAX_PUSH_S, strict_low=True)

    def check(self, where, ctx):
        _known_link(f"{where}.link", self.link, ctx)
        if sum(x * x for x in self.force_n) > MAX_PUSH_N**2:
            raise ScenarioError(f"{where}.force_n: more than {MAX_PUSH_N:g} N")


@dataclass(frozen=True)
class BaseMotionConfig(Section):
    """The mobile base's shaking (a sinusoid per axis)."""

    amplitude_m: list = key(
        description="amplitude per axis",
        unit="m",
        low=-MAX_BASE_AMPLITUDE_M,
        high=MAX_BASE_AMPLITUDE_M,
        **_VEC3,
    )
    frequency_hz: float = key(
        description="frequency",
        unit="Hz",
        kind="num",
        low=0,
        high=MAX_BASE_FREQUENCY_HZ,
    )


@dataclass(frozen=True)
class ModelErrorConfig(Section):
    """How the simulated arm differs from its URDF, the model every other component uses (a
    real arm's machining, assembly and zero-setting errors): each actuated joint's origin
    lengthened or shortened by ``link_length_mm`` along itself (joints whose origin has a
    translation), each revolute joint's zero turned by ``joint_offset_deg``, each sign drawn
    from the run's seed (:func:`visarm_core.robots.model_error_urdf`)."""

    link_length_mm: float = key(0.0, "every link length's error", "mm", low=0, high=50)
    joint_offset_deg: float = key(0.0, "every joint zero's error", "deg", low=0, high=10)


@dataclass(frozen=True)
class EnvironmentConfig(Section):
    """What the simulated cell holds besides the arm."""

    surfaces: list = key([], "rigid slabs", kind="list", item=SurfaceConfig)
    brakes: list = key([], "joint brakes", kind="list", item=BrakeConfig)
    pushes: list = key([], "external pushes", kind="list", item=PushConfig)
    base_motion: BaseMotionConfig | None = key(
        None, "base shaking (none: a fixed base)", kind="section", item=BaseMotionConfig
    )
    model_error: ModelErrorConfig | None = key(
        None, "the simulated arm's errors from its URDF", kind="section", item=ModelErrorConfig
    )
    pipeline_latency_s: float = key(
        0.04,
        "lockstep: the estimate of an image taken at t is used from t + this (a camera "
        "system's latency), rendering, tracking and estimating overlapping the simulation "
        "meanwhile; 0: at t, the three on the tick's critical path",
        "s",
        low=0,
        high=1.0,
    )


@dataclass(frozen=True)
class Scenario(Section):
    """A whole run (README "Scenario format")."""

    name: str = key(description="the scenario's name", kind="str")
    robot: str = key(
        description="a shipped robot's name, or a robot file (absolute path)",
        kind="str",
    )
    duration_s: float = key(
        description="simulated time",
        unit="s",
        kind="num",
        low=0,
        high=3600,
        strict_low=True,
    )
    seed: int = key(0, "the run's random seed", low=0, high=2**31 - 1)
    home_deg: list = key(None, "home pose (default: the robot's)", "deg", kind="vec", n="joints")
    cameras: list = key(None, "the cameras (default: the robot's)", kind="list", item=CameraConfig)
    markers: list = key(
        None,
        "marker plates, or a layout file (default: the robot's)",
        kind="list",
        item=MarkerConfig,
    )
    marker_dictionary: str = key("DICT_4X4_50", "ArUco dictionary", choices=MARKER_DICTIONARIES)
    trajectory: TrajectoryConfig = key(
        None, "the reference", kind="section", item=TrajectoryConfig
    )
    controller: ControllerConfig = key(
        None, "the control law", kind="section", item=ControllerConfig
    )
    environment: EnvironmentConfig = key(
        None,
        "surfaces, brakes, pushes, base motion, model error",
        kind="section",
        item=EnvironmentConfig,
    )
    description: str = key("", "free text", kind="any")
    home_hold_s: float = key(0.5, "held at home first (the cameras calibrate)", "s", low=0)
    exploration: ExplorationSettings = key(
        None, "the constraint explorer", kind="section", item=ExplorationSettings
    )

    def replace(self, **changes) -> "Scenario":
        """A copy with ``changes`` (not re-validated: for values already checked)."""
        return dataclasses.replace(self, **changes)


# ---------------------------------------------------------------- files
def load_markers_file(path: Path, links) -> list[MarkerConfig]:
    """Read a marker layout YAML (``markers: [...]``) and validate it."""
    try:
        d = read_yaml(path, "marker layout file") or {}
    except FileError as e:
        raise ScenarioError(str(e)) from None
    if not isinstance(d, dict):
        raise ScenarioError(f"{path}: expected a mapping with 'markers:'")
    return _list(
        f"{path}: markers",
        d.get("markers"),
        lambda w, m: read_section(MarkerConfig, w, m, {"links": links}),
    )


def _robot_ref(where: str, v: Any, base: Path) -> str:
    """A scenario's ``robot:``: a shipped name as it is, a robot file as an absolute path."""
    v = _str(where, v)
    if v.endswith((".yaml", ".yml")) or "/" in v:
        p = Path(v).expanduser()
        return str((p if p.is_absolute() else base / p).resolve())
    if v not in robot_names():
        raise ScenarioError(
            f"{where}: '{v}' is not one of {', '.join(robot_names())} "
            "(or give the path of a robot file, see config/robots/)"
        )
    return v


def _default_camera(spec) -> dict:
    """The robot file's ``default_camera``, or one that frames the arm at home from the
    front-left-above."""
    if "position" in spec.default_camera:
        return spec.default_camera
    import numpy as np

    from .model import RobotModel

    m = RobotModel(spec)
    q = deg_to_q(spec, spec.home_deg)
    pts = np.array([m.frame_pose(q, lk)[:3, 3] for lk in spec.link_names + (spec.ee_link,)])
    c = (pts.min(0) + pts.max(0)) / 2
    r = max(float(np.linalg.norm(pts.max(0) - pts.min(0))), 0.5)
    d = np.array([1.0, 1.0, 0.5]) / 1.5
    return {
        "name": "cam0",
        **spec.default_camera,
        "position": (c + 2.2 * r * d).round(3).tolist(),
        "look_at": c.round(3).tolist(),
    }


def scenario_home_q(s: Scenario) -> "Any":
    """The scenario's home configuration in model units ([rad], [m] for prismatic joints)."""
    return deg_to_q(get_robot(s.robot), s.home_deg)


def _markers(source: str, v: Any, robot: str, base_dir: Path) -> list[MarkerConfig]:
    spec = get_robot(robot)
    links = spec.marker_links
    if v is None:
        if spec.markers_file is None:
            raise ScenarioError(
                f"{source}: markers: robot '{spec.name}' has no default marker layout; make one "
                f"with `visarm markers suggest {robot} --scenario {source} --count 16 --out "
                "layout.yaml` and give it as markers: layout.yaml"
            )
        out = load_markers_file(spec.markers_file, links)
    elif isinstance(v, str):
        mp = Path(v).expanduser()
        out = load_markers_file(mp if mp.is_absolute() else base_dir / mp, links)
    else:
        ctx = {"links": links}
        out = _list(f"{source}: markers", v, lambda w, m: read_section(MarkerConfig, w, m, ctx))
    ids = [m.id for m in out]
    if len(set(ids)) != len(ids):
        raise ScenarioError(f"{source}: markers: duplicate marker ids {ids}")
    return out


def _with_calibration(where: str, c: CameraConfig, base: Path) -> CameraConfig:
    """``c`` with its calibration file's path absolute and its size and vertical field of view
    from the file (an explicit different size is an error)."""
    if not c.calibration_file:
        return c
    from .lens import LensError, load_calibration

    p = Path(c.calibration_file).expanduser()
    p = (p if p.is_absolute() else base / p).resolve()
    try:
        lens = load_calibration(p)
    except LensError as e:
        raise ScenarioError(f"{where}.calibration_file: {e}") from None
    fy = float(lens.ideal_K[1, 1])
    fov = math.degrees(2 * math.atan(0.5 * lens.height / fy))
    return dataclasses.replace(
        c, calibration_file=str(p), width=lens.width, height=lens.height, fov_deg=fov
    )


def _cameras(source: str, v: Any, spec, base: Path) -> list[CameraConfig]:
    where = f"{source}: cameras"
    raw = v if v is not None else [_default_camera(spec)]
    cams = _list(where, raw, lambda w, c: read_section(CameraConfig, w, c))
    for i, (c, r) in enumerate(zip(cams, raw)):
        if c.calibration_file:
            given = {k: r[k] for k in ("width", "height") if isinstance(r, dict) and k in r}
            cams[i] = _with_calibration(f"{where}[{i}]", c, base)
            for k, val in given.items():
                if val != getattr(cams[i], k):
                    raise ScenarioError(
                        f"{where}[{i}].{k}: {val} differs from the calibration file's "
                        f"{getattr(cams[i], k)}"
                    )
    if not cams:
        raise ScenarioError(f"{where}: at least one camera is required")
    if len(cams) > MAX_CAMERAS:
        raise ScenarioError(f"{where}: {len(cams)} cameras, at most {MAX_CAMERAS}")
    rate = sum(c.width * c.height * c.rate_hz for c in cams)
    if rate > MAX_PIXEL_RATE:
        raise ScenarioError(
            f"{where}: {rate / 1e6:.0f} Mpx/s in total (width x height x rate), at most "
            f"{MAX_PIXEL_RATE / 1e6:.0f}"
        )
    names = [c.name for c in cams]
    if len(set(names)) != len(names):
        raise ScenarioError(f"{where}: duplicate camera names {names}")
    return cams


def validate_scenario(
    d: Any, source: str = "<scenario>", base_dir: str | Path | None = None
) -> Scenario:
    """Validate a scenario mapping and return it typed, with every default filled.

    File references (``robot:`` a robot file, ``markers:`` a layout file) are
    relative to ``base_dir`` (default: the folder of ``source`` when it is a
    file, else the working directory) and come back absolute.

    Raises:
        ScenarioError: naming ``source`` and the offending key.
    """
    if base_dir is None:
        base_dir = Path(source).parent if Path(source).is_file() else Path.cwd()
    base_dir = Path(base_dir)
    spec_keys = keys(Scenario)
    try:
        d = check_keys(source, d, spec_keys, [k for k, s in spec_keys.items() if s.required])
        robot = _robot_ref(f"{source}: robot", d["robot"], base_dir)
        spec = get_robot(robot)
        ctx = {"n": spec.n, "links": spec.marker_links}

        def val(k, default=None):
            v = d.get(k, default)
            return default if v is None else _value(spec_keys[k], f"{source}: {k}", v, ctx)

        duration = val("duration_s")
        home = val("home_deg", list(spec.home_deg))
        for i, (v, lo, hi) in enumerate(zip(deg_to_q(spec, home), spec.lower, spec.upper)):
            if not lo - 1e-9 <= v <= hi + 1e-9:
                raise ScenarioError(
                    f"{source}: home_deg[{i}]: {home[i]} is outside the joint limits"
                )
        hold = d.get("home_hold_s")
        home_hold = _num(f"{source}: home_hold_s", 0.5 if hold is None else hold, 0, duration)
        trajectory = _trajectory(f"{source}: trajectory", d.get("trajectory"), spec.n)
        _trajectory_in_limits(f"{source}: trajectory", trajectory, spec, home)

        def section(k, cls):
            return read_section(cls, f"{source}: {k}", d.get(k), ctx)

        markers = _markers(source, d.get("markers"), robot, base_dir)
        dict_name = val("marker_dictionary", "DICT_4X4_50")
        size, top = dictionary_size(dict_name), max((m.id for m in markers), default=-1)
        if top >= size:
            raise ScenarioError(
                f"{source}: markers: id {top} is not in "
                f"marker_dictionary {dict_name} (ids 0-{size - 1}); choose a larger one, e.g. "
                "DICT_4X4_100"
            )
        return Scenario(
            name=val("name"),
            robot=robot,
            duration_s=duration,
            seed=val("seed", 0),
            home_deg=home,
            cameras=_cameras(source, d.get("cameras"), spec, base_dir),
            markers=markers,
            marker_dictionary=dict_name,
            trajectory=trajectory,
            controller=section("controller", ControllerConfig),
            environment=section("environment", EnvironmentConfig),
            description=str(d.get("description") or ""),
            home_hold_s=home_hold,
            exploration=section("exploration", ExplorationSettings),
        )
    except KeyError as e:  # unknown robot from get_robot
        raise ScenarioError(f"{source}: {e.args[0]}") from None
    except RobotError as e:
        raise ScenarioError(f"{source}: robot: {e}") from None


def sim_only_settings(s: Scenario) -> list[str]:
    """What ``s`` sets that only a simulation has (the cell's environment: surfaces, brakes,
    pushes, base motion, model error; the cameras' pixel noise and dropouts), as ``key: value``
    texts; empty for a scenario a real cell can run (robot, cameras, markers, task)."""
    out = []
    env = s.environment
    for k in ("surfaces", "brakes", "pushes"):
        if getattr(env, k):
            out.append(f"environment.{k}: {len(getattr(env, k))}")
    if env.base_motion is not None:
        out.append("environment.base_motion")
    if env.model_error is not None:
        out.append("environment.model_error")
    for i, c in enumerate(s.cameras):
        if c.pixel_noise_std:
            out.append(f"cameras[{i}].pixel_noise_std: {c.pixel_noise_std}")
        if c.dropouts:
            out.append(f"cameras[{i}].dropouts: {len(c.dropouts)}")
        if c.imaging is not None and c.imaging != ImagingConfig():
            out.append(f"cameras[{i}].imaging")
    return out


def load_scenario(path: str | Path, overrides: dict | None = None) -> Scenario:
    """Load and validate a scenario YAML file; ``overrides`` replace top-level keys.

    Raises:
        ScenarioError: file missing, not YAML, or invalid (message names file and key).
    """
    p = Path(path)
    d = {**read_yaml_mapping(p, "scenario file", ScenarioError), **(overrides or {})}
    return validate_scenario(d, str(p), base_dir=p.parent)


def dump_scenario(s: Scenario, path: str | Path) -> None:
    """Write a validated scenario (defaults filled) to ``path``."""
    with open(path, "w") as f:
        yaml.safe_dump(as_dict(s), f, sort_keys=False)
