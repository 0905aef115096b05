"""state_estimator's parameters (one definition: declared by the node, see visarm_ros.params)."""

from __future__ import annotations

from dataclasses import dataclass

from visarm_core.params import param
from visarm_core.pipeline import PipelineParams
from visarm_ros.node_base import NodeParams


@dataclass(frozen=True)
class StateEstimatorParams(NodeParams, PipelineParams):
    """The node's parameters: the common ones, the pipeline's and these."""

    upstream: str = param("marker_tracker", "the lockstep participant the frames come from")
    extrinsics_file: str = param("", "save/load the camera extrinsics cT_0 here (reuse them)")
    alpha: float = param(0.6, "alpha-beta filter position gain", low=0.0, high=1.0)
    beta: float = param(0.15, "alpha-beta filter velocity gain", low=0.0, high=1.0)
