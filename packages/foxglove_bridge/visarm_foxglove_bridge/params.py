"""foxglove_bridge's parameters (one definition: declared by the node, see visarm_ros.params)."""

from __future__ import annotations

from dataclasses import dataclass

from visarm_core.params import param
from visarm_ros.node_base import NodeParams


@dataclass(frozen=True)
class FoxgloveBridgeParams(NodeParams):
    """The node's parameters."""

    host: str = param("127.0.0.1", "the WebSocket server's bind address (0.0.0.0: every host)")
    port: int = param(
        8765, "the WebSocket server's port (taken: a free one, said in the log)", low=0, high=65535
    )
    images: bool = param(True, "serve the camera images too")
    tf_rate_hz: float = param(
        30.0,
        "the arms' transforms are sent at most this often each (by their stamps; a 100 Hz "
        "command stream drawn at 100 Hz costs the bridge more than the images)",
        "Hz",
        low=1.0,
    )
    urdf_every_s: float = param(
        2.0, "the robot description is re-sent this often (a late viewer gets it)", "s", low=0.1
    )
