"""One simulated camera, ROS-free: when it takes a frame and what the frame looks like.

Its schedule (rate, dropout windows), its lens (a calibration file's, rendered through it, or
the renderer's own pinhole), its pixel noise and its imaging defects, all seeded by the
scenario's seed and the camera's index: camera_sim publishes what :meth:`SimCamera.image`
returns whenever :meth:`SimCamera.takes` says a frame is taken.
"""

from __future__ import annotations

import numpy as np

from .camera import FrameSchedule, FrameTiming, PinholeCamera, PixelNoise
from .defects import ImageDefects
from .lens import Lens, scenario_lens
from .scenario import CameraConfig, ImagingConfig
from .sim_world import EGL_MAX_SIZE


class SimCamera:
    """The scenario's camera ``c`` (index ``i``) rendered by ``world``'s renderer."""

    def __init__(self, c: CameraConfig, i: int, seed: int, renderer: str):
        self.name = c.name
        self.cam = PinholeCamera.from_scenario(c)
        lens = scenario_lens(c)
        self.render = (
            LensRender.for_renderer(lens, self.cam.T_world_cam, renderer) if lens else None
        )
        self.lens = lens or Lens.pinhole(
            self.cam.K_rendered(renderer), self.cam.width, self.cam.height
        )
        self.schedule = FrameSchedule(c.rate_hz, c.dropouts)
        self.noise = PixelNoise(c.pixel_noise_std, np.random.default_rng([seed, i]))
        self.defects = ImageDefects(c.imaging, seed, i) if c.imaging else None
        self.timing = FrameTiming.of(c)
        step = c.imaging.subframe_s if c.imaging else ImagingConfig().subframe_s
        self._blend = self.timing.blend_weights(step) if self.timing.span_s > 0 else None
        self.frames = 0

    @property
    def needs_history(self) -> bool:
        """Whether a frame shows the world before its stamp (blur, rolling shutter, jitter):
        :meth:`image` then needs ``pose_at``."""
        return self._blend is not None or (self.defects is not None and self.defects.delays)

    @property
    def history_s(self) -> float:
        """How far back before a stamp [s] :meth:`image` may ask ``pose_at`` for."""
        jitter = self.defects.cfg.stamp_jitter_s if self.defects is not None else 0.0
        return self.timing.span_s + jitter

    def takes(self, t: float) -> bool:
        """Whether a frame is taken at ``t`` [s] (due, and not lost to ``drop_fraction``)."""
        due = self.schedule.due(t)
        return due and not (self.defects is not None and self.defects.dropped(self.schedule.last))

    def _render(self, world) -> np.ndarray:
        return self.render(world) if self.render is not None else world.render(self.cam)

    def image(self, world, t: float, pose_at=None) -> np.ndarray:
        """The frame (uint8 H x W x 3) stamped ``t`` [s], as this camera delivers it.

        With ``pose_at(t) -> (q [rad], T_world_base or None)``, the arm at any time up to
        :attr:`history_s` before ``t``, the camera poses ``world`` itself, at ``t`` or at each
        sub-frame (and leaves it posed at the last); without it, ``world`` is taken as posed at
        ``t`` (a camera that :attr:`needs_history` then is a ValueError)."""
        if pose_at is not None:
            rgb = self._exposed(world, t, pose_at)
        elif self.needs_history:
            raise ValueError(
                f"camera {self.name}: blur, rolling shutter or jitter need the arm's past"
            )
        else:
            rgb = self._render(world)
        rgb = self.noise(rgb)
        if self.defects is not None:
            rgb = self.defects(rgb, t, self.schedule.last)
        self.frames += 1
        return rgb

    def _exposed(self, world, t: float, pose_at) -> np.ndarray:
        """The world posed from ``pose_at`` and rendered: once, at the moment the frame was
        taken (up to ``stamp_jitter_s`` before its stamp), or as sub-frames blended row by row
        (:meth:`FrameTiming.blend_weights`)."""
        frame = max(self.schedule.last, 0)
        t_take = t - (self.defects.delay(frame) if self.defects is not None else 0.0)

        def render_at(tk: float) -> np.ndarray:
            q, T_base = pose_at(tk)
            world.set_joint_positions(q)
            if T_base is not None:
                world.set_base_pose(T_base)
            return self._render(world)

        if self._blend is None:
            return render_at(t_take)
        times, w = self._blend
        acc = np.zeros((self.lens.height, self.lens.width, 3), np.float32)
        for k in np.flatnonzero(w.any(0)):
            acc += render_at(t_take + times[k]).astype(np.float32) * w[:, k, None, None].astype(
                np.float32
            )
        return np.clip(acc + 0.5, 0, 255).astype(np.uint8)


class PoseHistory:
    """The arm's recent states as they arrive (time [s], q [rad], T_world_base), for
    :meth:`SimCamera.image`'s ``pose_at``: joints interpolated linearly between states, the base
    pose of the state at or before (it moves slowly); times outside the kept ``keep_s`` are
    clamped to the nearest state."""

    def __init__(self, keep_s: float):
        self.keep_s = float(keep_s)
        self.t: list[float] = []
        self.states: list[tuple[np.ndarray, np.ndarray | None]] = []

    def add(self, t: float, q: np.ndarray, T_base: np.ndarray | None) -> None:
        if self.t and t <= self.t[-1]:
            return
        self.t.append(float(t))
        self.states.append((np.asarray(q, float), T_base))
        while len(self.t) > 2 and self.t[1] < t - self.keep_s:
            del self.t[0], self.states[0]

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray | None]:
        k = int(np.searchsorted(self.t, t, side="right")) - 1
        if k < 0:
            return self.states[0]
        if k >= len(self.t) - 1:
            return self.states[-1]
        a = (t - self.t[k]) / (self.t[k + 1] - self.t[k])
        (q0, T0), (q1, _) = self.states[k], self.states[k + 1]
        return q0 + a * (q1 - q0), T0


class LensRender:
    """Renders what a camera with ``lens`` at pose ``T_world_cam`` sees: an ideal pinhole
    canvas (square pixels, centred: what the renderer draws) covering every ray of the lens
    (up to ``max_half_fov_deg`` off the axis), remapped to the lens's pixels (bicubic: a
    bilinear remap blurs by up to half a pixel wherever a lens pixel falls between the canvas's,
    which no lens does: on the estimation bench's ``q2`` trajectory with k1 = -0.25, clean
    images, 736 detections bilinear, 788 bicubic, 835 without the lens; the small oblique plates
    of links 1 and 2 that decide q1 from q3 there 0 / 7 / 10 times; noisy, q3 1.39 / 0.76 deg).

    Pixels outside the lens model's valid field (where a strong radial model folds back and no
    ray projects to them) stay black. ``max_size`` (width, height) caps the canvas, its focal
    length scaled down to fit: what a renderer draws exactly (:data:`sim_world.EGL_MAX_SIZE`)."""

    def __init__(
        self,
        lens: Lens,
        T_world_cam: np.ndarray,
        max_half_fov_deg: float = 75.0,
        max_size: tuple[int, int] | None = None,
    ):
        import cv2

        self.lens = lens
        # a rectified stream's images are P's ideal pinhole images
        geom = Lens.pinhole(lens.ideal_K, lens.width, lens.height) if lens.rectified else lens
        u, v = np.meshgrid(np.arange(lens.width), np.arange(lens.height))
        uv = np.c_[u.ravel(), v.ravel()].astype(float)
        rays = geom.rays(uv)
        lim = np.tan(np.radians(max_half_fov_deg))
        back = geom.project(np.c_[rays, np.ones(len(rays))])
        self.valid = (np.abs(back - uv).max(1) < 0.05) & (np.abs(rays).max(1) <= lim)
        if not self.valid.any():
            raise ValueError("no pixel of the lens sees a ray within the renderer's field")
        rays = np.where(self.valid[:, None], rays, 0.0)
        f = float(max(geom.K[0, 0], geom.K[1, 1]))  # the canvas keeps the lens's resolution
        ext = np.abs(rays[self.valid]).max(0)
        if max_size is not None:
            f = min(f, (max_size[0] - 7) / (2 * ext[0]), (max_size[1] - 7) / (2 * ext[1]))
        half_w = int(np.ceil(ext[0] * f)) + 2
        half_h = int(np.ceil(ext[1] * f)) + 2
        fov = float(np.degrees(2 * np.arctan((half_h + 0.5) / f)))
        self.canvas = PinholeCamera(
            "canvas", 2 * half_w + 1, 2 * half_h + 1, fov, np.asarray(T_world_cam, float)
        )
        self._rays = rays
        self._maps: dict[str, tuple] = {}
        self._cv2 = cv2

    @classmethod
    def for_renderer(cls, lens: Lens, T_world_cam: np.ndarray, renderer: str) -> "LensRender":
        """The render through ``lens`` that ``renderer`` (a World's ``renderer_name``) draws
        exactly."""
        return cls(lens, T_world_cam, max_size=EGL_MAX_SIZE if renderer == "egl" else None)

    def maps(self, renderer: str):
        """The remap tables for images of ``renderer`` (its pixel convention)."""
        if renderer not in self._maps:
            K = self.canvas.K_rendered(renderer)
            m = self._rays * np.diag(K)[:2] + K[:2, 2]
            m[~self.valid] = -10.0  # outside the canvas: black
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
        return self._cv2.remap(img, m1, m2, self._cv2.INTER_CUBIC)
