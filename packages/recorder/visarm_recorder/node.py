"""recorder — records topics to MCAP (ROS 2 profile, CDR, zstd chunks).

Subscribes *raw* (serialized) so messages are stored byte for byte as they
travelled; log time = receive time [ns, wall], publish time = header stamp.

Parameters: ``path`` (bag file), ``scenario`` (path: camera topics are
added per camera), ``images`` (record camera streams, default true),
``compression`` (zstd | lz4 | none), ``extra_topics`` (``name|type|qos``),
``chunk_size_bytes`` (a crash loses at most the open chunk), ``split_size_mb``
/ ``split_duration_s`` (new file ``name_001.mcap``... ; 0 = one file),
``max_size_mb`` (stop recording cleanly with a message; 0 = no limit),
``params_file`` (the run's node parameters). Attachments: ``scenario.yaml``
(the resolved scenario) and ``params.yaml`` (when given), which ``visarm
replay`` applies.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from rclpy.qos import HistoryPolicy, QoSProfile
from rosgraph_msgs.msg import Clock

from visarm_core.bag import BagWriter, header_stamp_ns, msgdef, qos_metadata
from visarm_core.params import param
from visarm_ros import topics
from visarm_ros.lockstep import LockstepParticipant
from visarm_ros.node_base import NodeParams, VisarmNode
from visarm_ros.node_main import ConfigError, run

_QOS_YAML = {
    "reliable": qos_metadata(True, False, 1000),
    "sensor": qos_metadata(False, False, 5),
    "latched": qos_metadata(True, True, 1),
    "clock": qos_metadata(False, False, 1),
}


def topic_list(scenario: dict, images: bool) -> list[tuple[str, str, str]]:
    """(topic, type, qos) of everything visarm records for a scenario."""
    out = []
    for t in topics.TOPICS:
        if "<cam>" in t.name:
            if "image_annotated" in t.name:
                continue  # operators' view: published only while someone watches it
            if images or "image_raw" not in t.name:
                out += [
                    (t.name.replace("<cam>", c["name"]), t.type, t.qos)
                    for c in scenario["cameras"]
                ]
        elif t.name != topics.TICK and t.name != topics.ACK:
            out.append((t.name, t.type, t.qos))
    return out


@dataclass(frozen=True)
class RecorderParams(NodeParams):
    """The recording: where, what, and how it is cut."""

    path: str = param("", "output .mcap file (required)")
    images: bool = param(True, "record the camera images")
    compression: str = param("zstd", "chunk compression", choices=("zstd", "lz4", "none"))
    extra_topics: list = param([], "further topics, each 'name|type|qos'")
    chunk_size_bytes: int = param(1048576, "chunk size (a crash loses at most one)", low=1024)
    split_size_mb: float = param(0.0, "start a new file after this size (0: never)", "MB", low=0)
    split_duration_s: float = param(
        0.0, "start a new file after this long (0: never)", "s", low=0.0
    )
    max_size_mb: float = param(0.0, "stop recording at this size (0: no limit)", "MB", low=0.0)
    params_file: str = param("", "the run's params file, attached to the bag")


class RecorderNode(VisarmNode):
    """Raw subscriptions -> :class:`visarm_core.bag.BagWriter`."""

    def __init__(self):
        super().__init__("recorder", RecorderParams)
        p = self.p
        if not p.path:
            raise ConfigError("parameter 'path' (output .mcap file) is required")
        self.writer = BagWriter(
            p.path,
            p.compression,
            int(p.chunk_size_bytes),
            split_bytes=int(p.split_size_mb * 1e6),
            split_s=float(p.split_duration_s),
        )
        self.max_bytes = int(p.max_size_mb * 1e6)
        self.stopped = False
        self.writer.attach(
            "scenario.yaml", open(p.scenario, "rb").read(), log_time_ns=time.time_ns()
        )
        if (
            p.params_file and Path(p.params_file).is_file()
        ):  # the run's node parameters, for replay
            self.writer.attach(
                "params.yaml", Path(p.params_file).read_bytes(), log_time_ns=time.time_ns()
            )
        specs = topic_list(self.scenario, p.images)
        for extra in p.extra_topics:
            if extra:
                try:
                    name, tname, q = extra.split("|")
                except ValueError:
                    raise ConfigError(
                        f"extra_topics entry '{extra}' is not 'name|type|qos'"
                    ) from None
                specs.append((name, tname, q))
        subs = []
        for name, tname, q in specs:
            self.writer.add_topic(name, tname, _QOS_YAML.get(q, ""))
            stamped = msgdef(tname).split(None, 1)[0] in (
                "std_msgs/Header",
                "builtin_interfaces/Time",
            )
            qos = topics.qos(q)
            if (
                q == "sensor"
            ):  # same (best-effort) policy as the publisher, deeper local queue for bursts
                qos = QoSProfile(
                    history=HistoryPolicy.KEEP_LAST,
                    depth=100,
                    reliability=qos.reliability,
                    durability=qos.durability,
                )
            sub = self.create_subscription(
                topics.message_class(tname), name, self._cb(name, stamped), qos, raw=True
            )
            subs.append(sub)
        # announce readiness to the simulator (an observer: waited for at start only) once every
        # recorded topic's publisher is matched, so the first messages are not lost to discovery
        self.lockstep = LockstepParticipant(self, enabled=True, wait_for=subs, wait_timeout_s=10.0)
        self.create_subscription(
            Clock, topics.TICK, lambda m: setattr(self.lockstep, "started", True), topics.LATCHED
        )
        self.get_logger().info(f"recording {len(specs)} topics to {p.path}")

    def _cb(self, topic: str, stamped: bool):
        def cb(raw: bytes) -> None:
            if self.stopped:
                return
            self.writer.write(
                topic, raw, time.time_ns(), header_stamp_ns(raw) if stamped else None
            )
            if (
                self.max_bytes
                and self.writer.bytes_written() >= self.max_bytes
                and len(self.writer.files) == 1
            ):
                self.stopped = True
                self.writer.close()
                self.get_logger().warn(
                    f"size limit {self.max_bytes / 1e6:g} MB reached: "
                    "recording stopped, "
                    f"{self.writer.count} messages in {self.writer.path}"
                )

        return cb

    def close(self) -> None:
        self.writer.close()
        print(f"[INFO] bag closed: {self.writer.count} messages in {self.writer.path}")


def main(argv=None) -> int:
    """Entry point: ``python -m visarm_recorder --ros-args -p path:=BAG -p scenario:=FILE``."""
    return run(RecorderNode, argv)
