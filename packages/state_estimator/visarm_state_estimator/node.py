"""state_estimator — joint angles and velocities of the encoderless arm from the cameras.

Subscribes to every camera's ``marker_corners``, ``marker_poses`` and camera info (the
tracker's outputs); the frames of one image time, assembled, go through
:class:`visarm_core.pipeline.FramePipeline` (the extrinsic calibration at home, saved to / loaded
from ``extrinsics_file``; per-frame estimation, parameter ``method``; loss and recovery). Publishes
``/state_estimator/joint_states`` (q [rad], qd [rad/s], effort = 1 observable / 0 held; stamped
with the image time; never NaN; nothing when too few markers are seen: consumers judge
freshness by the stamp), ``joint_std`` (1-sigma), ``extrinsics`` (latched) and, on a moving
platform, ``base_pose``. Nothing here reads ground truth.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import PolygonStamped, PoseArray, PoseWithCovarianceStamped
from sensor_msgs.msg import CameraInfo, JointState

from visarm_core.params import param
from visarm_core.pipeline import (
    EstimateOutput,
    FrameAssembler,
    PipelineParams,
    load_extrinsics,
    pipeline_from_params,
    save_extrinsics,
)
from visarm_ros import topics
from visarm_ros.codecs import base_estimate, estimate, estimate_std, tracker_view
from visarm_ros.convert import from_time, pose_from_T, stamp_ns
from visarm_ros.node_base import NodeParams, VisarmNode
from visarm_ros.node_main import log_at, print_cpu_summary, run


@dataclass(frozen=True)
class StateEstimatorParams(NodeParams, PipelineParams):
    """The node's parameters: the common ones, the pipeline's and these."""

    upstream: str = param("marker_tracker", "the lockstep participant the frames come from")
    extrinsics_file: str = param("", "save/load the camera extrinsics cT_0 here (reuse them)")
    alpha: float = param(0.6, "alpha-beta filter position gain", low=0.0, high=1.0)
    beta: float = param(0.15, "alpha-beta filter velocity gain", low=0.0, high=1.0)


class StateEstimatorNode(VisarmNode):
    """Marker observations -> joint state estimate."""

    def __init__(self):
        super().__init__("state_estimator", StateEstimatorParams)
        p = self.p
        self.marker_ids = [m["id"] for m in self.scenario["markers"]]
        self.cam_names = [c["name"] for c in self.scenario["cameras"]]
        self.pipe = pipeline_from_params(self.scenario, p, self._load_extrinsics())
        self.was_calibrated = self.pipe.calibrated
        self.output = EstimateOutput(self.spec.n, p.alpha, p.beta)
        self.frames = FrameAssembler(self.cam_names, ("corners", "poses", "info"))
        self.outputs = 0
        self.cpu_ms: list[float] = []
        self.pub = self.create_publisher(JointState, topics.ESTIMATE, topics.RELIABLE)
        self.pub_std = self.create_publisher(JointState, topics.ESTIMATE_STD, topics.RELIABLE)
        self.pub_ext = self.create_publisher(PoseArray, topics.EXTRINSICS, topics.LATCHED)
        # always advertised (published only while the base is estimated): the recorder waits for a
        # publisher on every recorded topic before the run starts
        self.pub_base = self.create_publisher(
            PoseWithCovarianceStamped, topics.BASE_ESTIMATE, topics.RELIABLE
        )
        inputs = (
            (PolygonStamped, topics.marker_corners_topic, "corners"),
            (PoseArray, topics.marker_poses_topic, "poses"),
            (CameraInfo, topics.tracker_info_topic, "info"),
        )
        subs = [
            self.create_subscription(kind, topic(n), self._cb(n, part), topics.RELIABLE)
            for n in self.cam_names
            for kind, topic, part in inputs
        ]
        self.lockstep = self.participant(wait_for=subs)
        self.gate = self.upstream_gate([p.upstream], self.on_tick_done)
        if self.pipe.calibrated:
            self.publish_extrinsics()
        self.get_logger().info(
            f"method {p.method}, {len(self.marker_ids)} markers, {len(self.cam_names)} camera(s)"
        )

    # ------------------------------------------------------------ extrinsics
    def _load_extrinsics(self) -> dict[str, np.ndarray]:
        try:
            out = load_extrinsics(self.p.extrinsics_file, self.cam_names)
        except ValueError as e:  # FileError too: one line, and the node calibrates anew
            self.get_logger().warn(f"extrinsics not loaded: {e}")
            return {}
        if out:
            self.get_logger().info(
                f"extrinsics of {sorted(out)} loaded from {self.p.extrinsics_file}"
            )
        return out

    def _save_extrinsics(self) -> None:
        if self.p.extrinsics_file:
            save_extrinsics(self.p.extrinsics_file, self.pipe.T)

    def publish_extrinsics(self) -> None:
        msg = PoseArray()
        msg.header.frame_id = "base"
        msg.poses = [pose_from_T(self.pipe.T[n]) for n in self.cam_names]
        self.pub_ext.publish(msg)

    # ------------------------------------------------------------ data
    def _cb(self, cam: str, kind: str):
        def cb(msg) -> None:
            key = stamp_ns(msg.header.stamp)
            if self.frames.add(key, cam, kind, msg):  # one tracker output is in
                if self.gate:
                    self.gate.processed(self.gate.upstream[0])
                else:  # free-running: a frame is complete, or superseded by a newer one
                    self.flush(key, final=False)
                    self.flush(key - 1, final=True)

        return cb

    def flush(self, upto_ns: int, final: bool = True) -> None:
        """Estimate every pending frame up to ``upto_ns`` (complete ones only unless
        ``final``)."""
        for key, frame in self.frames.ready(upto_ns, final):
            self.process(key, frame)

    def process(self, key: int, frame: dict) -> None:
        t0 = time.perf_counter()
        views, stamp = {}, None
        for cam, msgs in frame.items():
            stamp = msgs["corners"].header.stamp
            try:
                views[cam] = tracker_view(
                    msgs["info"], msgs["corners"], msgs["poses"], self.marker_ids
                )
            except ValueError as e:
                self.get_logger().warn(
                    f"{cam}: malformed marker message dropped: {e}", throttle_duration_sec=2.0
                )
        if not views:
            return
        t = from_time(stamp)
        was_lost = self.pipe.lost
        e = self.pipe.add_frame(t, views)
        for line in self.pipe.pop_log():
            level, _, text = line.partition(": ")
            log_at(self.get_logger(), level, text)
        if self.pipe.refined_now:
            self.publish_extrinsics()
            self._save_extrinsics()
        if self.pipe.calibrated and not self.was_calibrated:
            self.was_calibrated = True
            self.publish_extrinsics()
            self._save_extrinsics()
        if e is None:
            return
        out = self.output(e, t, was_lost)
        msg = estimate(self.names, 0.0, out.q, out.qd, out.observable)
        msg.header.stamp = stamp
        self.pub.publish(msg)
        sm = estimate_std(self.names, 0.0, out.q_std, out.qd_std, out.observable)
        sm.header.stamp = stamp
        self.pub_std.publish(sm)
        if e.base is not None:
            self.pub_base.publish(base_estimate(e.base, e.base_std, stamp))
        self.outputs += 1
        self.cpu_ms.append(1000 * (time.perf_counter() - t0))

    def on_tick_done(self, stamp) -> None:
        if stamp is not None:
            self.flush(stamp_ns(stamp))
        self.lockstep.done(stamp, None, outputs=self.outputs)

    def close(self) -> None:
        print_cpu_summary(f"state_estimator ({self.p.method})", self.cpu_ms, "estimates")


def main(argv=None) -> int:
    """Entry point: ``python -m visarm_state_estimator --ros-args -p scenario:=FILE``."""
    return run(StateEstimatorNode, argv)
