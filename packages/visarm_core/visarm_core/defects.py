"""What real cameras do to images, ROS-free: a scenario camera's ``imaging:`` block.

Applied by camera_sim to each rendered frame, in this order: gain, gamma and a sinusoidal
illumination change (``illumination`` of ``illumination_period_s``); smoke or dust blobs drifting
over the view (``smoke`` of them, ``smoke_radius_px``, ``smoke_opacity``); radiation specks —
``hot_pixels`` saturated pixels and ``streaks`` bright particle tracks ``streak_px`` long, new
ones every frame (the dominant image defect near a source); JPEG compression at
``jpeg_quality``. ``drop_fraction`` of the frames are lost outright. Everything is seeded by
the scenario's seed, the camera and the frame index: the same run gives the same images on any
machine. (Motion blur and rolling shutter, which need sub-frame renders, are not modelled yet.)
"""

from __future__ import annotations

import numpy as np

from .scenario import ImagingConfig


class ImageDefects:
    """The defects of one camera (``cfg`` its ``imaging:``; ``seed``: the scenario's;
    ``camera``: its index)."""

    def __init__(self, cfg: ImagingConfig, seed: int, camera: int):
        self.cfg, self.seed, self.camera = cfg, int(seed), int(camera)

    def _rng(self, frame: int, what: int) -> np.random.Generator:
        return np.random.default_rng([self.seed, self.camera, int(frame), what])

    def dropped(self, frame: int) -> bool:
        """Whether frame index ``frame`` is lost."""
        return self.cfg.drop_fraction > 0 and self._rng(frame, 0).random() < self.cfg.drop_fraction

    @property
    def delays(self) -> bool:
        """Whether frames are taken before their stamps."""
        return self.cfg.stamp_jitter_s > 0

    def delay(self, frame: int) -> float:
        """How long before its stamp frame index ``frame`` was taken [s] (``stamp_jitter_s``)."""
        j = self.cfg.stamp_jitter_s
        return float(self._rng(frame, 3).uniform(0.0, j)) if j > 0 else 0.0

    def __call__(self, rgb: np.ndarray, t: float, frame: int) -> np.ndarray:
        """Frame ``frame`` (uint8 H x W x 3) taken at ``t`` [s], as this camera delivers it."""
        c = self.cfg
        img = rgb
        light = c.gain * (1.0 + c.illumination * np.sin(2 * np.pi * t / c.illumination_period_s))
        if light != 1.0 or c.gamma != 1.0:
            lut = np.clip(255.0 * (np.arange(256) / 255.0) ** c.gamma * light, 0, 255)
            img = lut.astype(np.uint8)[img]
        if c.smoke:
            img = self._smoke(img, t)
        if c.hot_pixels or c.streaks:
            img = self._specks(img, frame)
        if c.jpeg_quality:
            import cv2

            ok, buf = cv2.imencode(
                ".jpg", img[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, c.jpeg_quality]
            )
            img = cv2.imdecode(buf, cv2.IMREAD_COLOR)[:, :, ::-1] if ok else img
        return np.ascontiguousarray(img)

    def _smoke(self, img: np.ndarray, t: float) -> np.ndarray:
        """Grey blobs drifting slowly (each on a seeded path across the view)."""
        h, w = img.shape[:2]
        rng = self._rng(0, 1)  # the blobs' paths: fixed for the run
        yy, xx = np.mgrid[0:h, 0:w]
        alpha = np.zeros((h, w), np.float32)
        for _ in range(self.cfg.smoke):
            x0, y0 = rng.uniform(0, w), rng.uniform(0, h)
            vx, vy = rng.normal(0, 20, 2)  # [px/s]
            x, y = (x0 + vx * t) % w, (y0 + vy * t) % h
            d2 = (xx - x) ** 2 + (yy - y) ** 2
            alpha = np.maximum(alpha, np.exp(-d2 / (2 * self.cfg.smoke_radius_px**2)))
        a = (self.cfg.smoke_opacity * alpha)[:, :, None]
        return (img * (1 - a) + 200.0 * a).astype(np.uint8)

    def _specks(self, img: np.ndarray, frame: int) -> np.ndarray:
        """Saturated hot pixels and bright streaks, new every frame."""
        import cv2

        h, w = img.shape[:2]
        rng = self._rng(frame, 2)
        out = img.copy()
        n = self.cfg.hot_pixels
        out[rng.integers(0, h, n), rng.integers(0, w, n)] = 255
        for _ in range(self.cfg.streaks):
            x, y = rng.uniform(0, w), rng.uniform(0, h)
            a = rng.uniform(0, np.pi)
            dx, dy = self.cfg.streak_px * np.cos(a) / 2, self.cfg.streak_px * np.sin(a) / 2
            p0, p1 = (int(x - dx), int(y - dy)), (int(x + dx), int(y + dy))
            cv2.line(out, p0, p1, (255, 255, 255), 1, cv2.LINE_AA)
        return out
