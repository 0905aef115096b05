"""marker_tracker's parameters (one definition: declared by the node, see visarm_ros.params)."""

from __future__ import annotations

from dataclasses import dataclass

from visarm_core.params import param
from visarm_core.tracking import TrackerParams
from visarm_ros.node_base import NodeParams


@dataclass(frozen=True)
class MarkerTrackerParams(NodeParams, TrackerParams):
    """The node's parameters: the common ones, the tracker's and these."""

    annotate_every: int = param(
        1, "annotated image every N frames (only while subscribed; 0: off)", low=0, dynamic=True
    )
    upstream: str = param("camera_sim", "the lockstep participant the images come from")
    image_transport: str = param(
        "raw",
        "raw: <cam>/image_raw (Image); compressed: <cam>/image_raw/compressed (jpeg / png)",
        choices=("raw", "compressed"),
    )
    max_image_pixels: int = param(
        24_000_000, "larger images are dropped with a warning", "px", low=1, dynamic=True
    )
    max_unpaired: int = param(
        16, "images / camera infos kept per camera while waiting for their pair", low=1
    )
