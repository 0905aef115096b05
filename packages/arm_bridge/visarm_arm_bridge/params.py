"""arm_bridge's parameters (one definition: declared by the node, see visarm_ros.params)."""

from __future__ import annotations

from dataclasses import dataclass

from visarm_core.arm_bridge import ArmBridgeParams
from visarm_ros.node_base import NodeParams


@dataclass(frozen=True)
class ArmBridgeNodeParams(NodeParams, ArmBridgeParams):
    """The node's parameters: the common ones and the bridge's."""
