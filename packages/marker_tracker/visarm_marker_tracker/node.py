"""marker_tracker — detects the configured ArUco markers in every camera.

Per camera in: ``image_raw`` (any ROS encoding, read as CDR; ``image_raw/compressed`` with
``image_transport`` ``compressed``) + ``camera_info`` (sensor QoS, paired by stamp). Out, with the
image's stamp: ``marker_poses``, ``marker_corners`` (every configured marker in the scenario's
order, undistorted: :mod:`visarm_core.lens`), ``marker_camera_info`` (their pinhole camera), every
``annotate_every``-th frame while watched ``image_annotated`` (:data:`visarm_ros.topics.TOPICS`).
"""

from __future__ import annotations

from geometry_msgs.msg import PolygonStamped, PoseArray
from rclpy.serialization import serialize_message
from sensor_msgs.msg import CameraInfo, Image, JointState

from visarm_core import cdr, tracking
from visarm_core.estimation import MarkerModel
from visarm_core.model import RobotModel
from visarm_core.params import as_dict
from visarm_core.sync import DueBuffer, FaultCounter, FrameAssembler
from visarm_ros import codecs, convert, topics
from visarm_ros.codecs import decode_extrinsics, joint_vector, marker_corners, marker_poses
from visarm_ros.node_base import VisarmNode
from visarm_ros.node_main import print_cpu_summary, run

from .params import MarkerTrackerParams

_OUTPUTS = (  # per camera: (key, type, topic of the camera's name, QoS)
    ("poses", PoseArray, topics.marker_poses_topic, topics.RELIABLE),
    ("corners", PolygonStamped, topics.marker_corners_topic, topics.RELIABLE),
    ("annot", Image, topics.annotated_topic, topics.SENSOR),
    ("info", CameraInfo, topics.tracker_info_topic, topics.RELIABLE),
)


class MarkerTrackerNode(VisarmNode):
    """Images -> marker poses and corners."""

    def __init__(self):
        super().__init__("marker_tracker", MarkerTrackerParams)
        p, sc = self.p, self.scenario
        self.ids, self.sizes = [m.id for m in sc.markers], {m.id: m.size_m for m in sc.markers}
        self.model = RobotModel(self.spec)
        self.mm = MarkerModel(self.model, sc.markers)
        # the arm as estimated, for flips: per camera, what was due by its previous image (in
        # lockstep the estimator is done with it by then, latency or not); subscribed before the
        # images, so that a wait finding both ready hands out the estimate first
        self.estimates = {c.name: DueBuffer(self.latency_s) for c in sc.cameras}
        self.prev_t, self.extrinsics = dict.fromkeys(self.estimates), {}
        self.create_subscription(JointState, topics.ESTIMATE, self.on_estimate, topics.RELIABLE)
        self.create_subscription(PoseArray, topics.EXTRINSICS, self.on_extrinsics, topics.LATCHED)
        self.trackers, self.pairs, self.pubs, self.frames, subs = {}, {}, {}, {}, []
        self.rectified = {c.name: c.rectified for c in sc.cameras}
        self.info_cdr: dict[str, tuple] = {}  # per camera: (its lens's key, ideal info's CDR)
        for c, n in ((c, c.name) for c in sc.cameras):
            kw = as_dict(p, tracking.TrackerParams)
            self.trackers[n] = tracking.CameraTracker(sc.marker_dictionary, self.sizes, **kw)
            self.pairs[n] = FrameAssembler([n], ("image", "info"), max_pending=p.max_unpaired)
            self.frames[n] = 0
            self.pubs[n] = {k: self.create_publisher(t, f(n), q) for k, t, f, q in _OUTPUTS}
            qos = self.stream_qos(topics.SENSOR)
            subs += [  # a raw Image as CDR (codecs.decode_image)
                self.create_subscription(t, f(c), self._cb(n, k), qos, raw=t is Image)
                for k, t, f in topics.camera_inputs(p.image_transport)
            ]
        self.outputs, self.seen = 0, dict.fromkeys(self.pairs)
        self.faults = FaultCounter(self.get_logger().warn, "image")
        status = tracking.tracking_status
        self.status_source = lambda: status(self.seen, self.faults.total, self.outputs)
        # ready only once the camera streams are matched (no frame lost to discovery)
        self.lockstep = self.participant(wait_for=subs)
        self.gate = self.upstream_gate([p.upstream], self.on_tick_done)
        n, d = len(self.pairs), sc.marker_dictionary
        self.get_logger().info(f"tracking {len(self.ids)} markers ({d}) in {n} camera(s)")

    def _cb(self, name: str, part: str):
        def cb(msg) -> None:
            """An image is processed with the CameraInfo of the same stamp (exact time)."""
            try:
                key = convert.stamp_ns(codecs.header_stamp(msg))
            except ValueError as e:  # no Image's bytes: in lockstep the gate's watchdog goes on
                return self.faults.dropped(name, e)
            if self.pairs[name].add(key, name, part, msg):
                for _, frame in self.pairs[name].ready(key):
                    self._handle(name, frame[name]["image"], frame[name]["info"])

        return cb

    def _handle(self, name: str, msg, info: CameraInfo) -> None:
        try:
            self.process(name, msg, info)
        except Exception as e:  # one image must never stop the node
            self.faults.dropped(name, e)
        if self.gate:
            self.gate.processed(self.gate.upstream[0])

    def process(self, name: str, msg, info: CameraInfo) -> None:
        self.frame_cpu.start()
        tracker = self.trackers[name].for_lens(convert.lens_of(info, self.rectified[name]))
        msg = codecs.decode_image(msg)
        rgb = convert.rgb_from_image(msg, self.p.max_image_pixels)
        t, prev = convert.from_time(msg.header.stamp), self.prev_t[name]
        q, self.prev_t[name] = None if prev is None else self.estimates[name].newest(prev), t
        det = tracker.detect(rgb, self.predicted(name, q))
        corners, self.seen[name] = {i: d.corners for i, d in det.items()}, len(det)
        poses = {i: d.T_cam_marker for i, d in det.items() if not d.ambiguous}
        pubs = self.pubs[name]
        pubs["info"].publish(self.ideal_info(name, info, tracker))  # the corners' camera
        pubs["corners"].publish(marker_corners(msg.header, self.ids, corners))
        pubs["poses"].publish(marker_poses(msg.header, self.ids, poses))
        self.outputs += 1
        self.frame_cpu.done()
        self.frames[name] += 1
        every = self.p.annotate_every
        if every > 0 and self.frames[name] % every == 0 and pubs["annot"].get_subscription_count():
            pubs["annot"].publish(self.annotate(name, rgb, det, msg, tracker.K, q))

    def ideal_info(self, name: str, info: CameraInfo, tracker) -> bytes:
        """The CameraInfo of the pinhole camera the corners are in, as CDR: serialised once per
        camera and lens, then only its stamp changes (an object cost a tenth of this node's
        CPU to build and publish at every image)."""
        key = (tracker, info.header.frame_id, info.width, info.height)
        if self.info_cdr.get(name, (None,))[0] != key:
            ideal = serialize_message(convert.ideal_info(info, tracker.K))
            self.info_cdr[name] = (key, ideal)
        stamp = info.header.stamp
        return cdr.restamped(self.info_cdr[name][1], stamp.sec, stamp.nanosec)

    def on_estimate(self, msg: JointState) -> None:
        q = self.decoded(lambda m: joint_vector(m, self.names), msg, "estimate")
        for buf in self.estimates.values() if q is not None else ():
            buf.add(convert.from_time(msg.header.stamp), q)

    def predicted(self, name: str, q) -> dict | None:
        """Marker poses the estimate ``q`` [rad] predicts in this camera (flip resolution)."""
        if (T := self.extrinsics.get(name)) is None or q is None:
            return None
        return dict(zip(self.mm.ids, T @ self.mm.marker_pose_array(q)))

    def on_extrinsics(self, msg: PoseArray) -> None:
        T = self.decoded(lambda m: decode_extrinsics(m, list(self.pairs)), msg, "extrinsics")
        self.extrinsics = T if T is not None else self.extrinsics

    def annotate(self, name, rgb, det, msg, K, q) -> Image:
        """The operator's view: detections, marker axes, the estimated skeleton."""
        T = self.extrinsics.get(name)
        skeleton = None if T is None or q is None else tracking.skeleton_px(self.model, q, T, K)
        out = convert.image_from_rgb(tracking.annotate(rgb, det, K, self.sizes, skeleton), 0.0, "")
        out.header = msg.header
        return out

    def on_tick_done(self, stamp) -> None:
        self.lockstep.done(stamp, None, outputs=self.outputs)

    def close(self) -> None:
        print_cpu_summary("marker_tracker", self.frame_cpu)


def main(argv=None) -> int:
    """Entry point: ``python -m visarm_marker_tracker --ros-args -p scenario:=FILE``."""
    return run(MarkerTrackerNode, argv)
