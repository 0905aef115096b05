"""camera_sim — renders the simulated arm for every camera of the scenario.

Keeps a kinematic PyBullet copy of the scene (robot, surfaces, textured
ArUco plates), poses it from ``/sim/ground_truth/*`` at each tick, and when
a camera's frame is due publishes ``/cameras/<cam>/image_raw`` (rgb8,
sensor-data QoS) and ``camera_info``, stamped with the sim time of the
rendered state. Per-camera pixel noise (seeded) and dropout windows (no
image at all) come from the scenario.

Parameters: ``scenario`` (path), ``renderer`` (``auto`` = EGL when the
plugin loads, else TinyRenderer | ``egl`` | ``tiny``), ``lockstep`` (true).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import CameraInfo, Image, JointState

from visarm_core.camera import PinholeCamera, add_pixel_noise
from visarm_core.params import param
from visarm_core.sim_world import World
from visarm_ros import topics
from visarm_ros.codecs import diagnostics, joint_vector
from visarm_ros.convert import T_from_pose, camera_info, from_time, image_from_rgb, stamp_ns
from visarm_ros.node_base import NodeParams, VisarmNode
from visarm_ros.node_main import run


def frame_due(t: float, rate_hz: float, last_index: int) -> int | None:
    """Index of the frame due at time ``t`` [s] if a new one is, else None."""
    idx = int(math.floor(t * rate_hz + 1e-6))
    return idx if idx > last_index else None


def in_dropout(t: float, dropouts: list[dict]) -> bool:
    """True if ``t`` [s] falls in one of the ``{from_s, to_s}`` windows."""
    return any(d["from_s"] <= t < d["to_s"] for d in dropouts)


@dataclass(frozen=True)
class CameraSimParams(NodeParams):
    """The node's parameters: the common ones and the renderer."""

    renderer: str = param(
        "auto", "PyBullet renderer (auto: EGL when it loads)", choices=("auto", "egl", "tiny")
    )


class CameraSimNode(VisarmNode):
    """Renders every camera of the scenario from ground truth."""

    def __init__(self):
        super().__init__("camera_sim", CameraSimParams)
        self.world = World(self.scenario, markers=True, renderer=self.p.renderer)
        self.cams = []
        for i, c in enumerate(self.scenario["cameras"]):
            cam = PinholeCamera.from_scenario(c)
            self.cams.append(
                {
                    "cfg": c,
                    "cam": cam,
                    "last": -1,
                    "frames": 0,
                    "frame_id": f"{c['name']}_optical",
                    "rng": np.random.default_rng([self.scenario["seed"], i]),
                    "pub_img": self.create_publisher(
                        Image, topics.image_topic(c["name"]), topics.SENSOR
                    ),
                    "pub_info": self.create_publisher(
                        CameraInfo, topics.camera_info_topic(c["name"]), topics.SENSOR
                    ),
                }
            )
        self._pending: dict[int, dict] = {}
        self.last_image_stamp = None
        self.images_sent = 0  # cumulative, announced in lockstep acks
        self.render_s = 0.0
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.RELIABLE)
        subs = [
            self.create_subscription(
                JointState, topics.GT_JOINTS, self.on_joints, topics.RELIABLE
            ),
            self.create_subscription(PoseStamped, topics.GT_BASE, self.on_base, topics.RELIABLE),
        ]
        self.lockstep = self.participant(wait_for=subs)
        self.get_logger().info(
            f"{len(self.cams)} camera(s), renderer {self.world.renderer_name}, "
            f"{len(self.scenario['markers'])} markers"
        )

    def on_joints(self, msg: JointState) -> None:
        self._pending.setdefault(stamp_ns(msg.header.stamp), {})["joints"] = msg
        self._try(stamp_ns(msg.header.stamp))

    def on_base(self, msg: PoseStamped) -> None:
        self._pending.setdefault(stamp_ns(msg.header.stamp), {})["base"] = msg
        self._try(stamp_ns(msg.header.stamp))

    def _try(self, key: int) -> None:
        """Render once joints and base pose of the same stamp are both in (exact-time sync)."""
        entry = self._pending.get(key, {})
        if "joints" not in entry or "base" not in entry:
            return
        for k in [k for k in self._pending if k <= key]:
            del self._pending[k]
        js = entry["joints"]
        t = from_time(js.header.stamp)
        due = [
            (c, i)
            for c in self.cams
            if (i := frame_due(t, c["cfg"]["rate_hz"], c["last"])) is not None
        ]
        if due:
            self.world.set_joint_positions(joint_vector(js, self.names))
            self.world.set_base_pose(T_from_pose(entry["base"].pose))
        for c, idx in due:
            c["last"] = idx
            if in_dropout(t, c["cfg"]["dropouts"]):
                continue
            self.publish_frame(c, t, js.header.stamp)
        self.lockstep.done(js.header.stamp, self.last_image_stamp, outputs=self.images_sent)

    def publish_frame(self, c: dict, t: float, stamp) -> None:
        t0 = time.perf_counter()
        rgb = add_pixel_noise(self.world.render(c["cam"]), c["cfg"]["pixel_noise_std"], c["rng"])
        img = image_from_rgb(rgb, t, c["frame_id"])
        img.header.stamp = stamp
        info = camera_info(
            c["cam"].K_rendered(self.world.renderer_name),
            c["cam"].width,
            c["cam"].height,
            t,
            c["frame_id"],
        )
        info.header.stamp = stamp
        c["pub_info"].publish(info)
        c["pub_img"].publish(img)
        c["frames"] += 1
        self.images_sent += 1
        self.render_s += time.perf_counter() - t0
        self.last_image_stamp = stamp
        n = sum(x["frames"] for x in self.cams)
        if n % 100 == 0:
            self.publish_diagnostics()

    def publish_diagnostics(self) -> None:
        n = max(1, sum(x["frames"] for x in self.cams))
        values = {
            "renderer": self.world.renderer_name,
            "mean_frame_ms": f"{1000 * self.render_s / n:.1f}",
        }
        values.update({f"{c['cfg']['name']}_frames": c["frames"] for c in self.cams})
        self.pub_diag.publish(diagnostics("camera_sim", "rendering", values))

    def close(self) -> None:
        n = sum(x["frames"] for x in self.cams)
        if n:
            print(
                f"[INFO] {n} frames rendered ({self.world.renderer_name}, "
                f"{1000 * self.render_s / n:.1f} ms/frame incl. noise)"
            )
        self.world.close()


def main(argv=None) -> int:
    """Entry point: ``python -m visarm_camera_sim --ros-args -p scenario:=FILE``."""
    return run(CameraSimNode, argv)
