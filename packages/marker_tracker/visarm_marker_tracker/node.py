"""marker_tracker — detects the configured ArUco markers in every camera.

Per camera it subscribes to ``image_raw`` + ``camera_info`` (sensor QoS) and
publishes, stamped with the image stamp and frame:

* ``/cameras/<cam>/marker_poses`` (``geometry_msgs/PoseArray``): one pose per
  configured marker, **in the scenario's marker order**; a marker not seen,
  or whose planar flip could not be resolved, has the all-zero quaternion
  (0, 0, 0, 0) — not a rotation, so it cannot be mistaken for a pose.
* ``/cameras/<cam>/marker_corners`` (``geometry_msgs/PolygonStamped``): 4
  points per configured marker in the same order, ``x, y`` = refined corner
  [px] (top-left, top-right, bottom-right, bottom-left), ``z`` = the marker
  id when seen, -1 when not.
* ``/cameras/<cam>/marker_camera_info`` (``sensor_msgs/CameraInfo``,
  reliable): the CameraInfo the detections were computed with, so the
  estimator gets intrinsics with every frame, reliably.
* ``/cameras/<cam>/image_annotated`` (``sensor_msgs/Image``, every
  ``annotate_every``-th frame, 0 = off): detections, marker axes and the
  estimated arm skeleton reprojected.

Core: :mod:`visarm_core.tracking`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import PolygonStamped, PoseArray
from sensor_msgs.msg import CameraInfo, Image, JointState

from visarm_core.estimation import MarkerModel
from visarm_core.model import RobotModel
from visarm_core.params import as_dict, param
from visarm_core.tracking import MarkerTracker, TrackerParams, annotate, skeleton_px
from visarm_ros import topics
from visarm_ros.codecs import joint_vector, marker_corners, marker_poses
from visarm_ros.convert import T_from_pose, image_from_rgb, rgb_from_image, stamp_ns
from visarm_ros.node_base import NodeParams, VisarmNode
from visarm_ros.node_main import print_cpu_summary, run


@dataclass(frozen=True)
class MarkerTrackerParams(NodeParams, TrackerParams):
    """The node's parameters: the common ones, the tracker's and these."""

    annotate_every: int = param(
        1, "annotated image every N frames (only while subscribed; 0: off)", low=0, dynamic=True
    )
    upstream: str = param("camera_sim", "the lockstep participant the images come from")
    max_image_pixels: int = param(
        24_000_000, "larger images are dropped with a warning", "px", low=1, dynamic=True
    )
    max_unpaired: int = param(
        16, "images / camera infos kept per camera while waiting for their pair", low=1
    )


class MarkerTrackerNode(VisarmNode):
    """Images -> marker poses and corners."""

    def __init__(self):
        super().__init__("marker_tracker", MarkerTrackerParams)
        p = self.p
        self.markers = self.scenario["markers"]
        self.sizes = {m["id"]: m["size_m"] for m in self.markers}
        self.model = RobotModel(self.spec)
        self.mm = MarkerModel(self.model, self.markers)
        self.tracker_kw = as_dict(p, TrackerParams)
        self.cams = {}
        self._data_subs = []
        for c in self.scenario["cameras"]:
            n = c["name"]
            self.cams[n] = {
                "tracker": None,
                "K": None,
                "frames": 0,
                "infos": {},
                "waiting": {},
                "pub_poses": self.create_publisher(
                    PoseArray, topics.marker_poses_topic(n), topics.RELIABLE
                ),
                "pub_corners": self.create_publisher(
                    PolygonStamped, topics.marker_corners_topic(n), topics.RELIABLE
                ),
                "pub_annot": self.create_publisher(
                    Image, topics.annotated_topic(n), topics.SENSOR
                ),
                "pub_info": self.create_publisher(
                    CameraInfo, topics.tracker_info_topic(n), topics.RELIABLE
                ),
            }
            self._data_subs += [
                self.create_subscription(
                    CameraInfo, topics.camera_info_topic(n), self._info_cb(n), topics.SENSOR
                ),
                self.create_subscription(
                    Image, topics.image_topic(n), self._image_cb(n), topics.SENSOR
                ),
            ]
        self.estimate = None
        self.extrinsics: dict[str, np.ndarray] = {}
        self.create_subscription(
            JointState, topics.ESTIMATE, lambda m: setattr(self, "estimate", m), topics.RELIABLE
        )
        self.create_subscription(PoseArray, topics.EXTRINSICS, self.on_extrinsics, topics.LATCHED)
        self.outputs = 0
        self.cpu_ms: list[float] = []
        self.faults = ImageFaults(self.get_logger())
        # ready only once the camera streams are matched (no frame lost to discovery)
        self.lockstep = self.participant(wait_for=self._data_subs)
        self.gate = self.upstream_gate([p.upstream], self.on_tick_done)
        self.get_logger().info(
            f"tracking {len(self.markers)} markers "
            f"({self.scenario['marker_dictionary']}) "
            f"in {len(self.cams)} camera(s)"
        )

    def _info_cb(self, name):
        def cb(msg: CameraInfo) -> None:
            c = self.cams[name]
            key = stamp_ns(msg.header.stamp)
            c["infos"][key] = msg
            _bound(c["infos"], key - 2_000_000_000, self.p.max_unpaired)
            if key in c["waiting"]:
                self._handle(name, c["waiting"].pop(key), msg)

        return cb

    def _image_cb(self, name):
        def cb(msg: Image) -> None:
            """Images are processed with the CameraInfo of the same stamp (exact-time pairing)."""
            c = self.cams[name]
            info = c["infos"].get(stamp_ns(msg.header.stamp))
            if info is None:
                key = stamp_ns(msg.header.stamp)
                c["waiting"][key] = msg
                _bound(c["waiting"], key - 2_000_000_000, self.p.max_unpaired)
                return
            self._handle(name, msg, info)

        return cb

    def _handle(self, name: str, msg: Image, info: CameraInfo) -> None:
        try:
            self._tracker(name, info)
            self.process(name, msg, info)
        except Exception as e:  # one image must never stop the node
            self.faults.dropped(name, e)
        if self.gate:
            self.gate.processed(self.gate.upstream[0])

    def _tracker(self, name: str, info: CameraInfo) -> None:
        """The camera's tracker for these intrinsics; ValueError when they are invalid."""
        c = self.cams[name]
        K = np.array(info.k, float).reshape(3, 3)
        d = np.array(info.d, float) if len(info.d) else None
        if c["K"] is not None and np.allclose(K, c["K"]) and _same(d, c.get("D")):
            return
        if not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[2, 2] != 1.0:
            raise ValueError(f"invalid camera_info K {K.ravel().tolist()}")
        if d is not None and not np.all(np.isfinite(d)):
            raise ValueError(f"invalid camera_info D {d.tolist()}")
        tracker = MarkerTracker(
            self.scenario["marker_dictionary"], self.sizes, K, d, **self.tracker_kw
        )
        c["K"], c["D"], c["tracker"] = K, d, tracker

    def process(self, name: str, msg: Image, info: CameraInfo) -> None:
        c = self.cams[name]
        t0 = time.perf_counter()
        rgb = rgb_from_image(msg, self.p.max_image_pixels)
        det = c["tracker"].detect(rgb, self.predicted(name))
        ids = [m["id"] for m in self.markers]
        corners = {i: d.corners for i, d in det.items()}
        poses = {i: d.T_cam_marker for i, d in det.items() if not d.ambiguous}
        c["pub_info"].publish(info)
        c["pub_corners"].publish(marker_corners(msg.header, ids, corners))
        c["pub_poses"].publish(marker_poses(msg.header, ids, poses))
        self.outputs += 1
        self.cpu_ms.append(1000 * (time.perf_counter() - t0))
        c["frames"] += 1
        if (
            self.p.annotate_every > 0
            and c["frames"] % self.p.annotate_every == 0
            and c["pub_annot"].get_subscription_count()
        ):
            c["pub_annot"].publish(self.annotate(name, rgb, det, msg))

    def predicted(self, name: str) -> dict | None:
        """Marker poses the latest estimate predicts in this camera (flip resolution)."""
        T = self.extrinsics.get(name)
        if self.estimate is None or T is None:
            return None
        try:
            q = joint_vector(self.estimate, self.model.spec.joint_names)
        except ValueError:
            return None
        return {
            i: T @ T_bm for i, T_bm in self.mm.marker_poses(q).items()
        }  # one FK for all markers

    def on_extrinsics(self, msg: PoseArray) -> None:
        for c, pose in zip(self.scenario["cameras"], msg.poses):
            self.extrinsics[c["name"]] = T_from_pose(pose)

    def annotate(self, name, rgb, det, msg) -> Image:
        """The operator's view: detections, marker axes, the estimated skeleton."""
        K, T = self.cams[name]["K"], self.extrinsics.get(name)
        skeleton = None
        if self.estimate is not None and T is not None:
            try:
                q = joint_vector(self.estimate, self.model.spec.joint_names)
                skeleton = skeleton_px(self.model, q, T, K)
            except ValueError:
                pass
        out = image_from_rgb(annotate(rgb, det, K, self.sizes, skeleton), 0.0, "")
        out.header = msg.header
        return out

    def on_tick_done(self, stamp) -> None:
        self.lockstep.done(stamp, None, outputs=self.outputs)

    def close(self) -> None:
        print_cpu_summary("marker_tracker", self.cpu_ms)


def _same(a, b) -> bool:
    """Whether two distortion vectors (or None) are the same."""
    if a is None or b is None:
        return a is None and b is None
    return a.shape == b.shape and bool(np.allclose(a, b))


def _bound(d: dict, oldest, most: int) -> None:
    """Drop entries of ``d`` (keyed by stamp [ns]) older than ``oldest`` and all but the
    ``most`` newest: unpaired images or infos never grow the memory."""
    for k in [k for k in d if k < oldest] + sorted(d)[: max(len(d) - most, 0)]:
        d.pop(k, None)


class ImageFaults:
    """Images dropped, counted per camera and cause, each cause reported once."""

    def __init__(self, logger):
        self.logger, self.counts = logger, {}

    def dropped(self, camera: str, e: Exception) -> None:
        cause = f"{type(e).__name__}: {str(e).splitlines()[0][:120] if str(e) else ''}"
        key = (camera, type(e).__name__, str(e)[:40])
        self.counts[key] = self.counts.get(key, 0) + 1
        if self.counts[key] == 1:
            self.logger.warn(f"{camera}: image dropped ({cause}); further ones counted")


def main(argv=None) -> int:
    """Entry point: ``python -m visarm_marker_tracker --ros-args -p scenario:=FILE``."""
    return run(MarkerTrackerNode, argv)
