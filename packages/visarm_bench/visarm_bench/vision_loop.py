"""The node graph's loop in one process, for benchmarks: physics, camera, tracker, estimator.

:class:`VisionLoop` steps the real PyBullet physics (:class:`SimArm`) at the
control rate and, whenever a frame is due, renders the camera (real
rendering, pixel noise), tracks the markers (real OpenCV) and runs the
estimation pipeline — exactly what sim_hardware, camera_sim, marker_tracker
and state_estimator do in lockstep, without DDS. The caller sees only the
estimates (the encoderless rule); ground truth is exposed for metrics.
"""

from __future__ import annotations

import numpy as np

from visarm_core.camera import PinholeCamera, PixelNoise
from visarm_core.estimation import Estimate
from visarm_core.pipeline import (
    FramePipeline,
    PipelineParams,
    View,
    marker_std_of,
    model_std_of,
)
from visarm_core.sim_arm import SimArm
from visarm_core.sim_world import World
from visarm_core.tracking import MarkerTracker

CALIB_FRAMES = 10
REFINE_FRAMES = 30
#: our estimator as the state_estimator node runs it by default
OURS_KW = {
    k: getattr(PipelineParams(), k)
    for k in (
        "accel_std",
        "pixel_std",
        "view_weighting",
        "placement_in_update",
        "refine_spaced_frames",
        "refine_spacing_deg",
    )
}
RENDERER = "auto"  # EGL when the plugin loads (sharper marker edges), else TinyRenderer


class VisionLoop:
    """One camera, ``reprojection`` estimator, control period ``dt`` [s].

    Args:
        s: validated scenario; seed: pixel-noise seed; dt: control period [s].
    """

    def __init__(self, s: dict, seed: int, dt: float = 0.01):
        self.s, self.dt = s, dt
        self.arm = SimArm(s)
        self.world = World(s, markers=True, renderer=RENDERER)
        self.cam = PinholeCamera.from_scenario(s.cameras[0])
        self.K = self.cam.K_rendered(self.world.renderer_name)
        self.tracker = MarkerTracker(
            s.marker_dictionary, {m.id: m.size_m for m in s.markers}, self.K
        )
        self.pipe = FramePipeline(
            s,
            "reprojection",
            calibration_frames=CALIB_FRAMES,
            refine_frames=REFINE_FRAMES,
            marker_std=marker_std_of(PipelineParams()),
            model_std=model_std_of(PipelineParams()),
            **OURS_KW,
        )
        self.noise = PixelNoise(s.cameras[0].pixel_noise_std, np.random.default_rng(seed))
        self.k, self.last_frame = 0, -1
        self.rate = float(s.cameras[0].rate_hz)

    @property
    def t(self) -> float:
        """Current sim time [s]."""
        return self.k * self.dt

    @property
    def q_true(self) -> np.ndarray:
        """TRUE joint positions [rad] — for metrics only."""
        return self.arm.state()[0]

    def sense(self) -> Estimate | None:
        """The estimate of the frame due now (None when no frame is due or nothing was
        estimated)."""
        fi = int(np.floor(self.t * self.rate + 1e-6))
        if fi <= self.last_frame:
            return None
        self.last_frame = fi
        self.world.set_joint_positions(self.q_true)
        img = self.noise(self.world.render(self.cam))
        det = self.tracker.detect(img)
        return self.pipe.add_frame(
            self.t, {"cam0": View(self.K, {i: d.corners for i, d in det.items()})}
        )

    def act(self, q_cmd: np.ndarray) -> None:
        """Send a position command [rad] and advance the physics one control period."""
        self.arm.command_position(q_cmd)
        self.arm.step(self.dt)
        self.k += 1

    def close(self) -> None:
        self.arm.close()
        self.world.close()
