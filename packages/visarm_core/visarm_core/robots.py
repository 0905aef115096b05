"""Robot description files: one loader, any URDF arm, no per-robot Python.

A robot file (``config/robots/<name>.yaml``, or any path) names a URDF and
what visarm needs beyond it (home, end effector, actuator limits, markers,
a default camera, an optional contact tip)::

    name: panda
    urdf: pybullet_data/franka_panda/panda.urdf  # this file's dir, absolute or pybullet_data/
    package_paths: {xarm_description: ...}       # resolves package://NAME/... mesh URIs
    base_link: panda_link0                       # optional: the URDF root (or fixed to it)
    ee_link: panda_link8
    joints: [...]                                # optional: the actuated chain base -> ee
    home_deg: [...]
    velocity_limit_rad_s: [...]                  # optional: from the URDF <limit velocity>
    torque_limit_nm: [...]                       # optional: from the URDF <limit effort>
    markers: ../markers/panda.yaml               # optional: none until `markers suggest`
    default_camera: {position: [...], look_at: [...]}
    tool: {sphere_radius_m: 0.015, offset_m: 0.061}  # optional contact tip

The loader parses the URDF itself (so a mistake is one error naming the file
and the element, never a Pinocchio or PyBullet traceback) and writes a
*resolved* copy that the simulator, the renderer and Pinocchio all load:
mesh URIs made absolute, joints off the base -> ee chain (a gripper's
fingers) frozen as fixed joints at their rest position (0 clipped into
their limits), ``continuous`` joints as revolute within +-2 turns (the
estimator needs bounds; Pinocchio's continuous joint has two coordinates),
and the tool link appended. Revolute and prismatic (a telescopic boom)
joints are supported; mimic joints, closed chains, floating and planar
joints are refused. Limits are the *actuator* limits used by the simulator
and the controllers; they may be tighter than the URDF's.
"""

from __future__ import annotations

import functools
import hashlib
import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .files import read_yaml_mapping
from .paths import config_dir
from .transforms import make_T, rpy_from_R


class RobotError(ValueError):
    """A robot file or its URDF is invalid; the message names the file and the element."""


@dataclass(frozen=True)
class Tool:
    """A spherical contact tip: ``link`` fixed ``offset_m`` [m] along ``parent``'s z axis, radius
    [m]."""

    link: str
    parent: str
    sphere_radius_m: float
    offset_m: float


@dataclass(frozen=True)
class RobotSpec:
    """Static description of one robot (from its robot file).

    Attributes:
        name: robot name (a shipped robot's file stem).
        urdf: path of the resolved URDF (what every component loads).
        source: the robot file it came from.
        joint_names: actuated joints in chain order, base -> ee.
        joint_types: ``revolute`` | ``prismatic`` per joint.
        link_names: child link of each joint (same order).
        ee_link: link whose origin is the end-effector point.
        base_link: the URDF root; every pose is in its frame.
        links: every link of the resolved URDF (markers and pushes may name them).
        home_deg: default home configuration [deg] ([mm] for a prismatic joint, see
        :func:`deg_to_q`). lower / upper: joint position limits [rad] ([m] for prismatic).
        velocity_limit: [rad/s] or [m/s]; torque_limit: [N m] or [N].
        markers_file: default marker layout (YAML), or None.
        default_camera: the camera a scenario without ``cameras`` gets.
        tool: the contact tip, or None.
    """

    name: str
    urdf: Path
    joint_names: tuple[str, ...]
    link_names: tuple[str, ...]
    ee_link: str
    home_deg: tuple[float, ...]
    lower: np.ndarray = field(repr=False)
    upper: np.ndarray = field(repr=False)
    velocity_limit: np.ndarray = field(repr=False)
    torque_limit: np.ndarray = field(repr=False)
    markers_file: Path | None = None
    default_camera: dict = field(default_factory=dict, repr=False)
    source: Path | None = None
    joint_types: tuple[str, ...] = ()
    base_link: str = ""
    links: tuple[str, ...] = ()
    tool: Tool | None = None

    @property
    def n(self) -> int:
        """Number of actuated joints."""
        return len(self.joint_names)

    @property
    def marker_links(self) -> tuple[str, ...]:
        """Links a marker or a push may name: ``base`` and every link of the resolved URDF."""
        return ("base",) + tuple(x for x in self.links if x != "base")


def robot_names() -> tuple[str, ...]:
    """The shipped robots: the stems of ``config/robots/*.yaml``."""
    return tuple(sorted(p.stem for p in (config_dir() / "robots").glob("*.yaml")))


ROBOT_NAMES = robot_names()


def get_robot(name_or_path: str | Path) -> RobotSpec:
    """The :class:`RobotSpec` of a shipped robot (by name) or of a robot file (by path).

    Raises:
        KeyError: an unknown name (the message lists the shipped robots).
        RobotError: the file or its URDF is invalid.
    """
    s = str(name_or_path)
    if s.endswith((".yaml", ".yml")) or os.sep in s:
        p = Path(s).expanduser().resolve()
    else:
        p = config_dir() / "robots" / f"{s}.yaml"
        if not p.is_file():
            raise KeyError(
                f"unknown robot '{s}' (shipped: {', '.join(robot_names())}; "
                "or give the path of a robot file)"
            )
    if not p.is_file():
        raise RobotError(f"{p}: robot file not found")
    st = p.stat()
    return _load_cached(str(p), st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=64)
def _load_cached(path: str, _mtime: int, _size: int) -> RobotSpec:
    return load_robot_file(Path(path))


# ---------------------------------------------------------------- the robot file
_KEYS = {
    "name",
    "urdf",
    "package_paths",
    "base_link",
    "ee_link",
    "joints",
    "home_deg",
    "velocity_limit_rad_s",
    "torque_limit_nm",
    "markers",
    "default_camera",
    "tool",
    "description",
    "lower_limit",
    "upper_limit",
}
_REQUIRED = ("name", "urdf", "ee_link", "home_deg")


def _resolve_path(ref: str, base: Path) -> Path:
    """A file reference of a robot file: absolute, ``pybullet_data/...`` or relative to
    ``base``."""
    if ref.startswith("pybullet_data/"):
        import pybullet_data

        return Path(pybullet_data.getDataPath()) / ref[len("pybullet_data/") :]
    p = Path(ref).expanduser()
    return p if p.is_absolute() else (base / p)


def _floats(where: str, v, n: int) -> np.ndarray:
    if not isinstance(v, (list, tuple)) or len(v) != n:
        got = f"{len(v)} values" if isinstance(v, (list, tuple)) else repr(v)
        raise RobotError(f"{where}: expected a list of {n} numbers (one per joint), got {got}")
    out = []
    for i, x in enumerate(v):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise RobotError(f"{where}[{i}]: expected a finite number, got {x!r}")
        out.append(float(x))
    return np.array(out)


def load_robot_file(path: Path) -> RobotSpec:
    """Read and check a robot file; write its resolved URDF (cached); return the spec."""
    path = Path(path)
    d = read_yaml_mapping(path, "robot file", RobotError, _KEYS)
    for k in _REQUIRED:
        if d.get(k) is None:
            raise RobotError(f"{path}: missing required key '{k}'")
    base = path.parent
    if not isinstance(d["urdf"], str):
        raise RobotError(f"{path}: urdf: expected a file path, got {d['urdf']!r}")
    urdf_src = _resolve_path(d["urdf"], base)
    pkgs = d.get("package_paths") or {}
    if not isinstance(pkgs, dict):
        raise RobotError(f"{path}: package_paths: expected a mapping NAME: folder")
    pkgs = {str(k): _resolve_path(str(v), base) for k, v in pkgs.items()}
    urdf = Urdf.parse(urdf_src, f"{path}: urdf {urdf_src}")
    ee = str(d["ee_link"])
    tool = None
    if d.get("tool") is not None:
        t = d["tool"]
        if not isinstance(t, dict) or set(t) - {"sphere_radius_m", "offset_m", "link", "parent"}:
            raise RobotError(f"{path}: tool: expected {{sphere_radius_m, offset_m, link, parent}}")
        try:
            r, off = float(t["sphere_radius_m"]), float(t.get("offset_m", 0.0))
        except (KeyError, TypeError, ValueError):
            raise RobotError(
                f"{path}: tool: sphere_radius_m (and offset_m) must be numbers [m]"
            ) from None
        if not (0 < r < 1 and abs(off) < 5):
            raise RobotError(
                f"{path}: tool: sphere_radius_m must be in (0, 1) m and |offset_m| < 5 m"
            )
        tlink = str(t.get("link", f"{d['name']}_tool"))
        parent = str(t.get("parent", ee if ee != tlink else ""))
        if parent not in urdf.links:
            raise RobotError(f"{path}: tool.parent: the URDF {urdf_src} has no link '{parent}'")
        if tlink in urdf.links:
            raise RobotError(
                f"{path}: tool.link: the URDF {urdf_src} already has a link '{tlink}'"
            )
        tool = Tool(tlink, parent, r, off)
    root = urdf.root
    base_link = str(d.get("base_link") or root)
    if base_link not in urdf.links:
        raise RobotError(f"{path}: base_link: the URDF {urdf_src} has no link '{base_link}'")
    if not urdf.fixed_to_root(base_link):
        raise RobotError(
            f"{path}: base_link '{base_link}' must be the URDF root '{root}' or "
            "fixed to it "
            "(every pose is expressed in the root frame)"
        )
    chain_ee = tool.parent if (tool is not None and ee == tool.link) else ee
    if chain_ee not in urdf.links:
        raise RobotError(
            f"{path}: ee_link: the URDF {urdf_src} has no link '{ee}' "
            f"(links: {', '.join(urdf.links)})"
        )
    chain = urdf.chain(base_link, chain_ee)
    if chain is None:
        raise RobotError(
            f"{path}: ee_link '{ee}' is not below base_link '{base_link}' in {urdf_src}"
        )
    actuated = [j for j in chain if urdf.joints[j]["type"] != "fixed"]
    if not actuated:
        raise RobotError(
            f"{path}: no movable joint between '{base_link}' and '{ee}' in {urdf_src}"
        )
    if d.get("joints") is not None:
        want = [str(x) for x in d["joints"]] if isinstance(d["joints"], list) else None
        if want != actuated:
            raise RobotError(
                f"{path}: joints: {d['joints']!r} is not the actuated chain "
                f"{base_link} -> {ee} "
                f"of the URDF: {actuated}"
            )
    mimic = [j for j in actuated if urdf.joints[j]["mimic"]]
    if mimic:
        raise RobotError(
            f"{path}: joint(s) {mimic} of the chain {base_link} -> {ee} in "
            f"{urdf_src}: "
            "mimic joints are not supported (off the chain they are frozen)"
        )
    n = len(actuated)

    def limit(key: str, attr: str) -> np.ndarray:
        """The robot file's ``key`` (one value per joint), else the URDF's ``<limit attr>``."""
        if d.get(key) is not None:
            return _floats(f"{path}: {key}", d[key], n)
        return np.array([urdf.joints[j][attr] for j in actuated])

    lo, hi = limit("lower_limit", "lower"), limit("upper_limit", "upper")
    if np.any(hi <= lo):
        raise RobotError(
            f"{path}: joint limits: upper must be above lower for every joint ({actuated})"
        )
    vel, tau = limit("velocity_limit_rad_s", "velocity"), limit("torque_limit_nm", "effort")
    for what, v in (("velocity", vel), ("effort", tau)):
        bad = [j for j, x in zip(actuated, v) if not x > 0]
        if bad:
            key = "velocity_limit_rad_s" if what == "velocity" else "torque_limit_nm"
            raise RobotError(
                f"{path}: joints {bad} have no <limit {what}> in {urdf_src}; give {key}"
            )
    home = _floats(f"{path}: home_deg", d["home_deg"], n)
    types = tuple(urdf.joints[j]["type"] for j in actuated)
    home_q = home * np.array([1e-3 if t == "prismatic" else math.pi / 180 for t in types])
    for j, h, a, b in zip(actuated, home_q, lo, hi):
        if not a - 1e-9 <= h <= b + 1e-9:
            raise RobotError(f"{path}: home_deg: joint '{j}' at home is outside its limits")
    markers_file = None
    if d.get("markers") is not None:
        markers_file = _resolve_path(str(d["markers"]), base)
        if not markers_file.is_file():
            raise RobotError(f"{path}: markers: layout file {markers_file} not found")
    cam = d.get("default_camera") or {}
    if not isinstance(cam, dict):
        raise RobotError(f"{path}: default_camera: expected a mapping {{position, look_at, ...}}")
    cam = {"name": "cam0", **cam}
    resolved = urdf.resolved(set(actuated), pkgs, tool, f"{path}: urdf {urdf_src}")
    out = _write_cached(str(d["name"]), resolved)
    links = tuple(urdf.links) + ((tool.link,) if tool else ())
    return RobotSpec(
        name=str(d["name"]),
        urdf=out,
        source=path,
        joint_names=tuple(actuated),
        joint_types=tuple("prismatic" if t == "prismatic" else "revolute" for t in types),
        link_names=tuple(urdf.joints[j]["child"] for j in actuated),
        ee_link=ee,
        base_link=base_link,
        home_deg=tuple(float(x) for x in home),
        lower=lo,
        upper=hi,
        velocity_limit=vel,
        torque_limit=tau,
        markers_file=markers_file,
        default_camera=cam,
        links=links,
        tool=tool,
    )


def joint_scale(spec: RobotSpec) -> np.ndarray:
    """Model units per file unit of each joint: [rad/deg] for revolute, [m/mm] for prismatic
    joints.

    Every ``*_deg`` joint value of robot and scenario files (home, amplitudes,
    waypoints, brakes) is degrees for a revolute and millimetres for a
    prismatic joint; the metrics' ``*_deg`` figures read the same way.
    """
    t = spec.joint_types or ("revolute",) * spec.n
    return np.array([1e-3 if k == "prismatic" else math.pi / 180 for k in t])


def deg_to_q(spec: RobotSpec, v) -> np.ndarray:
    """Joint values of a file ([deg] / [mm], see :func:`joint_scale`) in model units ([rad] /
    [m])."""
    return np.asarray(v, float) * joint_scale(spec)


def q_to_deg(spec: RobotSpec, q) -> np.ndarray:
    """Model joint values ([rad] / [m]) in file units ([deg] / [mm])."""
    return np.asarray(q, float) / joint_scale(spec)


@dataclass(frozen=True)
class ModelError:
    """A simulated arm's errors from its URDF (:func:`model_error_urdf`): the arm's own URDF,
    and per actuated joint the zero offset [rad] (the link turned that much at a joint reading
    of 0) and the error of the origin's length [m] (0 where the origin has no translation)."""

    urdf: Path
    offsets: np.ndarray
    lengths: np.ndarray


def model_error_urdf(
    spec: RobotSpec, link_length_m: float, joint_offset_rad: float, seed: int
) -> ModelError:
    """``spec``'s URDF with every actuated joint's origin ``T`` made ``T(xyz + e u) R(axis,
    d)``: ``u`` the unit direction of its translation, ``e = +-link_length_m``, ``d =
    +-joint_offset_rad`` about the joint's axis (revolute joints), the signs drawn from ``seed``.
    A joint read as ``q`` then sits at ``q + d`` of the nominal model, each link ``e`` longer
    or shorter."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng([int(seed), 0x6D6F64])  # "mod": its own stream of the seed
    tree = ET.parse(spec.urdf)
    joints = {j.get("name"): j for j in tree.getroot().findall("joint")}
    offsets, lengths = np.zeros(spec.n), np.zeros(spec.n)
    for k, name in enumerate(spec.joint_names):
        e = joints[name]
        sign_len, sign_off = rng.choice([-1.0, 1.0], size=2)
        o = e.find("origin")
        if o is None:
            o = ET.SubElement(e, "origin")
        xyz = np.array([float(x) for x in o.get("xyz", "0 0 0").split()])
        rpy = [float(x) for x in o.get("rpy", "0 0 0").split()]
        T = make_T(xyz, rpy)
        norm = float(np.linalg.norm(xyz))
        if norm > 1e-6 and link_length_m:
            lengths[k] = sign_len * link_length_m
            T[:3, 3] = xyz * (1.0 + lengths[k] / norm)
        if spec.joint_types[k] == "revolute" and joint_offset_rad:
            ax_e = e.find("axis")
            axis = np.array(
                [float(x) for x in (ax_e.get("xyz") if ax_e is not None else "1 0 0").split()]
            )
            offsets[k] = sign_off * joint_offset_rad
            T[:3, :3] = (
                T[:3, :3]
                @ Rotation.from_rotvec(axis / np.linalg.norm(axis) * offsets[k]).as_matrix()
            )
        o.set("xyz", " ".join(repr(float(x)) for x in T[:3, 3]))
        o.set("rpy", " ".join(repr(float(x)) for x in rpy_from_R(T[:3, :3])))
    text = '<?xml version="1.0"?>\n' + ET.tostring(tree.getroot(), encoding="unicode") + "\n"
    return ModelError(_write_cached(f"{spec.name}-model-error", text), offsets, lengths)


def _write_cached(name: str, text: str) -> Path:
    """The resolved URDF under ``$XDG_CACHE_HOME/visarm/robots`` (content-addressed, written
    atomically)."""
    digest = hashlib.sha1(text.encode()).hexdigest()[:12]
    root = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "visarm" / "robots"
    out = root / f"{name}-{digest}.urdf"
    if not out.exists():
        root.mkdir(parents=True, exist_ok=True)
        tmp = out.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(text)
        os.replace(tmp, out)  # processes starting together never read half a file
    return out


# ---------------------------------------------------------------- URDF
class Urdf:
    """The parts of a URDF visarm needs: links, joints (type, parent, child, limits), mesh URIs."""

    SUPPORTED = ("revolute", "continuous", "prismatic", "fixed")

    def __init__(self, path: Path, tree: ET.ElementTree, where: str):
        self.path, self.tree, self.where = path, tree, where
        robot = tree.getroot()
        self.links = [lk.get("name") for lk in robot.findall("link")]
        if not self.links:
            raise RobotError(f"{where}: no <link> elements")
        self.joints: dict[str, dict] = {}
        child_of: dict[str, str] = {}
        for j in robot.findall("joint"):
            name, typ = j.get("name"), j.get("type")
            if typ not in self.SUPPORTED:
                raise RobotError(
                    f"{where}: joint '{name}': type '{typ}' is not supported "
                    f"(supported: {', '.join(self.SUPPORTED)})"
                )
            par, ch = j.find("parent"), j.find("child")
            if par is None or ch is None:
                raise RobotError(
                    f"{where}: joint '{name}': needs <parent link=...> and <child link=...>"
                )
            parent, child = par.get("link"), ch.get("link")
            for lk in (parent, child):
                if lk not in self.links:
                    raise RobotError(f"{where}: joint '{name}': unknown link '{lk}'")
            if child in child_of:
                raise RobotError(
                    f"{where}: link '{child}' is the child of two joints "
                    f"('{child_of[child]}', "
                    f"'{name}'): closed chains are not supported"
                )
            child_of[child] = name
            lim = j.find("limit")
            g = (
                (lambda k, dflt: float(lim.get(k, dflt)))
                if lim is not None
                else (lambda k, dflt: float(dflt))
            )
            try:
                lower, upper, vel, eff = (
                    g("lower", 0),
                    g("upper", 0),
                    g("velocity", 0),
                    g("effort", 0),
                )
            except ValueError:
                raise RobotError(
                    f"{where}: joint '{name}': <limit> attributes must be numbers"
                ) from None
            if typ == "continuous" or (typ == "revolute" and lim is None):
                lower, upper = -2 * math.pi, 2 * math.pi
            if typ in ("revolute", "prismatic") and upper <= lower:
                raise RobotError(
                    f"{where}: joint '{name}': <limit lower upper> must have upper > lower"
                )
            self.joints[name] = {
                "type": typ,
                "parent": parent,
                "child": child,
                "lower": lower,
                "upper": upper,
                "velocity": vel,
                "effort": eff,
                "elem": j,
                "mimic": j.find("mimic") is not None,
            }
        self.child_of = child_of
        roots = [lk for lk in self.links if lk not in child_of]
        if len(roots) != 1:
            raise RobotError(f"{where}: expected one root link, found {roots}")
        self.root = roots[0]

    @classmethod
    def parse(cls, path: Path, where: str) -> "Urdf":
        if not path.is_file():
            raise RobotError(f"{where}: URDF file not found")
        try:
            tree = ET.parse(path)
        except (ET.ParseError, OSError) as e:
            raise RobotError(f"{where}: not a readable URDF (XML): {e}") from None
        if tree.getroot().tag != "robot":
            raise RobotError(f"{where}: the root element is <{tree.getroot().tag}>, not <robot>")
        return cls(path, tree, where)

    def chain(self, base: str, tip: str) -> list[str] | None:
        """Joints from ``base`` down to ``tip`` (None when ``tip`` is not below ``base``)."""
        out, link = [], tip
        while link != base:
            j = self.child_of.get(link)
            if j is None:
                return None
            out.append(j)
            link = self.joints[j]["parent"]
        return out[::-1]

    def fixed_to_root(self, link: str) -> bool:
        c = self.chain(self.root, link)
        return c is not None and all(self.joints[j]["type"] == "fixed" for j in c)

    def _mesh_path(self, uri: str, pkgs: dict[str, Path], where: str) -> Path:
        if uri.startswith("package://"):
            rest = uri[len("package://") :]
            pkg, _, sub = rest.partition("/")
            if pkg in pkgs:
                p = pkgs[pkg] / sub
            else:  # as ROS and PyBullet search: the URDF's folder and its parents
                p = next(
                    (
                        d / rest
                        for d in [self.path.parent, *self.path.parent.parents]
                        if (d / rest).exists()
                    ),
                    self.path.parent / rest,
                )
                if not p.exists():
                    raise RobotError(
                        f"{where}: unresolved mesh URI '{uri}' (package '{pkg}' is "
                        "not in "
                        "package_paths and not found beside the URDF)"
                    )
        elif uri.startswith("file://"):
            p = Path(uri[len("file://") :])
        else:
            p = Path(uri) if Path(uri).is_absolute() else self.path.parent / uri
        if not p.is_file():
            raise RobotError(f"{where}: mesh file {p} (URI '{uri}') not found")
        return p.resolve()

    def resolved(
        self, actuated: set[str], pkgs: dict[str, Path], tool: Tool | None, where: str
    ) -> str:
        """URDF text: absolute mesh paths, off-chain joints frozen, continuous -> revolute, tool
        appended."""
        robot = self.tree.getroot()
        for lk in robot.findall("link"):
            for mesh in lk.iter("mesh"):
                uri = mesh.get("filename")
                if not uri:
                    raise RobotError(f"{where}: link '{lk.get('name')}': <mesh> without filename")
                mesh.set(
                    "filename",
                    str(self._mesh_path(uri, pkgs, f"{where}: link '{lk.get('name')}'")),
                )
        for name, j in self.joints.items():
            e = j["elem"]
            if j["type"] == "continuous":
                e.set("type", "revolute")
                lim = e.find("limit")
                if lim is None:
                    lim = ET.SubElement(e, "limit")
                lim.set("lower", repr(-2 * math.pi))
                lim.set("upper", repr(2 * math.pi))
                lim.set("effort", lim.get("effort", "0"))
                lim.set("velocity", lim.get("velocity", "0"))
            elif j["type"] == "revolute" and e.find("limit") is None:
                ET.SubElement(
                    e,
                    "limit",
                    lower=repr(-2 * math.pi),
                    upper=repr(2 * math.pi),
                    effort="0",
                    velocity="0",
                )
            if j["type"] != "fixed" and name not in actuated:
                self._freeze(e, j)
        text = ET.tostring(robot, encoding="unicode")
        if tool is not None:
            r = tool.sphere_radius_m
            text = text.replace(
                "</robot>",
                (
                    f'  <joint name="{tool.link}_joint" type="fixed">\n'
                    f'    <parent link="{tool.parent}"/><child link="{tool.link}"/>\n'
                    f'    <origin rpy="0 0 0" xyz="0 0 {tool.offset_m!r}"/>\n  </joint>\n'
                    f'  <link name="{tool.link}">\n'
                    f'    <inertial><origin xyz="0 0 0"/><mass value="0.05"/>'
                    '<inertia ixx="5e-6" ixy="0" ixz="0" iyy="5e-6" iyz="0" '
                    'izz="5e-6"/></inertial>\n'
                    f'    <visual><geometry><sphere radius="{r!r}"/></geometry></visual>\n'
                    f'    <collision><geometry><sphere radius="{r!r}"/></geometry></collision>\n  '
                    "</link>\n"
                    "</robot>"
                ),
            )
        return '<?xml version="1.0"?>\n' + text + "\n"

    @staticmethod
    def _freeze(e: ET.Element, j: dict) -> None:
        """Turn a movable joint into a fixed one at its rest position (0 clipped into its
        limits)."""
        rest = min(max(0.0, j["lower"]), j["upper"]) if j["type"] != "continuous" else 0.0
        ax_e = e.find("axis")
        axis = np.array(
            [float(x) for x in (ax_e.get("xyz", "1 0 0") if ax_e is not None else "1 0 0").split()]
        )
        e.set("type", "fixed")
        for tag in ("limit", "dynamics", "axis", "safety_controller", "calibration", "mimic"):
            for c in e.findall(tag):
                e.remove(c)
        if rest == 0.0:
            return
        o = e.find("origin")
        xyz = [float(x) for x in o.get("xyz", "0 0 0").split()] if o is not None else [0.0, 0, 0]
        rpy = [float(x) for x in o.get("rpy", "0 0 0").split()] if o is not None else [0.0, 0, 0]
        T = make_T(xyz, rpy)
        if j["type"] == "prismatic":
            M = make_T(axis * rest)
        else:
            from scipy.spatial.transform import Rotation

            M = np.eye(4)
            M[:3, :3] = Rotation.from_rotvec(axis / np.linalg.norm(axis) * rest).as_matrix()
        T = T @ M
        if o is None:
            o = ET.SubElement(e, "origin")
        o.set("xyz", " ".join(repr(float(x)) for x in T[:3, 3]))
        o.set("rpy", " ".join(repr(float(x)) for x in rpy_from_R(T[:3, :3])))
