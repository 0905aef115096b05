"""Real camera models, ROS-free: a ROS calibration file's lens, distortion on and off.

A camera is described as ROS camera_calibration writes it: ``camera_matrix`` K, a
``distortion_model`` with its coefficients D — ``plumb_bob`` (k1 k2 p1 p2 k3),
``rational_polynomial`` (k1 k2 p1 p2 k3 k4 k5 k6), ``equidistant`` (the fisheye model, k1 k2
k3 k4), or none — and a ``projection_matrix`` P, the intrinsics of the rectified (ideal
pinhole) image.

The documented rule: the tracker undistorts every detected corner with K and D and expresses
it in the ideal pinhole camera of P's intrinsics (what ROS image_geometry's ``rectifyPoint``
does); everything downstream — the estimator's projection and Jacobians, the extrinsic
calibration, the bundle adjustment — is then exact pinhole geometry in that camera. An image
that is already rectified (a driver's ``image_rect``, whose CameraInfo still carries the raw
lens's D) is marked ``rectified`` in the scenario: its corners are taken as they are, in P.

The simulator renders through the same model (:class:`visarm_core.sim_camera.LensRender`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: distortion models and their coefficient counts
MODELS = {"plumb_bob": 5, "rational_polynomial": 8, "equidistant": 4}


class LensError(ValueError):
    """A calibration that cannot be used: the message names the file and the field."""


@dataclass(frozen=True)
class Lens:
    """One camera's lens: image size [px], ``K`` (3x3) [px], ``model`` (a :data:`MODELS` key,
    or ``""``: none), ``D``, ``P`` (3x4) [px]; ``rectified``: its images are already ideal."""

    width: int
    height: int
    K: np.ndarray
    model: str
    D: np.ndarray
    P: np.ndarray
    rectified: bool = False

    def __post_init__(self):
        if self.model and self.model not in MODELS:
            raise LensError(
                f"unknown distortion_model '{self.model}' (known: {', '.join(MODELS)}, or none)"
            )
        if self.model and len(self.D) != MODELS[self.model]:
            raise LensError(
                f"distortion_model {self.model} takes {MODELS[self.model]} coefficients, "
                f"got {len(self.D)}"
            )
        for name, M in (("camera_matrix", self.K), ("projection_matrix", self.P[:, :3])):
            if not np.all(np.isfinite(M)) or M[0, 0] <= 0 or M[1, 1] <= 0 or M[2, 2] != 1.0:
                raise LensError(f"{name} {np.asarray(M).ravel().tolist()} is not a camera's")
        if not np.all(np.isfinite(self.D)):
            raise LensError(f"distortion coefficients {self.D.tolist()} are not finite")

    @classmethod
    def pinhole(cls, K: np.ndarray, width: int, height: int) -> "Lens":
        """An ideal pinhole camera (no distortion, P = [K | 0])."""
        K = np.asarray(K, float)
        return cls(width, height, K, "", np.zeros(0), np.c_[K, np.zeros(3)])

    @property
    def distorted(self) -> bool:
        """Whether its raw images are distorted (a model with a non-zero coefficient)."""
        return bool(self.model) and bool(np.any(self.D != 0)) and not self.rectified

    @property
    def ideal_K(self) -> np.ndarray:
        """The intrinsics [px] corners are expressed in downstream: P's (K's when P is unset)."""
        K = self.P[:, :3]
        return K.copy() if K[0, 0] > 0 else self.K.copy()

    def rays(self, uv: np.ndarray) -> np.ndarray:
        """Normalised, undistorted image coordinates (N x 2: x/z, y/z) of raw pixels ``uv``."""
        import cv2

        pts = np.asarray(uv, np.float64).reshape(-1, 1, 2)
        if not self.distorted:
            K = self.ideal_K if self.rectified else self.K
            return (pts.reshape(-1, 2) - K[:2, 2]) / np.diag(K)[:2]
        if self.model == "equidistant":
            crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
            out = cv2.fisheye.undistortPoints(pts, self.K, self.D, criteria=crit)
        else:
            # to convergence (the default stops after 5 iterations: px off at strong distortion)
            crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
            out = cv2.undistortPoints(pts, self.K, self.D, None, None, None, crit)
        return out.reshape(-1, 2)

    def undistort(self, uv: np.ndarray) -> np.ndarray:
        """Raw pixels ``uv`` (N x 2) as pixels of the ideal pinhole camera :attr:`ideal_K`."""
        uv = np.asarray(uv, float)
        if not self.distorted:
            return uv.copy()  # ideal already (no lens, or a rectified image in P)
        K = self.ideal_K
        return self.rays(uv) * np.diag(K)[:2] + K[:2, 2]

    def stretch(self, ideal_uv: np.ndarray, h: float = 0.25) -> np.ndarray:
        """How much undistortion magnifies a raw pixel's noise at each ideal corner (N x 2, in
        :attr:`ideal_K`): the largest singular value of d(ideal)/d(raw) (1 for an undistorted
        or rectified image; large where a strong radial model nears its fold)."""
        uv = np.asarray(ideal_uv, float).reshape(-1, 2)
        if not self.distorted:
            return np.ones(len(uv))
        K = self.ideal_K
        rays = (uv - K[:2, 2]) / np.diag(K)[:2]
        raw = self.project(np.c_[rays, np.ones(len(rays))])
        base = self.undistort(raw)
        J = np.stack(
            [
                (self.undistort(raw + [h, 0.0]) - base) / h,
                (self.undistort(raw + [0.0, h]) - base) / h,
            ],
            axis=2,
        )  # N x 2 x 2
        return np.linalg.svd(J, compute_uv=False)[:, 0]

    def project(self, p_cam: np.ndarray) -> np.ndarray:
        """Raw pixels (N x 2) of camera-frame points (N x 3) [m], through the lens (OpenCV's
        projection of the model)."""
        import cv2

        p = np.asarray(p_cam, np.float64).reshape(-1, 1, 3)
        zero = np.zeros(3)
        if not self.distorted:
            K = self.ideal_K if self.rectified else self.K
            x = p.reshape(-1, 3)
            return (x[:, :2] / x[:, 2:3]) * np.diag(K)[:2] + K[:2, 2]
        if self.model == "equidistant":
            uv, _ = cv2.fisheye.projectPoints(p, zero, zero, self.K, self.D)
        else:
            uv, _ = cv2.projectPoints(p, zero, zero, self.K, self.D)
        return uv.reshape(-1, 2)


def load_calibration(path: str | Path, rectified: bool = False) -> Lens:
    """The :class:`Lens` of a ROS camera_calibration YAML file (``image_width``,
    ``image_height``, ``camera_matrix``, ``distortion_model``, ``distortion_coefficients``,
    ``projection_matrix``); LensError naming the file and the field."""
    from .files import read_yaml_mapping

    p = Path(path)
    d = read_yaml_mapping(p, "camera calibration file", LensError)

    def matrix(key: str, shape, required: bool = True):
        v = d.get(key)
        if v is None and not required:
            return None
        data = v.get("data") if isinstance(v, dict) else None
        try:
            return np.asarray(data, float).reshape(shape)
        except (TypeError, ValueError):
            raise LensError(
                f"{p}: {key}: expected {{rows, cols, data}} with {int(np.prod(shape))} numbers"
            ) from None

    try:
        w, h = int(d["image_width"]), int(d["image_height"])
    except (KeyError, TypeError, ValueError):
        raise LensError(f"{p}: image_width and image_height are required integers") from None
    K = matrix("camera_matrix", (3, 3))
    model = str(d.get("distortion_model") or "")
    if model == "none":
        model = ""
    coeffs = d.get("distortion_coefficients")
    D = matrix("distortion_coefficients", (-1,), required=False) if coeffs else np.zeros(0)
    P = matrix("projection_matrix", (3, 4), required=False)
    if P is None:
        P = np.c_[K, np.zeros(3)]
    try:
        return Lens(w, h, K, model, np.asarray(D, float), P, rectified)
    except LensError as e:
        raise LensError(f"{p}: {e}") from None


def scenario_lens(cam) -> Lens | None:
    """The lens of a scenario camera with a ``calibration_file`` (None: its ``fov_deg``
    pinhole, rendered as it is)."""
    return load_calibration(cam.calibration_file, cam.rectified) if cam.calibration_file else None
