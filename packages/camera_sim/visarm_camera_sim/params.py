"""camera_sim's parameters (one definition: declared by the node, see visarm_ros.params)."""

from __future__ import annotations

from dataclasses import dataclass

from visarm_core.params import param
from visarm_ros.node_base import NodeParams


@dataclass(frozen=True)
class CameraSimParams(NodeParams):
    """The node's parameters: the common ones and the renderer."""

    renderer: str = param(
        "auto", "PyBullet renderer (auto: EGL when it loads)", choices=("auto", "egl", "tiny")
    )
