"""state_estimator — joint angles and velocities of the encoderless arm from the cameras.

Subscribes to every camera's ``marker_corners``, camera info and, for a method that reads them,
``marker_poses`` (as CDR; the tracker's outputs); the frames of one image time, assembled, go
through :class:`visarm_core.pipeline.FramePipeline` (the extrinsic calibration at home, saved to /
loaded from ``extrinsics_file``; per-frame estimation, parameter ``method``; loss and recovery).
Publishes ``/state_estimator/joint_states`` (q [rad], qd [rad/s], effort = 1 observable / 0
held; stamped with the image time; never NaN; nothing when too few markers are seen: consumers
judge freshness by the stamp), ``joint_std`` (1-sigma), ``extrinsics`` (latched) and, on a moving
platform, ``base_pose``. Nothing here reads ground truth.
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import PolygonStamped, PoseArray, PoseWithCovarianceStamped
from sensor_msgs.msg import CameraInfo, JointState

from visarm_core import pipeline
from visarm_core.sync import FaultCounter, FrameAssembler
from visarm_ros import codecs, topics
from visarm_ros.convert import from_time, stamp_ns
from visarm_ros.node_base import VisarmNode
from visarm_ros.node_main import print_cpu_summary, run

from .params import StateEstimatorParams

_INPUTS = (  # (type, topic of the camera's name, part of a frame, as CDR: see codecs)
    (PolygonStamped, topics.marker_corners_topic, "corners", True),
    (PoseArray, topics.marker_poses_topic, "poses", True),
    (CameraInfo, topics.tracker_info_topic, "info", True),
)


class StateEstimatorNode(VisarmNode):
    """Marker observations -> joint state estimate."""

    def __init__(self):
        super().__init__("state_estimator", StateEstimatorParams)
        p, sc = self.p, self.scenario
        self.marker_ids, self.cam_names = [m.id for m in sc.markers], [c.name for c in sc.cameras]
        self.pipe = pipeline.pipeline_from_params(
            sc, p, *self._load_extrinsics(), background_refine=not p.lockstep
        )  # in real time a refinement runs beside the frames, not holding them up
        self.was_calibrated, self.status_source = self.pipe.calibrated, self.pipe.status
        self.output = pipeline.EstimateOutput(self.spec.n, p.alpha, p.beta)
        # the plates' poses only for a method that reads them: a message less to receive a frame
        inputs = [i for i in _INPUTS if i[2] != "poses" or self.pipe.est.uses_poses]
        self.frames = FrameAssembler(self.cam_names, tuple(part for _, _, part, _ in inputs))
        self.faults = FaultCounter(self.get_logger().warn, "marker message")
        self.outputs = 0
        self.pub = self.create_publisher(JointState, topics.ESTIMATE, topics.RELIABLE)
        self.pub_std = self.create_publisher(JointState, topics.ESTIMATE_STD, topics.RELIABLE)
        self.pub_ext = self.create_publisher(PoseArray, topics.EXTRINSICS, topics.LATCHED)
        # always advertised (published only while the base is estimated): the recorder waits for a
        # publisher on every recorded topic before the run starts
        self.pub_base = self.create_publisher(
            PoseWithCovarianceStamped, topics.BASE_ESTIMATE, topics.RELIABLE
        )
        subs = [
            self.create_subscription(
                kind, topic(n), self._cb(n, part), self.stream_qos(topics.RELIABLE), raw=raw
            )
            for n in self.cam_names
            for kind, topic, part, raw in inputs
        ]
        self.lockstep = self.participant(wait_for=subs)
        self.gate = self.upstream_gate([p.upstream], self.on_tick_done)
        if self.pipe.calibrated:
            self.pub_ext.publish(codecs.extrinsics(self.pipe.T, self.cam_names))
        self.get_logger().info(
            f"method {p.method}, {len(self.marker_ids)} markers, {len(self.cam_names)} camera(s)"
        )

    def _load_extrinsics(self) -> tuple[dict[str, np.ndarray], tuple | None]:
        path = self.p.extrinsics_file
        try:
            out, arm = pipeline.load_calibration(path, self.cam_names, self.spec.n)
        except ValueError as e:  # FileError too: one line, and the node calibrates anew
            self.get_logger().warn(f"extrinsics not loaded: {e}")
            return {}, None
        if out:
            with_arm = ", with the arm model's calibration" if arm is not None else ""
            self.get_logger().info(f"extrinsics of {sorted(out)}{with_arm} loaded from {path}")
        return out, arm

    def _cb(self, cam: str, kind: str):
        def cb(msg) -> None:
            try:
                key = stamp_ns(codecs.header_stamp(msg))
            except ValueError as e:
                self.faults.dropped(cam, e)
                return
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
        for _, frame in self.frames.ready(upto_ns, final):
            self.process(frame)

    def process(self, frame: dict) -> None:
        self.frame_cpu.start()
        views = {}
        for cam, m in frame.items():
            try:
                views[cam] = codecs.tracker_view(m, self.marker_ids, self.pipe.est.uses_poses)
            except ValueError as e:
                self.faults.dropped(cam, e)
        if not views:
            return
        stamp = codecs.header_stamp(next(iter(frame.values()))["info"])
        t, was_lost = from_time(stamp), self.pipe.lost
        e = self.pipe.add_frame(t, views)
        self.log_events(self.pipe.pop_log())
        if self.pipe.refined_now or (self.pipe.calibrated and not self.was_calibrated):
            self.was_calibrated = True
            self.pub_ext.publish(codecs.extrinsics(self.pipe.T, self.cam_names))
            if self.p.extrinsics_file:
                pipeline.save_extrinsics(self.p.extrinsics_file, self.pipe.T, self.pipe.model_fit)
        if e is None:
            return
        fresh = self.pipe.recalibrated_now  # a step now may be the calibration's, not motion
        o, names = self.output(e, t, was_lost or fresh), self.names
        self.pub.publish(codecs.estimate(names, stamp, o.q, o.qd, o.observable, fresh))
        self.pub_std.publish(codecs.estimate_std(names, stamp, o.q_std, o.qd_std, o.observable))
        if e.base is not None:
            self.pub_base.publish(codecs.base_estimate(e.base, e.base_std, stamp))
        self.outputs += 1
        self.frame_cpu.done()

    def on_tick_done(self, stamp) -> None:
        if stamp is not None:
            self.flush(stamp_ns(stamp) - self.latency_ns)  # the frames due by it
        self.lockstep.done(stamp, None, outputs=self.outputs)

    def close(self) -> None:
        print_cpu_summary(f"state_estimator ({self.p.method})", self.frame_cpu, "estimates")


def main(argv=None) -> int:
    """Entry point: ``python -m visarm_state_estimator --ros-args -p scenario:=FILE``."""
    return run(StateEstimatorNode, argv)
