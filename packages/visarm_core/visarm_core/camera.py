"""Pinhole camera model matching PyBullet's OpenGL projection.

Intrinsics ``K`` follow OpenCV (pixel centres at integer coordinates).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .scenario import CameraConfig
from .transforms import look_at


@dataclass(frozen=True)
class PinholeCamera:
    """A camera of a scenario: size [px], vertical field of view [deg], pose.

    ``T_world_cam`` is the optical frame (z forward, x right, y down) in the
    world frame.
    """

    name: str
    width: int
    height: int
    fov_deg: float
    T_world_cam: np.ndarray
    near: float = 0.02
    far: float = 10.0

    @classmethod
    def from_scenario(cls, cam: CameraConfig) -> "PinholeCamera":
        """Build from one validated ``cameras[]`` entry."""
        return cls(
            cam.name,
            cam.width,
            cam.height,
            cam.fov_deg,
            look_at(cam.position, cam.look_at, cam.up),
        )

    @property
    def K(self) -> np.ndarray:
        """3x3 intrinsic matrix [px]."""
        fy = 0.5 * self.height / np.tan(np.radians(self.fov_deg) / 2)
        return np.array(
            [[fy, 0.0, (self.width - 1) / 2], [0.0, fy, (self.height - 1) / 2], [0.0, 0.0, 1.0]]
        )

    def K_rendered(self, renderer: str) -> np.ndarray:
        """Intrinsics of the images PyBullet's ``renderer`` actually produces.

        TinyRenderer rasterises half a pixel off OpenGL's convention (measured:
        +0.5 px in u, -0.5 px in v); the EGL (OpenGL) renderer follows it.
        """
        K = self.K
        if renderer == "tiny":
            K[0, 2] += 0.5
            K[1, 2] -= 0.5
        return K

    def project(self, p_world: np.ndarray) -> np.ndarray:
        """Pixel coordinates (N x 2) of world points (N x 3) [m]."""
        p = np.atleast_2d(p_world)
        T = np.linalg.inv(self.T_world_cam)
        pc = p @ T[:3, :3].T + T[:3, 3]
        uv = pc @ self.K.T
        return uv[:, :2] / uv[:, 2:3]

    def gl_view_matrix(self) -> list[float]:
        """OpenGL view matrix (column-major, 16 floats) for pybullet.getCameraImage."""
        T = self.T_world_cam
        eye, fwd, down = T[:3, 3], T[:3, 2], T[:3, 1]
        # OpenGL camera: -z forward, y up; rows are the camera axes in world
        R = np.stack([T[:3, 0], -down, -fwd])
        V = np.eye(4)
        V[:3, :3] = R
        V[:3, 3] = -R @ eye
        return V.T.reshape(-1).tolist()

    def gl_projection_matrix(self) -> list[float]:
        """OpenGL projection matrix (column-major) with this camera's vertical FOV."""
        f = 1.0 / np.tan(np.radians(self.fov_deg) / 2)
        a = self.width / self.height
        n, fa = self.near, self.far
        P = np.array(
            [
                [f / a, 0, 0, 0],
                [0, f, 0, 0],
                [0, 0, (fa + n) / (n - fa), 2 * fa * n / (n - fa)],
                [0, 0, -1, 0],
            ]
        )
        return P.T.reshape(-1).tolist()


class PixelNoise:
    """Gaussian pixel noise of ``std`` [grey levels] added to uint8 images, seeded by ``rng`` —
    the one sensor-noise model of the renderer, the benchmarks and the tests.

    The noise of a frame is a window at a random offset of a bank of rounded Gaussian samples
    (``bank_frames`` frames' worth, drawn once from ``rng`` when the first frame comes), added
    in int16 and saturated to 0..255: i.i.d. within a frame, a different draw each frame, and
    20x cheaper than drawing a frame of floats (the renderer's 30 Hz budget).
    """

    def __init__(self, std: float, rng: np.random.Generator, bank_frames: int = 4):
        self.std, self.rng, self.bank_frames = float(std), rng, int(bank_frames)
        self._bank: np.ndarray | None = None

    def __call__(self, rgb: np.ndarray) -> np.ndarray:
        """``rgb`` (uint8) with the noise (unchanged at ``std`` 0)."""
        if self.std <= 0:
            return rgb
        n = rgb.size
        if self._bank is None or self._bank.size < 2 * n:
            draw = self.rng.standard_normal(max(self.bank_frames, 2) * n, dtype=np.float32)
            self._bank = np.rint(self.std * draw).astype(np.int16)
        off = int(self.rng.integers(0, self._bank.size - n + 1))
        out = rgb.astype(np.int16)
        out += self._bank[off : off + n].reshape(rgb.shape)
        return np.clip(out, 0, 255, out=out).astype(np.uint8)


class FrameSchedule:
    """When one camera's frames are due: every ``1 / rate_hz`` [s] of sim time, none inside
    the dropout windows (``[{from_s, to_s}]``, a camera that sends nothing)."""

    def __init__(self, rate_hz: float, dropouts: list[dict] = ()):
        self.rate_hz, self.dropouts, self.last = float(rate_hz), list(dropouts), -1

    def due(self, t: float) -> bool:
        """Whether a frame is to be rendered at ``t`` [s] (a new frame index, not in a
        dropout); the frame counts as taken either way."""
        idx = int(math.floor(t * self.rate_hz + 1e-6))
        if idx <= self.last:
            return False
        self.last = idx
        return not any(d.from_s <= t < d.to_s for d in self.dropouts)

    def next_due_s(self) -> float:
        """The earliest time [s] the next frame can be due (dropouts only remove frames):
        no frame comes before it."""
        return (self.last + 1 - 1e-6) / self.rate_hz


@dataclass(frozen=True)
class FrameTiming:
    """When each row of a frame saw the world, relative to the frame's stamp: a rolling shutter
    reads row ``r`` of ``height`` at ``-readout_s * (1 - r / (height - 1))`` (the stamp is the
    last row's readout, V4L2's default) after exposing it for ``exposure_s`` [s]. Both 0: the
    whole frame is the instant of its stamp."""

    height: int
    exposure_s: float = 0.0
    readout_s: float = 0.0

    @classmethod
    def of(cls, c: CameraConfig) -> "FrameTiming":
        return cls(int(c.height), float(c.exposure_s), float(c.readout_s))

    @property
    def span_s(self) -> float:
        """How long before its stamp a frame starts seeing the world [s]."""
        return self.readout_s + self.exposure_s

    def row_dt(self, v) -> np.ndarray:
        """Mid-exposure time [s] of image row(s) ``v`` [px] relative to the stamp (<= 0)."""
        frac = np.clip(np.asarray(v, float) / max(self.height - 1, 1), 0.0, 1.0)
        return -(self.readout_s * (1.0 - frac) + 0.5 * self.exposure_s)

    def blend_weights(self, step_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Sub-frame times [s] (relative to the stamp, ``step_s`` apart at most) and each
        row's weights on them (height x N, rows summing to 1): a row's exposure window averaged
        over the piecewise-linear interpolation of the sub-frames."""
        n = 1 + max(1, int(math.ceil(self.span_s / step_s - 1e-9)))
        times = np.linspace(-self.span_s, 0.0, n)
        end = -self.readout_s * (1.0 - np.arange(self.height) / max(self.height - 1, 1))
        taps = 16 if self.exposure_s > 0 else 1  # (no exposure: the one instant at the end)
        offs = (np.arange(taps) + 0.5) / taps * self.exposure_s - self.exposure_s
        tau = end[:, None] + offs[None, :]  # rows x taps
        h = times[1] - times[0]
        hat = np.clip(1.0 - np.abs(tau[:, :, None] - times[None, None, :]) / h, 0.0, None)
        w = hat.mean(1)
        return times, w / w.sum(1, keepdims=True)
