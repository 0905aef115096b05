"""controller's parameters (one definition: declared by the node, see visarm_ros.params)."""

from __future__ import annotations

from dataclasses import dataclass

from visarm_core.params import param
from visarm_ros.node_base import NodeParams


@dataclass(frozen=True)
class ControllerParams(NodeParams):
    """The node's parameters (the control law's settings are the scenario's ``controller``)."""

    upstream: str = param("state_estimator", "the lockstep participant the estimates come from")
    explorer: bool = param(False, "follow the constraint explorer (its node set has one)")
    start_timeout_s: float = param(
        30.0, "outside lockstep: report an error when no estimate came this long", "s", low=0.1
    )
    command_key_file: str = param("", "file holding the run's secret its commands are signed with")
