"""camera_sim's parameters (one definition: declared by the node, see visarm_ros.params)."""

from __future__ import annotations

from dataclasses import dataclass

from visarm_core.params import param
from visarm_ros.node_base import NodeParams


@dataclass(frozen=True)
class CameraSimParams(NodeParams):
    """The node's parameters: the common ones and the renderer."""

    # llvmpipe's second thread: 5 ms more CPU a frame, 1.5-5 ms less wall, and the render is
    # on lockstep's critical path (the tick waits for the frame)
    native_threads: int = param(
        0, "worker threads for native libraries (Mesa's llvmpipe); 0: theirs", low=0
    )
    renderer: str = param(
        "auto", "PyBullet renderer (auto: EGL when it loads)", choices=("auto", "egl", "tiny")
    )
