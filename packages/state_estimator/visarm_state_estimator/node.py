"""state_estimator — joint angles and velocities of the encoderless arm from the cameras.

Subscribes to every camera's ``marker_corners`` and ``marker_poses``; at
start-up recovers each camera's extrinsic ``cT_0`` from the first view, in
which the arm is at its known home (METHOD.md section 1; saved to / loaded
from ``extrinsics_file`` when given, so it is re-usable across runs), then
per frame fuses all cameras with the chosen estimator (parameter
``method``: ``reprojection`` | ``full`` | ``chained``; ``reprojection`` is an
iterated Kalman update of a constant-velocity joint model on all corners,
``accel_std`` [rad/s^2]) and publishes:

* ``/state_estimator/joint_states`` — position [rad] and velocity [rad/s]
  (alpha-beta filter), stamped with the image time; effort = 1 observable / 0
  not (that joint holds its previous value at zero velocity). Never NaN. When too few
  markers are seen (or images stop), **nothing** is published: consumers
  judge freshness by the stamp.
* ``/state_estimator/joint_std`` — 1-sigma per joint; joints the view cannot
  observe are flagged (effort 0) and keep their previous value.
* ``/state_estimator/extrinsics`` (latched) — cT_0 per camera.
* ``/state_estimator/base_pose`` — on a moving platform (``estimate_base``:
  ``auto`` = when the scenario declares base motion and has 2+ cameras), the base's estimated
  displacement from its calibrated pose, with its covariance.

Recovery: after a loss the solve restarts from the last good estimate; if
its reprojection error stays above ``reinit_px``, a coarse global search
(several starts) picks the best.

Core: :mod:`visarm_core.estimation`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from geometry_msgs.msg import PolygonStamped, PoseArray, PoseWithCovarianceStamped
from sensor_msgs.msg import JointState

from visarm_core.estimation import VelocityFilter
from visarm_core.params import param
from visarm_core.pipeline import FrameAssembler, PipelineParams, View, pipeline_from_params
from visarm_ros import topics
from visarm_ros.codecs import (
    base_estimate,
    decode_marker_corners,
    decode_marker_poses,
    estimate,
    estimate_std,
)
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
        self.filter = VelocityFilter(self.spec.n, p.alpha, p.beta)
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
        from sensor_msgs.msg import CameraInfo

        subs = []
        for n in self.cam_names:
            subs += [
                self.create_subscription(
                    PolygonStamped,
                    topics.marker_corners_topic(n),
                    self._cb(n, "corners"),
                    topics.RELIABLE,
                ),
                self.create_subscription(
                    PoseArray, topics.marker_poses_topic(n), self._cb(n, "poses"), topics.RELIABLE
                ),
                self.create_subscription(
                    CameraInfo, topics.tracker_info_topic(n), self._cb(n, "info"), topics.RELIABLE
                ),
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
        f = self.p.extrinsics_file
        if not f or not Path(f).is_file():
            return {}
        d = yaml.safe_load(Path(f).read_text()) or {}
        out = {n: np.array(d[n], float).reshape(4, 4) for n in self.cam_names if n in d}
        self.get_logger().info(f"extrinsics of {sorted(out)} loaded from {f}")
        return out

    def _save_extrinsics(self) -> None:
        f = self.p.extrinsics_file
        if f:
            Path(f).write_text(
                yaml.safe_dump({n: T.round(9).tolist() for n, T in self.pipe.T.items()})
            )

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
                views[cam] = View(
                    np.array(msgs["info"].k, float).reshape(3, 3),
                    decode_marker_corners(msgs["corners"], self.marker_ids),
                    decode_marker_poses(msgs["poses"], self.marker_ids),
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
        if was_lost:
            self.filter.reset(e.q, t)
        q, qd = self.filter.update(e.q, t)
        if e.qd is not None:  # the estimator tracks velocity itself (Kalman state)
            q, qd = e.q, e.qd
        msg = estimate(self.names, 0.0, q, qd, e.observable)
        msg.header.stamp = stamp
        self.pub.publish(msg)
        std = np.where(np.isfinite(e.std), e.std, 1e3)
        sm = estimate_std(self.names, 0.0, std, std * self.p.beta * 30, e.observable)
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
