"""One simulated camera, ROS-free: when it takes a frame and what the frame looks like.

Its schedule (rate, dropout windows), its lens (a calibration file's, rendered through it, or
the renderer's own pinhole), its pixel noise and its imaging defects, all seeded by the
scenario's seed and the camera's index: camera_sim publishes what :meth:`SimCamera.image`
returns whenever :meth:`SimCamera.takes` says a frame is taken.
"""

from __future__ import annotations

import numpy as np

from .camera import FrameSchedule, PinholeCamera, PixelNoise
from .defects import ImageDefects
from .lens import Lens, LensRender, scenario_lens
from .scenario import CameraConfig


class SimCamera:
    """The scenario's camera ``c`` (index ``i``) rendered by ``world``'s renderer."""

    def __init__(self, c: CameraConfig, i: int, seed: int, renderer: str):
        self.name = c.name
        self.cam = PinholeCamera.from_scenario(c)
        lens = scenario_lens(c)
        self.render = LensRender(lens, self.cam.T_world_cam) if lens else None
        self.lens = lens or Lens.pinhole(
            self.cam.K_rendered(renderer), self.cam.width, self.cam.height
        )
        self.schedule = FrameSchedule(c.rate_hz, c.dropouts)
        self.noise = PixelNoise(c.pixel_noise_std, np.random.default_rng([seed, i]))
        self.defects = ImageDefects(c.imaging, seed, i) if c.imaging else None
        self.frames = 0

    def takes(self, t: float) -> bool:
        """Whether a frame is taken at ``t`` [s] (due, and not lost to ``drop_fraction``)."""
        due = self.schedule.due(t)
        return due and not (self.defects is not None and self.defects.dropped(self.schedule.last))

    def image(self, world, t: float) -> np.ndarray:
        """The frame (uint8 H x W x 3) of ``world`` at ``t`` [s], as this camera delivers it."""
        rgb = self.render(world) if self.render is not None else world.render(self.cam)
        rgb = self.noise(rgb)
        if self.defects is not None:
            rgb = self.defects(rgb, t, self.schedule.last)
        self.frames += 1
        return rgb
