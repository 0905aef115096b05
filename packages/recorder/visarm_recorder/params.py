"""recorder's parameters (one definition: declared by the node, see visarm_ros.params)."""

from __future__ import annotations

from dataclasses import dataclass

from visarm_core.params import param
from visarm_ros.node_base import NodeParams


@dataclass(frozen=True)
class RecorderParams(NodeParams):
    """The recording: where, what, and how it is cut."""

    path: str = param("", "output .mcap file (required)")
    images: bool = param(True, "record the camera images")
    compression: str = param("zstd", "chunk compression", choices=("zstd", "lz4", "none"))
    extra_topics: list = param([], "further topics, each 'name|type|qos'")
    chunk_size_bytes: int = param(1048576, "chunk size (a crash loses at most one)", low=1024)
    chunk_duration_s: float = param(
        1.0,
        "a chunk is also closed once this old: a crash loses at most this much",
        "s",
        low=0.0,
    )
    split_size_mb: float = param(0.0, "start a new file after this size (0: never)", "MB", low=0)
    split_duration_s: float = param(
        0.0, "start a new file after this long (0: never)", "s", low=0.0
    )
    max_size_mb: float = param(0.0, "stop recording at this size (0: no limit)", "MB", low=0.0)
    params_file: str = param("", "the run's params file, attached to the bag")
    tf_rate_hz: float = param(
        30.0, "each arm's /tf (true, estimated) at most this often (0: every state)", "Hz", low=0
    )
    tf: bool = param(True, "write each arm's /tf (a 3D viewer's; visarm run's metrics need none)")
    wake_period_s: float = param(
        0.02,
        "take what arrived at most this often, all of it in one turn (a wake for every message"
        " cost more than writing it); 0: at once. Log times are receive times either way",
        "s",
        low=0.0,
        high=0.5,
    )
    log_time: str = param(
        "wall",
        "message log times: wall (receive time; publish time = header stamp) or sim (the sim"
        " stamp, else the newest /clock: a player paces the bag like the run; publish time ="
        " receive time)",
        choices=("wall", "sim"),
    )
