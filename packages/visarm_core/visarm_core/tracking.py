"""Marker tracking: ArUco detection with sub-pixel corners and planar pose.

Each marker's pose in the camera frame comes from its 4 corners with
``cv2.solvePnPGeneric(..., SOLVEPNP_IPPE_SQUARE)``, which returns both
solutions of the planar ambiguity. The flip is resolved by the ratio of
their reprojection errors and, when that is not decisive, by consistency
with the marker's previous pose; a pose that stays ambiguous is reported
as such (``Detection.ambiguous``), never silently emitted as certain.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .markers import corners_local, dictionary


@dataclass
class Detection:
    """One detected marker.

    Attributes:
        marker_id: ArUco id.
        corners: 4 x 2 refined corners [px] (top-left, top-right, bottom-right, bottom-left).
        T_cam_marker: 4x4 pose of the marker in the camera (optical) frame [m].
        reproj_px: RMS reprojection error of the chosen solution [px].
        ratio: reprojection error ratio (other / chosen) of the two IPPE solutions.
        ambiguous: True when neither the ratio nor the previous pose decided the flip.
        T_alt: the other IPPE solution (None when there was only one).
    """

    marker_id: int
    corners: np.ndarray
    T_cam_marker: np.ndarray
    reproj_px: float
    ratio: float
    ambiguous: bool
    T_alt: np.ndarray | None = None


def _T(rvec, tvec) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(rvec)[0]
    T[:3, 3] = np.asarray(tvec).ravel()
    return T


def rotation_angle(Ra: np.ndarray, Rb: np.ndarray) -> float:
    """Angle [rad] of the rotation between two rotation matrices."""
    c = (np.trace(Ra.T @ Rb) - 1) / 2
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


def choose_flip(T1, e1, T2, e2, previous: np.ndarray | None, ratio_min: float = 25.0,
                max_jump_rad: float = 0.35, ratio_strong: float = 20.0) -> tuple[np.ndarray, float, float, bool]:
    """Pick one of the two IPPE solutions.

    Rules, in order: (1) with a ``previous`` pose, the solution within
    ``max_jump_rad`` of it wins, unless the other one's reprojection error is
    ``ratio_strong`` times lower; (2) otherwise a reprojection-error ratio
    ``>= ratio_min`` decides (an 8 cm marker at 1.5 m tilted 8 deg, 0.3 px
    noise: the lower-error solution was the wrong flip in 31% of 500 trials,
    with ratios up to 13); (3) otherwise the lower-error
    solution, flagged ambiguous. Returns ``(T, err, ratio, ambiguous)``.
    """
    if e2 < e1:
        T1, e1, T2, e2 = T2, e2, T1, e1
    ratio = float(e2 / max(e1, 1e-9))
    if previous is not None:
        a1, a2 = rotation_angle(previous[:3, :3], T1[:3, :3]), rotation_angle(previous[:3, :3], T2[:3, :3])
        if a2 < a1 and a2 <= max_jump_rad and ratio < ratio_strong:
            return T2, e2, ratio, False
        if a1 <= max_jump_rad:
            return T1, e1, ratio, False
    if ratio >= ratio_min:
        return T1, e1, ratio, False
    return T1, e1, ratio, True


class MarkerTracker:
    """Detect the configured markers in an image and estimate their poses.

    Args:
        dict_name: OpenCV ArUco dictionary name.
        sizes: ``{marker_id: black-square side [m]}`` of the markers to track
            (other ids are ignored).
        K: 3x3 intrinsics [px]; dist: distortion coefficients (None = none).
        corner_offset_px: detector edge-bias correction: every corner is moved this
            far [px] outward along both of its edges (the sub-pixel refinement
            of an L-corner next to the data cells is biased inward; measured
            about 0.2 px on our renders).
    """

    def __init__(self, dict_name: str, sizes: dict[int, float], K: np.ndarray, dist=None,
                 corner_offset_px: float = 0.0):
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        params.cornerRefinementWinSize = 5
        params.relativeCornerRefinmentWinSize = 0.5
        params.cornerRefinementMaxIterations = 50
        params.cornerRefinementMinAccuracy = 0.01
        self.detector = cv2.aruco.ArucoDetector(dictionary(dict_name), params)
        self.sizes = dict(sizes)
        self.K = np.asarray(K, float)
        self.dist = np.zeros(5) if dist is None else np.asarray(dist, float)
        self.previous: dict[int, np.ndarray] = {}
        self.corner_offset = float(corner_offset_px)

    def detect(self, image: np.ndarray, predicted: dict[int, np.ndarray] | None = None) -> dict[int, Detection]:
        """Detections of the configured markers in an RGB or grey image.

        ``predicted``: ``{id: T_cam_marker}`` expected from the kinematic model at
        the current estimate; used like the previous pose to resolve flips.
        """
        if predicted:
            self.previous = {**self.previous, **predicted}
        gray = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY) if image.ndim == 3 else image
        corners, ids, _ = self.detector.detectMarkers(gray)
        out: dict[int, Detection] = {}
        if ids is None:
            self.previous = {}
            return out
        for c, i in zip(corners, ids.ravel()):
            i = int(i)
            if i not in self.sizes or i in out:
                continue
            img_pts = c.reshape(4, 2).astype(np.float64)
            if self.corner_offset:
                # detector edge bias: move each corner outward along both adjacent edges
                for k in range(4):
                    e1 = img_pts[k] - img_pts[(k + 1) % 4]
                    e2 = img_pts[k] - img_pts[(k - 1) % 4]
                    img_pts[k] = img_pts[k] + self.corner_offset * (e1 / np.linalg.norm(e1) + e2 / np.linalg.norm(e2))
            n, rvecs, tvecs, errs = cv2.solvePnPGeneric(corners_local(self.sizes[i]), img_pts, self.K, self.dist,
                                                        flags=cv2.SOLVEPNP_IPPE_SQUARE)
            errs = np.asarray(errs).ravel()
            alt = None
            if n == 1:
                T, e, ratio, amb = _T(rvecs[0], tvecs[0]), float(errs[0]), np.inf, False
            else:
                Ta, Tb = _T(rvecs[0], tvecs[0]), _T(rvecs[1], tvecs[1])
                T, e, ratio, amb = choose_flip(Ta, float(errs[0]), Tb, float(errs[1]), self.previous.get(i))
                alt = Tb if T is Ta else Ta
            out[i] = Detection(i, img_pts, T, e, ratio, amb, alt)
        self.previous = {i: d.T_cam_marker for i, d in out.items() if not d.ambiguous}
        return out
