"""What a live viewer needs of the graph, ROS-free: which channels, and the arm as transforms.

The foxglove_bridge node serves every graph topic as it travels (CDR with its ``ros2msg``
schema) and adds the arm as ``foxglove.FrameTransforms``: the estimated arm under
``estimate/`` (on :data:`ESTIMATE_TF`) and the commanded arm, a ghost, under ``command/`` (on
:data:`COMMAND_TF`), each with the cameras' optical frames and the arm's base in ``world``
(:class:`visarm_core.tf_tree.ArmTransforms`).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from .tf_tree import ESTIMATE, WORLD, ArmTransforms
from .transforms import quat_from_R

COMMAND = "command/"
ASSETS = "package://visarm_assets/"  # the URIs a viewer fetches the robot's meshes by
ESTIMATE_TF, COMMAND_TF = "/visarm/estimate_tf", "/visarm/command_tf"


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
