"""Scenario files: one schema, validated with errors that name file and key.

A scenario (YAML in ``config/scenarios/``) configures a whole run: robot,
home pose, cameras, markers, reference trajectory, controller and the
simulated environment (surfaces, brakes, pushes, base motion). The field
names are a contract; see README "Scenario format".

``load_scenario(path)`` returns a plain ``dict`` with every optional field
filled with its default, so consumers never guess.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any, Callable

import yaml

from .files import FileError, read_yaml, read_yaml_mapping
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


# ---------------------------------------------------------------- checkers
def _num(
    where: str, v: Any, lo: float | None = None, hi: float | None = None, strict_lo: bool = False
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


def _fields(where: str, d: Any, spec: dict[str, Any]) -> dict:
    """Check a mapping against ``spec`` {key: default or _REQUIRED}; no unknown keys."""
    if not isinstance(d, dict):
        raise ScenarioError(f"{where}: expected a mapping, got {type(d).__name__}")
    for k in d:
        if k not in spec:
            raise ScenarioError(f"{where}: unknown key '{k}' (allowed: {', '.join(spec)})")
    out = {}
    for k, default in spec.items():
        if k in d and d[k] is not None:
            out[k] = d[k]
        elif default is _REQUIRED:
            raise ScenarioError(f"{where}: missing required key '{k}'")
        else:
            out[k] = default() if callable(default) else default
    return out


def _list(where: str, v: Any, item: Callable[[str, Any], dict]) -> list:
    if v is None:
        return []
    if not isinstance(v, list):
        raise ScenarioError(f"{where}: expected a list, got {type(v).__name__}")
    return [item(f"{where}[{i}]", x) for i, x in enumerate(v)]


# ---------------------------------------------------------------- sections
def _window(where, d):
    w = _fields(where, d, {"from_s": _REQUIRED, "to_s": _REQUIRED})
    w["from_s"], w["to_s"] = (
        _num(f"{where}.from_s", w["from_s"], 0),
        _num(f"{where}.to_s", w["to_s"], 0),
    )
    if w["to_s"] <= w["from_s"]:
        raise ScenarioError(f"{where}: to_s must be after from_s")
    return w


def _camera(where, d, default):
    spec = {
        "name": _REQUIRED,
        "position": _REQUIRED,
        "look_at": _REQUIRED,
        "up": [0.0, 0.0, 1.0],
        "width": 640,
        "height": 480,
        "fov_deg": 60.0,
        "rate_hz": 30.0,
        "pixel_noise_std": 0.0,
        "dropouts": list,
    }
    merged = {**default, **d} if isinstance(d, dict) else d
    c = _fields(where, merged, spec)
    c["name"] = _str(f"{where}.name", c["name"])
    if not re.fullmatch(r"[a-z][a-z0-9_]*", c["name"]):
        raise ScenarioError(
            f"{where}.name: '{c['name']}' must match [a-z][a-z0-9_]* (it becomes a topic name)"
        )
    for k in ("position", "look_at", "up"):
        c[k] = _vec(f"{where}.{k}", c[k], 3)
    c["width"] = _int(f"{where}.width", c["width"], 16, 4096)
    c["height"] = _int(f"{where}.height", c["height"], 16, 4096)
    c["fov_deg"] = _num(f"{where}.fov_deg", c["fov_deg"], 1, 170)
    c["rate_hz"] = _num(f"{where}.rate_hz", c["rate_hz"], 0, 200, strict_lo=True)
    c["pixel_noise_std"] = _num(f"{where}.pixel_noise_std", c["pixel_noise_std"], 0)
    c["dropouts"] = _list(f"{where}.dropouts", c["dropouts"], _window)
    if sum((a - b) ** 2 for a, b in zip(c["position"], c["look_at"])) < 1e-12:
        raise ScenarioError(f"{where}: position and look_at coincide")
    return c


def _marker(where, d, links):
    m = _fields(
        where,
        d,
        {
            "id": _REQUIRED,
            "link": _REQUIRED,
            "size_m": _REQUIRED,
            "xyz": [0.0, 0.0, 0.0],
            "rpy": [0.0, 0.0, 0.0],
        },
    )
    m["id"] = _int(f"{where}.id", m["id"], 0, 999)
    m["link"] = _str(f"{where}.link", m["link"])
    if m["link"] not in links:
        raise ScenarioError(
            f"{where}.link: unknown link '{m['link']}' (links: {', '.join(links)})"
        )
    m["size_m"] = _num(f"{where}.size_m", m["size_m"], 0, 1, strict_lo=True)
    m["xyz"], m["rpy"] = _vec(f"{where}.xyz", m["xyz"], 3), _vec(f"{where}.rpy", m["rpy"], 3)
    return m


def _trajectory(where, d, n, duration):
    if d is None:
        d = {}
    if not isinstance(d, dict):
        raise ScenarioError(f"{where}: expected a mapping, got {type(d).__name__}")
    kind = _str(f"{where}.type", d.get("type", "hold"), TRAJECTORY_TYPES)
    spec = {"type": "hold"}
    if kind == "sinusoid":
        spec.update(amplitude_deg=_REQUIRED, period_s=_REQUIRED)
    elif kind == "waypoints":
        spec.update(times_s=_REQUIRED, joints_deg=_REQUIRED)
    elif kind == "circle":
        spec.update(
            center=_REQUIRED,
            radius_m=_REQUIRED,
            normal=[0.0, 0.0, 1.0],
            period_s=_REQUIRED,
            approach_s=1.0,
        )
    t = _fields(where, d or {}, spec)
    if kind == "sinusoid":
        t["amplitude_deg"] = _vec(f"{where}.amplitude_deg", t["amplitude_deg"], n)
        p = t["period_s"]
        p = [p] * n if isinstance(p, (int, float)) and not isinstance(p, bool) else p
        t["period_s"] = [
            _num(f"{where}.period_s[{i}]", x, 0, strict_lo=True)
            for i, x in enumerate(_vec(f"{where}.period_s", p, n))
        ]
    elif kind == "waypoints":
        t["times_s"] = _vec(f"{where}.times_s", t["times_s"])
        if len(t["times_s"]) < 1 or any(b <= a for a, b in zip(t["times_s"], t["times_s"][1:])):
            raise ScenarioError(f"{where}.times_s: must be a non-empty, strictly increasing list")
        if not isinstance(t["joints_deg"], list) or len(t["joints_deg"]) != len(t["times_s"]):
            raise ScenarioError(f"{where}.joints_deg: need one row per time ({len(t['times_s'])})")
        t["joints_deg"] = [
            _vec(f"{where}.joints_deg[{i}]", r, n) for i, r in enumerate(t["joints_deg"])
        ]
    elif kind == "circle":
        t["center"], t["normal"] = (
            _vec(f"{where}.center", t["center"], 3),
            _vec(f"{where}.normal", t["normal"], 3),
        )
        if sum(x * x for x in t["normal"]) < 1e-12:
            raise ScenarioError(f"{where}.normal: must be non-zero")
        t["radius_m"] = _num(f"{where}.radius_m", t["radius_m"], 0, strict_lo=True)
        t["period_s"] = _num(f"{where}.period_s", t["period_s"], 0, strict_lo=True)
        t["approach_s"] = _num(f"{where}.approach_s", t["approach_s"], 0)
    return t


#: physical bounds of what a scenario may ask (documented in the README's scenario format)
MAX_PUSH_N = 5000.0  # [N] a push (a hydraulic arm's payload class; more throws any arm)
MAX_PUSH_S = 10.0  # [s]
MAX_BASE_AMPLITUDE_M = 0.1  # [m] base shaking, per axis
MAX_BASE_FREQUENCY_HZ = 20.0  # [Hz]
MAX_CAMERAS = 8
MAX_PIXEL_RATE = 120e6  # [px/s] summed over the cameras (width x height x rate)


def _trajectory_in_limits(where, t, spec, home_deg) -> None:
    """Every reference position within the joint limits: a sinusoid's home +- amplitude, every
    waypoint (a reference outside them would be clipped by the servo; it is refused here)."""
    from .robots import q_to_deg

    lo, hi = q_to_deg(spec, spec.lower), q_to_deg(spec, spec.upper)
    if t["type"] == "sinusoid":
        for i, a in enumerate(t["amplitude_deg"]):
            if home_deg[i] - abs(a) < lo[i] - 1e-6 or home_deg[i] + abs(a) > hi[i] + 1e-6:
                raise ScenarioError(
                    f"{where}.amplitude_deg[{i}]: home {home_deg[i]:g} +- {abs(a):g} leaves the "
                    f"joint limits [{lo[i]:.1f}, {hi[i]:.1f}]"
                )
    elif t["type"] == "waypoints":
        for k, row in enumerate(t["joints_deg"]):
            for i, v in enumerate(row):
                if not lo[i] - 1e-6 <= v <= hi[i] + 1e-6:
                    raise ScenarioError(
                        f"{where}.joints_deg[{k}][{i}]: {v:g} outside the joint limits "
                        f"[{lo[i]:.1f}, {hi[i]:.1f}]"
                    )


def _environment(where, d, n, links, duration):
    e = _fields(
        where, d or {}, {"surfaces": list, "brakes": list, "pushes": list, "base_motion": None}
    )

    def surface(w, s):
        s = _fields(
            w, s, {"point": _REQUIRED, "normal": _REQUIRED, "size_m": 2.0, "friction": 0.2}
        )
        s["point"], s["normal"] = (
            _vec(f"{w}.point", s["point"], 3),
            _vec(f"{w}.normal", s["normal"], 3),
        )
        if sum(x * x for x in s["normal"]) < 1e-12:
            raise ScenarioError(f"{w}.normal: must be non-zero")
        s["size_m"] = _num(f"{w}.size_m", s["size_m"], 0, strict_lo=True)
        s["friction"] = _num(f"{w}.friction", s["friction"], 0, 10)
        return s

    def brake(w, b):
        b = _fields(
            w,
            b,
            {
                "joint": _REQUIRED,
                "angle_deg": _REQUIRED,
                "kind": "unilateral",
                "from_s": 0.0,
                "to_s": None,
                "side": "auto",
            },
        )
        b["joint"] = _int(f"{w}.joint", b["joint"], 1, n)
        b["angle_deg"] = _num(f"{w}.angle_deg", b["angle_deg"])
        b["kind"] = _str(f"{w}.kind", b["kind"], ("unilateral", "bilateral"))
        b["side"] = _str(f"{w}.side", b["side"], ("auto", "lower", "upper"))
        b["from_s"] = _num(f"{w}.from_s", b["from_s"], 0)
        if b["to_s"] is not None:
            b["to_s"] = _num(f"{w}.to_s", b["to_s"], b["from_s"], strict_lo=True)
        return b

    def push(w, p):
        p = _fields(
            w, p, {"time_s": _REQUIRED, "link": _REQUIRED, "force_n": _REQUIRED, "duration_s": 0.2}
        )
        p["time_s"] = _num(f"{w}.time_s", p["time_s"], 0)
        p["link"] = _str(f"{w}.link", p["link"])
        if p["link"] not in links:
            raise ScenarioError(
                f"{w}.link: unknown link '{p['link']}' (links: {', '.join(links)})"
            )
        p["force_n"] = _vec(f"{w}.force_n", p["force_n"], 3)
        if sum(x * x for x in p["force_n"]) > MAX_PUSH_N**2:
            raise ScenarioError(f"{w}.force_n: more than {MAX_PUSH_N:g} N")
        p["duration_s"] = _num(f"{w}.duration_s", p["duration_s"], 0, MAX_PUSH_S, strict_lo=True)
        return p

    e["surfaces"] = _list(f"{where}.surfaces", e["surfaces"], surface)
    e["brakes"] = _list(f"{where}.brakes", e["brakes"], brake)
    e["pushes"] = _list(f"{where}.pushes", e["pushes"], push)
    if e["base_motion"] is not None:
        bm = _fields(
            f"{where}.base_motion",
            e["base_motion"],
            {"amplitude_m": _REQUIRED, "frequency_hz": _REQUIRED},
        )
        bm["amplitude_m"] = [
            _num(
                f"{where}.base_motion.amplitude_m[{i}]",
                x,
                -MAX_BASE_AMPLITUDE_M,
                MAX_BASE_AMPLITUDE_M,
            )
            for i, x in enumerate(_vec(f"{where}.base_motion.amplitude_m", bm["amplitude_m"], 3))
        ]
        bm["frequency_hz"] = _num(
            f"{where}.base_motion.frequency_hz", bm["frequency_hz"], 0, MAX_BASE_FREQUENCY_HZ
        )
        e["base_motion"] = bm
    return e


def load_markers_file(path: Path, links) -> list[dict]:
    """Read a marker layout YAML (``markers: [...]``) and validate it."""
    try:
        d = read_yaml(path, "marker layout file") or {}
    except FileError as e:
        raise ScenarioError(str(e)) from None
    if not isinstance(d, dict):
        raise ScenarioError(f"{path}: expected a mapping with 'markers:'")
    return _list(f"{path}: markers", d.get("markers"), lambda w, m: _marker(w, m, links))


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


def scenario_home_q(s: dict) -> "Any":
    """The scenario's home configuration in model units ([rad], [m] for prismatic joints)."""
    return deg_to_q(get_robot(s["robot"]), s["home_deg"])


def validate_scenario(
    d: Any, source: str = "<scenario>", base_dir: str | Path | None = None
) -> dict:
    """Validate a scenario mapping and return it with every default filled.

    File references (``robot:`` a robot file, ``markers:`` a layout file) are
    relative to ``base_dir`` (default: the folder of ``source`` when it is a
    file, else the working directory) and come back absolute.

    Raises:
        ScenarioError: naming ``source`` and the offending key.
    """
    if base_dir is None:
        base_dir = Path(source).parent if Path(source).is_file() else Path.cwd()
    base_dir = Path(base_dir)
    top = {
        "name": _REQUIRED,
        "robot": _REQUIRED,
        "duration_s": _REQUIRED,
        "seed": 0,
        "home_deg": None,
        "cameras": None,
        "markers": None,
        "marker_dictionary": "DICT_4X4_50",
        "trajectory": None,
        "controller": None,
        "environment": None,
        "description": "",
        "home_hold_s": 0.5,
        "exploration": None,
    }
    try:
        s = _fields(source, d, top)
        s["name"] = _str(f"{source}: name", s["name"])
        s["robot"] = _robot_ref(f"{source}: robot", s["robot"], base_dir)
        spec = get_robot(s["robot"])
        n = spec.n
        links = spec.marker_links
        s["duration_s"] = _num(f"{source}: duration_s", s["duration_s"], 0, 3600, strict_lo=True)
        s["seed"] = _int(f"{source}: seed", s["seed"], 0, 2**31 - 1)
        s["home_deg"] = _vec(
            f"{source}: home_deg",
            list(spec.home_deg) if s["home_deg"] is None else s["home_deg"],
            n,
        )
        for i, (v, lo, hi) in enumerate(
            zip(deg_to_q(spec, s["home_deg"]), spec.lower, spec.upper)
        ):
            if not lo - 1e-9 <= v <= hi + 1e-9:
                raise ScenarioError(
                    f"{source}: home_deg[{i}]: {s['home_deg'][i]} is outside the joint limits"
                )
        s["description"] = str(s["description"])
        s["home_hold_s"] = _num(f"{source}: home_hold_s", s["home_hold_s"], 0, s["duration_s"])
        cams = s["cameras"] if s["cameras"] is not None else [_default_camera(spec)]
        s["cameras"] = _list(f"{source}: cameras", cams, lambda w, c: _camera(w, c, {}))
        if not s["cameras"]:
            raise ScenarioError(f"{source}: cameras: at least one camera is required")
        if len(s["cameras"]) > MAX_CAMERAS:
            raise ScenarioError(
                f"{source}: cameras: {len(s['cameras'])} cameras, at most {MAX_CAMERAS}"
            )
        rate = sum(c["width"] * c["height"] * c["rate_hz"] for c in s["cameras"])
        if rate > MAX_PIXEL_RATE:
            raise ScenarioError(
                f"{source}: cameras: {rate / 1e6:.0f} Mpx/s in total (width x height x rate), "
                f"at most {MAX_PIXEL_RATE / 1e6:.0f}"
            )
        names = [c["name"] for c in s["cameras"]]
        if len(set(names)) != len(names):
            raise ScenarioError(f"{source}: cameras: duplicate camera names {names}")
        s["marker_dictionary"] = _str(
            f"{source}: marker_dictionary", s["marker_dictionary"], MARKER_DICTIONARIES
        )
        if s["markers"] is None:
            if spec.markers_file is None:
                raise ScenarioError(
                    f"{source}: markers: robot '{spec.name}' has no default "
                    "marker layout; "
                    f"make one with `visarm markers suggest {s['robot']} "
                    f"--scenario {source} "
                    "--count 16 --out layout.yaml` and give it as markers: "
                    "layout.yaml"
                )
            s["markers"] = load_markers_file(spec.markers_file, links)
        elif isinstance(s["markers"], str):
            mp = Path(s["markers"]).expanduser()
            s["markers"] = load_markers_file(mp if mp.is_absolute() else base_dir / mp, links)
        else:
            s["markers"] = _list(
                f"{source}: markers", s["markers"], lambda w, m: _marker(w, m, links)
            )
        ids = [m["id"] for m in s["markers"]]
        if len(set(ids)) != len(ids):
            raise ScenarioError(f"{source}: markers: duplicate marker ids {ids}")
        s["trajectory"] = _trajectory(f"{source}: trajectory", s["trajectory"], n, s["duration_s"])
        _trajectory_in_limits(f"{source}: trajectory", s["trajectory"], spec, s["home_deg"])
        c = _fields(
            f"{source}: controller",
            s["controller"] or {},
            {
                "mode": "open_loop",
                "rate_hz": 100.0,
                "space": "joint",
                "kp": 4.0,
                "kd": 0.0,
                "max_lead_deg": 5.0,
                "stale_timeout_s": 0.1,
                "task_kp": 25.0,
                "task_kd": 10.0,
                "null_kp": 25.0,
                "null_kd": 10.0,
                "constraint_normal": None,
                "contact_force_n": 0.0,
                "task": "position",
            },
        )
        c["mode"] = _str(f"{source}: controller.mode", c["mode"], CONTROLLER_MODES)
        c["space"] = _str(f"{source}: controller.space", c["space"], ("joint", "cartesian"))
        c["rate_hz"] = _num(f"{source}: controller.rate_hz", c["rate_hz"], 1, 1000)
        c["kp"] = _num(f"{source}: controller.kp", c["kp"], 0)
        c["kd"] = _num(f"{source}: controller.kd", c["kd"], 0)
        c["max_lead_deg"] = _num(
            f"{source}: controller.max_lead_deg", c["max_lead_deg"], 0, 90, strict_lo=True
        )
        c["stale_timeout_s"] = _num(
            f"{source}: controller.stale_timeout_s", c["stale_timeout_s"], 0, 10, strict_lo=True
        )
        for k in ("task_kp", "task_kd", "null_kp", "null_kd"):  # torque modes [1/s^2], [1/s]
            c[k] = _num(f"{source}: controller.{k}", c[k], 0, 1e4)
        if c["constraint_normal"] is not None:
            c["constraint_normal"] = _vec(
                f"{source}: controller.constraint_normal", c["constraint_normal"], 3
            )
            if sum(x * x for x in c["constraint_normal"]) < 1e-12:
                raise ScenarioError(f"{source}: controller.constraint_normal: must be non-zero")
        c["task"] = _str(f"{source}: controller.task", c["task"], ("position", "pose"))
        c["contact_force_n"] = _num(
            f"{source}: controller.contact_force_n", c["contact_force_n"], 0, 1000
        )
        s["controller"] = c
        x = _fields(
            f"{source}: exploration",
            s["exploration"] or {},
            {
                "on_contact": False,
                "space": "both",
                "joint_amplitude_deg": 5.0,
                "joint_mixed_moves": 28,
                "cartesian_amplitude_m": 0.05,
                "cartesian_grid": 8,
                "move_s": 0.3,
                "settle_s": 0.3,
                "rest_s": 0.3,
                "repeat_after_s": 2.0,
            },
        )
        if not isinstance(x["on_contact"], bool):
            raise ScenarioError(
                f"{source}: exploration.on_contact: expected true or false, got "
                f"{x['on_contact']!r}"
            )
        x["space"] = _str(
            f"{source}: exploration.space", x["space"], ("both", "joint", "cartesian")
        )
        x["joint_amplitude_deg"] = _num(
            f"{source}: exploration.joint_amplitude_deg",
            x["joint_amplitude_deg"],
            0,
            30,
            strict_lo=True,
        )
        x["joint_mixed_moves"] = _int(
            f"{source}: exploration.joint_mixed_moves", x["joint_mixed_moves"], 0, 500
        )
        x["cartesian_amplitude_m"] = _num(
            f"{source}: exploration.cartesian_amplitude_m",
            x["cartesian_amplitude_m"],
            0,
            0.5,
            strict_lo=True,
        )
        x["cartesian_grid"] = _int(
            f"{source}: exploration.cartesian_grid", x["cartesian_grid"], 2, 32
        )
        for k in ("move_s", "settle_s", "rest_s"):
            x[k] = _num(f"{source}: exploration.{k}", x[k], 0, 10, strict_lo=True)
        x["repeat_after_s"] = _num(
            f"{source}: exploration.repeat_after_s", x["repeat_after_s"], 0, 3600
        )
        s["exploration"] = x
        s["environment"] = _environment(
            f"{source}: environment", s["environment"], n, links, s["duration_s"]
        )
    except KeyError as e:  # unknown robot from get_robot
        raise ScenarioError(f"{source}: {e.args[0]}") from None
    except RobotError as e:
        raise ScenarioError(f"{source}: robot: {e}") from None
    return s


def load_scenario(path: str | Path, overrides: dict | None = None) -> dict:
    """Load and validate a scenario YAML file; ``overrides`` replace top-level keys.

    Raises:
        ScenarioError: file missing, not YAML, or invalid (message names file and key).
    """
    p = Path(path)
    d = {**read_yaml_mapping(p, "scenario file", ScenarioError), **(overrides or {})}
    return validate_scenario(d, str(p), base_dir=p.parent)


def dump_scenario(s: dict, path: str | Path) -> None:
    """Write a validated scenario (defaults filled) to ``path``."""
    with open(path, "w") as f:
        yaml.safe_dump(s, f, sort_keys=False)
