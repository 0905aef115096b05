"""camera_sim — renders the simulated arm for every camera of the scenario.

Keeps a kinematic PyBullet copy of the scene (robot, surfaces, textured
ArUco plates), poses it from ``/sim/ground_truth/*`` at each tick (joints and
base pose of the same stamp), and when a camera's frame is due publishes
``/cameras/<cam>/image_raw`` (rgb8, sensor-data QoS) and ``camera_info``,
stamped with the sim time of the rendered state. Per camera from the scenario: the lens (a
calibration file's), pixel noise, imaging defects and dropout windows, all seeded. Core:
:mod:`visarm_core.sim_world`, :mod:`visarm_core.sim_camera`.
"""

from __future__ import annotations

import time

from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import CameraInfo, Image, JointState

from visarm_core.sim_camera import PoseHistory, SimCamera
from visarm_core.sim_world import World
from visarm_core.sync import AckAhead, FrameAssembler
from visarm_ros import codecs, topics
from visarm_ros.codecs import diagnostics, joint_vector
from visarm_ros.convert import (
    T_from_pose,
    camera_info_of,
    from_time,
    stamp_ns,
    time_from_ns,
)
from visarm_ros.node_base import VisarmNode
from visarm_ros.node_main import run

from .params import CameraSimParams


class CameraSimNode(VisarmNode):
    """Renders every camera of the scenario from ground truth."""

    def __init__(self):
        super().__init__("camera_sim", CameraSimParams)
        self.world = World(self.scenario, markers=True, renderer=self.p.renderer)
        self.cams = []
        for i, c in enumerate(self.scenario.cameras):
            sc = SimCamera(c, i, self.scenario.seed, self.world.renderer_name)
            sc.pub_img = self.create_publisher(Image, topics.image_topic(c), topics.SENSOR)
            sc.pub_info = self.create_publisher(
                CameraInfo, topics.camera_info_topic(c), topics.SENSOR
            )
            self.cams.append(sc)
        self.history = PoseHistory(max([c.history_s for c in self.cams], default=0.0) + 0.05)
        self.state = FrameAssembler(["arm"], ("joints", "base"))
        self.last_image_stamp = None
        self.ack = AckAhead()
        self.images_sent = 0  # cumulative, announced in lockstep acks
        self.render_s, self.next_diag_t = 0.0, 1.0
        subs = [
            self.create_subscription(
                JointState, topics.GT_JOINTS, self._cb("joints"), self.stream_qos(topics.RELIABLE)
            ),
            self.create_subscription(
                PoseStamped, topics.GT_BASE, self._cb("base"), self.stream_qos(topics.RELIABLE)
            ),
        ]
        self.lockstep = self.participant(wait_for=subs)
        self.get_logger().info(
            f"{len(self.cams)} camera(s), renderer {self.world.renderer_name}, "
            f"{len(self.scenario.markers)} markers"
        )

    def _cb(self, part: str):
        def cb(msg) -> None:
            """Render once joints and base pose of the same stamp are both in (exact time)."""
            key = stamp_ns(msg.header.stamp)
            if self.state.add(key, "arm", part, msg):
                for _, frame in self.state.ready(key):
                    self.render(frame["arm"]["joints"], frame["arm"]["base"])

        return cb

    def render(self, js: JointState, base: PoseStamped) -> None:
        t = from_time(js.header.stamp)
        q, T_base = joint_vector(js, self.names), T_from_pose(base.pose)
        self.history.add(t, q, T_base)
        for c in [c for c in self.cams if c.takes(t)]:
            self.publish_frame(c, t, js.header.stamp)  # the camera poses the world (history)
        # done until the next frame is due (+ the modelled latency: it renders meanwhile)
        next_ns = min(int(c.schedule.next_due_s() * 1e9) for c in self.cams)
        upto = self.ack.after(stamp_ns(js.header.stamp), next_ns + self.latency_ns)
        if upto is not None:
            self.lockstep.done(time_from_ns(upto), self.last_image_stamp, self.images_sent)

    def publish_frame(self, c: SimCamera, t: float, stamp) -> None:
        t0 = time.perf_counter()
        self.frame_cpu.start()
        frame_id = f"{c.name}_optical"
        image = codecs.image(c.image(self.world, t, self.history), stamp, frame_id)
        info = camera_info_of(c.lens, t, frame_id)
        info.header.stamp = stamp
        # image, then its info, as image_transport's CameraPublisher sends them: the info's
        # receive time is the frame's arrival, not the start of its rendering
        c.pub_img.publish(image)
        c.pub_info.publish(info)
        self.images_sent += 1
        self.frame_cpu.done()
        self.render_s += time.perf_counter() - t0
        self.last_image_stamp = stamp
        if t >= self.next_diag_t:  # once a second: the frame counts a bench reads
            self.next_diag_t = t + 1.0
            self.publish_diagnostics()

    def publish_diagnostics(self) -> None:
        values = {
            "renderer": self.world.renderer_name,
            "mean_frame_ms": f"{1000 * self.render_s / max(1, self.images_sent):.1f}",
        }
        values.update({f"{c.name}_frames": c.frames for c in self.cams})
        values.update(self.frame_cpu.stats())
        self.pub_diag.publish(diagnostics("camera_sim", "rendering", values))

    def close(self) -> None:
        if self.images_sent:
            print(
                f"[INFO] {self.images_sent} frames rendered ({self.world.renderer_name}, "
                f"{1000 * self.render_s / self.images_sent:.1f} ms/frame incl. noise)"
            )
        self.world.close()


def main(argv=None) -> int:
    """Entry point: ``python -m visarm_camera_sim --ros-args -p scenario:=FILE``."""
    return run(CameraSimNode, argv)
