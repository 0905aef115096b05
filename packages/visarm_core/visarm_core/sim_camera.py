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
from .lens import Lens, scenario_lens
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


class LensRender:
    """Renders what a camera with ``lens`` at pose ``T_world_cam`` sees: an ideal pinhole
    canvas (square pixels, centred: what the renderer draws) covering every ray of the lens
    (up to ``max_half_fov_deg`` off the axis), remapped to the lens's pixels (bilinear)."""

    def __init__(self, lens: Lens, T_world_cam: np.ndarray, max_half_fov_deg: float = 75.0):
        import cv2

        self.lens = lens
        # a rectified stream's images are P's ideal pinhole images
        geom = Lens.pinhole(lens.ideal_K, lens.width, lens.height) if lens.rectified else lens
        u, v = np.meshgrid(np.arange(lens.width), np.arange(lens.height))
        rays = geom.rays(np.c_[u.ravel(), v.ravel()])
        lim = np.tan(np.radians(max_half_fov_deg))
        rays = np.clip(rays, -lim, lim)
        f = float(max(geom.K[0, 0], geom.K[1, 1]))  # the canvas keeps the lens's resolution
        half_w = int(np.ceil(np.abs(rays[:, 0]).max() * f)) + 2
        half_h = int(np.ceil(np.abs(rays[:, 1]).max() * f)) + 2
        fov = float(np.degrees(2 * np.arctan((half_h + 0.5) / f)))
        self.canvas = PinholeCamera(
            "canvas", 2 * half_w + 1, 2 * half_h + 1, fov, np.asarray(T_world_cam, float)
        )
        self._rays = rays
        self._maps: dict[str, tuple] = {}
        self._cv2 = cv2

    def maps(self, renderer: str):
        """The remap tables for images of ``renderer`` (its pixel convention)."""
        if renderer not in self._maps:
            K = self.canvas.K_rendered(renderer)
            m = self._rays * np.diag(K)[:2] + K[:2, 2]
            shape = (self.lens.height, self.lens.width)
            mx = m[:, 0].reshape(shape).astype(np.float32)
            my = m[:, 1].reshape(shape).astype(np.float32)
            self._maps[renderer] = self._cv2.convertMaps(mx, my, self._cv2.CV_16SC2)
        return self._maps[renderer]

    def __call__(self, world) -> np.ndarray:
        """The lens's image (uint8 H x W x 3) of ``world`` (a
        :class:`visarm_core.sim_world.World`)."""
        img = world.render(self.canvas)
        m1, m2 = self.maps(world.renderer_name)
        return self._cv2.remap(img, m1, m2, self._cv2.INTER_LINEAR)
