"""What a live viewer needs of the graph, ROS-free: which channels, and the arm as transforms.

The foxglove_bridge node serves every graph topic as it travels (CDR with its ``ros2msg``
schema) and adds the arm as ``foxglove.FrameTransforms``: the estimated arm under
``estimate/`` (on :data:`ESTIMATE_TF`) and the commanded arm, a ghost, under ``command/`` (on
:data:`COMMAND_TF`), each with the cameras' optical frames and the arm's base in ``world``
(:class:`visarm_core.tf_tree.ArmTransforms`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .tf_tree import ESTIMATE, WORLD, ArmTransforms
from .transforms import quat_from_R

COMMAND = "command/"
ASSETS = "package://visarm_assets/"  # the URIs a viewer fetches the robot's meshes by
ESTIMATE_TF, COMMAND_TF = "/visarm/estimate_tf", "/visarm/command_tf"


def layout_topics(layout: dict) -> set[str]:
    """The topics a Foxglove layout (``config/foxglove/visarm.json``) shows: its 3D panel's,
    its image panel's and every plotted path's (``/topic.field...``)."""
    panels = layout.get("configById", {})
    used = set()
    for name, cfg in panels.items():
        used |= set(cfg.get("topics", {})) if name.startswith("3D!") else set()
        used |= {cfg.get("imageMode", {}).get("imageTopic")} - {None}
        used |= {p["value"].split(".")[0] for p in cfg.get("paths", [])}
        used |= {cfg["topicToRender"]} if "topicToRender" in cfg else set()
        used |= {cfg["topicPath"].split(".")[0]} if "topicPath" in cfg else set()
    return used


def frame_transforms(triples, stamp_ns: int):
    """``foxglove.messages.FrameTransforms`` of ``(parent, child, T)`` triples at ``stamp_ns``."""
    from foxglove.messages import FrameTransform, FrameTransforms, Quaternion, Timestamp, Vector3

    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    out = []
    for parent, child, T in triples:
        T = np.asarray(T, float)
        x, y, z, w = quat_from_R(T[:3, :3])
        out.append(
            FrameTransform(
                timestamp=Timestamp(sec=sec, nsec=nsec),
                parent_frame_id=parent,
                child_frame_id=child,
                translation=Vector3(x=float(T[0, 3]), y=float(T[1, 3]), z=float(T[2, 3])),
                rotation=Quaternion(x=float(x), y=float(y), z=float(z), w=float(w)),
            )
        )
    return FrameTransforms(transforms=out)


def arm_frames(tf: ArmTransforms, prefix: str, q: np.ndarray) -> list:
    """The arm at ``q`` [rad] under ``prefix``, its base at the ``world`` origin, and the
    cameras: one complete tree per message (a viewer joining late has it all)."""
    base = [(WORLD, prefix + tf.root, np.eye(4))]
    cams = [t for t in tf.static() if not t[1].startswith(ESTIMATE)]
    return base + cams + tf.arm(prefix, q)


def served_urdf(urdf: str) -> tuple[str, dict[str, Path]]:
    """The URDF with every mesh file it names rewritten to a URI a viewer can fetch from the
    bridge (``package://visarm_assets/<k>/<file name>``: a remote viewer cannot read this
    machine's paths), and ``{uri: path}`` of those files."""
    files: dict[str, Path] = {}

    def sub(m: re.Match) -> str:
        path = Path(m.group(2))
        uri = f"{ASSETS}{len(files)}/{path.name}"
        files[uri] = path
        return f'{m.group(1)}{uri}"'

    text = re.sub(r'(filename=")(/[^"]+)"', sub, urdf)
    return text, files


# ------------------------------------------------------------------ the scene beside the arm
SCENE, JOINTS = "/visarm/scene", "/visarm/joints"
PLATE_THICKNESS_M = 0.002
CONTACT_LIFETIME_S = 3.0
PLANE_SIDE_M = 0.5

_WHITE, _RED, _AMBER = (0.95, 0.95, 0.95, 0.9), (0.9, 0.1, 0.1, 0.8), (1.0, 0.6, 0.0, 0.35)


@dataclass
class Entity:
    """One scene entity, plain (:func:`scene_update` makes the Foxglove message): primitives in
    ``frame`` (frame-locked: they move with it), each ``(T_frame_primitive, size [m] (x, y,
    z), rgba)``, texts ``(T, text, rgba)``; ``lifetime_s`` 0: until replaced (same ``id``)."""

    frame: str
    id: str
    stamp_ns: int = 0
    lifetime_s: float = 0.0
    cubes: list = field(default_factory=list)
    spheres: list = field(default_factory=list)
    texts: list = field(default_factory=list)


def plate_entities(markers, prefix: str, stamp_ns: int = 0) -> list[Entity]:
    """One entity per marker plate (``MarkerConfig``-like: ``id, link, size_m, xyz, rpy``) on
    its link of the arm under ``prefix``: a thin square of the plate's size at its placement,
    labelled with its id; frame-locked, so it moves with the estimated arm."""
    from .transforms import make_T

    out = []
    for m in markers:
        T = make_T(m.xyz, m.rpy)
        size = (float(m.size_m), float(m.size_m), PLATE_THICKNESS_M)
        out.append(
            Entity(
                prefix + m.link,
                f"plate/{m.id}",
                stamp_ns,
                cubes=[(T, size, _WHITE)],
                texts=[(T, str(m.id), _WHITE)],
            )
        )
    return out


def contact_entities(event: dict, links: list[str], prefix: str, stamp_ns: int) -> list[Entity]:
    """A contact event (``/contact/events``: ``joints`` 1-based) as a red sphere at each joint
    in contact (the origin of the link it moves, ``links``), labelled, shown for
    :data:`CONTACT_LIFETIME_S`."""
    out = []
    for j in (int(x) for x in event.get("joints", [])):
        if 1 <= j <= len(links):
            out.append(
                Entity(
                    prefix + links[j - 1],
                    f"contact/q{j}",
                    stamp_ns,
                    CONTACT_LIFETIME_S,
                    spheres=[(np.eye(4), (0.08, 0.08, 0.08), _RED)],
                    texts=[(np.eye(4), f"contact q{j}", _RED)],
                )
            )
    return out


def constraint_entities(
    space: str, kind: str, L: np.ndarray, T_base_ee: np.ndarray, root: str, stamp_ns: int
) -> list[Entity]:
    """An estimated constraint (``/constraint_explorer/constraint``) in the arm's base frame
    ``root``: a Cartesian one as a plane through the end effector (``T_base_ee``, where the arm
    met it) per row of ``L`` (its normal), a joint-space one as a label there; ``kind`` none
    clears what this space showed."""
    at = np.eye(4)
    at[:3, 3] = np.asarray(T_base_ee, float)[:3, 3]
    e = Entity(root, f"constraint/{space}", stamp_ns)
    if kind == "none" or len(L) == 0:
        return [e]
    if space != "cartesian":
        rows = "; ".join(" ".join(f"{v:+.2f}" for v in r) for r in np.asarray(L, float))
        e.texts = [(at, f"joint constraint ({kind}): {rows}", _AMBER)]
        return [e]
    for n in np.asarray(L, float):
        z = n / (np.linalg.norm(n) or 1.0)
        x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
        x /= np.linalg.norm(x)
        T = at.copy()
        T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
        e.cubes.append((T, (PLANE_SIDE_M, PLANE_SIDE_M, PLATE_THICKNESS_M), _AMBER))
    e.texts = [(at, f"{kind} constraint", _AMBER)]
    return [e]


def scene_update(entities: list[Entity]):
    """``foxglove.messages.SceneUpdate`` adding or replacing ``entities``."""
    from foxglove.messages import (
        Color,
        CubePrimitive,
        Duration,
        Pose,
        Quaternion,
        SceneEntity,
        SceneUpdate,
        SpherePrimitive,
        TextPrimitive,
        Timestamp,
        Vector3,
    )

    def pose(T):
        x, y, z, w = quat_from_R(np.asarray(T, float)[:3, :3])
        p = [float(v) for v in np.asarray(T, float)[:3, 3]]
        return Pose(
            position=Vector3(x=p[0], y=p[1], z=p[2]),
            orientation=Quaternion(x=float(x), y=float(y), z=float(z), w=float(w)),
        )

    def color(c):
        return Color(r=c[0], g=c[1], b=c[2], a=c[3])

    def vec(v):
        return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))

    out = []
    for e in entities:
        sec, nsec = divmod(int(e.stamp_ns), 1_000_000_000)
        lsec, lnsec = divmod(int(e.lifetime_s * 1e9), 1_000_000_000)
        out.append(
            SceneEntity(
                timestamp=Timestamp(sec=sec, nsec=nsec),
                frame_id=e.frame,
                id=e.id,
                lifetime=Duration(sec=lsec, nsec=lnsec),
                frame_locked=True,
                cubes=[
                    CubePrimitive(pose=pose(T), size=vec(d), color=color(c)) for T, d, c in e.cubes
                ],
                spheres=[
                    SpherePrimitive(pose=pose(T), size=vec(d), color=color(c))
                    for T, d, c in e.spheres
                ],
                texts=[
                    TextPrimitive(
                        pose=pose(T),
                        billboard=True,
                        font_size=14.0,
                        scale_invariant=True,
                        color=color(c),
                        text=text,
                    )  # fmt: skip
                    for T, text, c in e.texts
                ],
            )
        )
    return SceneUpdate(entities=out)


def joint_bands(q: np.ndarray, std: np.ndarray | None, t_s: float) -> dict:
    """A plot-ready estimate (JSON, :data:`JOINTS`): per joint (``q1`` .. ``qn``, base to
    end effector) its value [deg] and its 1-sigma band (``sigma``, ``lower`` / ``upper`` [deg];
    absent without a 1-sigma of that stamp), e.g. ``/visarm/joints.joints.q3.deg``,
    ``...q3.lower``, ``...q3.upper`` [deg] (a prismatic joint's in [mm] as ``deg_to_q``)."""
    out = {}
    for i in range(len(q)):
        deg = float(np.degrees(q[i]))
        j = {"deg": deg}
        if std is not None and np.isfinite(std[i]):
            s = float(np.degrees(std[i]))
            j.update(sigma=s, lower=deg - s, upper=deg + s)
        out[f"q{i + 1}"] = j
    return {"t": float(t_s), "joints": out}


JOINTS_SCHEMA = {
    "type": "object",
    "properties": {
        "t": {"type": "number", "description": "image time [s]"},
        "joints": {
            "type": "object",
            "additionalProperties": {
                "type": "object",
                "properties": {k: {"type": "number"} for k in ("deg", "sigma", "lower", "upper")},
            },
        },
    },
}
