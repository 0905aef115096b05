"""recorder — records topics to MCAP (ROS 2 profile, CDR, zstd chunks).

Subscribes *raw* (serialized) so messages are stored byte for byte as they travelled; log time
= receive time [ns, wall], publish time = header stamp (``log_time: sim``, simulated runs: log
time = the sim stamp, or the newest ``/clock`` for unstamped messages; publish time = the wall
receive time). What is recorded:
:func:`visarm_ros.topics.recorded_topics` of the scenario's cameras, plus ``extra_topics``. A
crash loses at most the open chunk (``chunk_size_bytes``, ``chunk_duration_s``);
``split_size_mb`` / ``split_duration_s`` start new files (``name_001.mcap``...);
``max_size_mb`` stops recording cleanly with a message. Attachments:
``scenario.yaml`` (the resolved scenario) and ``params.yaml`` (``params_file``, when given),
which ``visarm replay`` applies. Core: :class:`visarm_core.bag.BagWriter`.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from rclpy.serialization import deserialize_message
from rclpy.task import Future

from visarm_core.bag import BagError, BagWriter, header_stamp_ns, msgdef, tf_message
from visarm_core.model import RobotModel
from visarm_core.tf_tree import ESTIMATE, TRUE, ArmTransforms
from visarm_ros import topics
from visarm_ros.codecs import joint_vector
from visarm_ros.convert import T_from_pose
from visarm_ros.lockstep import LockstepParticipant
from visarm_ros.node_base import VisarmNode
from visarm_ros.node_main import ConfigError, run

from .params import RecorderParams

_STAMPED = ("std_msgs/Header", "builtin_interfaces/Time")  # a message starting with a stamp
_HOUR_NS = 3_600_000_000_000  # a stamp further ahead of the sim clock is a wall-clock one
_TF_SOURCES = {  # recorded topics the /tf is derived from, and their types
    topics.GT_JOINTS: "sensor_msgs/msg/JointState",
    topics.ESTIMATE: "sensor_msgs/msg/JointState",
    topics.GT_BASE: "geometry_msgs/msg/PoseStamped",
}


class RecorderNode(VisarmNode):
    """Raw subscriptions -> :class:`visarm_core.bag.BagWriter`."""

    def __init__(self):
        super().__init__("recorder", RecorderParams)
        p = self.p
        if not p.path:
            raise ConfigError("parameter 'path' (output .mcap file) is required")
        try:
            extra = topics.parse_topic_specs(p.extra_topics)
        except ValueError as e:
            raise ConfigError(str(e)) from None
        try:
            self.writer = BagWriter(
                p.path,
                p.compression,
                int(p.chunk_size_bytes),
                split_bytes=int(p.split_size_mb * 1e6),
                split_s=float(p.split_duration_s),
                chunk_s=float(p.chunk_duration_s),
            )
            for name, f in (("scenario.yaml", p.scenario), ("params.yaml", p.params_file)):
                if f and Path(f).is_file():  # the run's files, for replay
                    self.writer.attach(name, Path(f).read_bytes(), log_time_ns=time.time_ns())
        except (BagError, OSError) as e:  # a folder not writable, a full disk
            raise ConfigError(str(e)) from None
        self.max_bytes, self.sim_ns = int(p.max_size_mb * 1e6), None
        self.stopped, self.finished = False, Future()  # finished: 1 when a write failed
        self.status_source = self.writer.status
        cams = [c.name for c in self.scenario.cameras]
        specs = topics.recorded_topics(cams, p.images) + extra
        subs = []
        for name, tname, q in specs:
            self.writer.add_topic(name, tname, topics.BAG_QOS[q])
            stamped = msgdef(tname).split(None, 1)[0] in _STAMPED
            cls = topics.message_class(tname)
            cb = self._cb(name, stamped)
            subs.append(self.create_subscription(cls, name, cb, topics.recorder_qos(q), raw=True))
        self.record_subs = subs
        self.coalesce_s = p.wake_period_s  # the executor's (visarm_ros.executor.LeanExecutor)
        # announce readiness to the simulator (an observer: waited for at start only) once every
        # recorded topic's publisher is matched, so the first messages are not lost to discovery
        # what a 3D viewer needs: /tf (both arms), /tf_static (cameras), /robot_description
        self.tf = ArmTransforms(RobotModel(self.spec), self.scenario, p.tf_rate_hz)
        self.tf.start(self.writer, topics.BAG_QOS, 0 if p.log_time == "sim" else time.time_ns())
        # an observer: announces itself until the first tick (the participant sees it)
        self.lockstep = LockstepParticipant(self, enabled=True, wait_for=subs, wait_timeout_s=10.0)
        self.get_logger().info(f"recording {len(specs)} topics to {p.path}")

    def _cb(self, topic: str, stamped: bool):
        def cb(raw: bytes, info: dict) -> None:
            if self.stopped:
                return
            # received: when the middleware got it (wall clock), not when this callback runs
            # (behind a backlog of images, long after: latencies measured on it went negative)
            w, now = self.writer, info.get("received_timestamp") or time.time_ns()
            stamp = header_stamp_ns(raw) if stamped else None
            if topic == topics.CLOCK_TOPIC and stamp is not None:
                self.sim_ns = stamp
            log, pub = now, stamp
            if self.p.log_time == "sim":  # its sim stamp, else the newest /clock (not the wall)
                clock = self.sim_ns or 0
                log, pub = (stamp if stamp and stamp < clock + _HOUR_NS else clock), now
            try:
                w.write(topic, raw, log, pub)
                if self.p.tf and topic in _TF_SOURCES and self.tf.due(topic, stamp):
                    self._write_tf(topic, raw, log)
            except BagError as e:  # a full disk: stop with one line, the file kept as it is
                self.stopped = True
                self.get_logger().error(str(e))
                self.finished.set_result(1)
                return
            if self.max_bytes and w.bytes_written() >= self.max_bytes and len(w.files) == 1:
                self.stopped = True
                w.close()
                self.get_logger().warn(
                    f"size limit {self.max_bytes / 1e6:g} MB reached: recording stopped, "
                    f"{w.count} messages in {w.path}"
                )

        return cb

    def _write_tf(self, topic: str, raw: bytes, log_ns: int) -> None:
        """The /tf of a ground-truth or estimated state (same stamp, same log time)."""
        msg = deserialize_message(raw, topics.message_class(_TF_SOURCES[topic]))
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if topic == topics.GT_BASE:
            tfs = self.tf.true_base(T_from_pose(msg.pose))
        else:
            prefix = TRUE if topic == topics.GT_JOINTS else ESTIMATE
            tfs = self.tf.arm(prefix, joint_vector(msg, self.names))
        self.writer.write("/tf", tf_message(tfs, stamp), log_ns, stamp)

    def take_pending(self) -> None:
        """Write what the middleware holds that was not taken yet (the recorder takes in turns
        of ``wake_period_s``, and a stop may come between two)."""
        for sub in self.record_subs:
            try:
                while not self.stopped:
                    with sub.handle:
                        taken = sub.handle.take_message(sub.msg_type, sub.raw)
                    if taken is None:
                        break
                    sub.callback(*taken)
            except Exception:  # noqa: BLE001 - the middleware already gone: nothing to take
                continue

    def close(self) -> None:
        if self.writer.failed is not None:
            return  # said when it happened
        self.take_pending()
        try:
            self.writer.close()
        except BagError as e:  # the summary did not fit: the chunks before it are recoverable
            print(f"[ERROR] {e}", file=sys.stderr)
            return
        print(f"[INFO] bag closed: {self.writer.count} messages in {self.writer.path}")


def main(argv=None) -> int:
    """Entry point: ``python -m visarm_recorder --ros-args -p path:=BAG -p scenario:=FILE``."""
    return run(RecorderNode, argv)
