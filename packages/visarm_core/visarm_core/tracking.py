"""Marker tracking: ArUco detection with sub-pixel corners and planar pose.

Each marker's pose in the camera frame comes from its 4 corners with
``cv2.solvePnPGeneric(..., SOLVEPNP_IPPE_SQUARE)``, which returns both
solutions of the planar ambiguity. The flip is resolved by the ratio of
their reprojection errors and, when that is not decisive, by consistency
with the marker's previous pose; a pose that stays ambiguous is reported
as such (``Detection.ambiguous``), never silently emitted as certain.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from .markers import corners_local, dictionary
from .params import param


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
    """Angle [rad] of the rotation between two rotation matrices (trace(Ra^T Rb) is the sum of
    their elementwise product; scalar math: this runs twice per marker and image)."""
    c = (float(np.multiply(Ra, Rb).sum()) - 1) / 2
    return math.acos(min(max(c, -1.0), 1.0))


_SP_UNIT = np.linspace(-1.0, 1.0, 13)  # a profile's samples across an edge, in units of h
_MID_UNIT = (_SP_UNIT[:-1] + _SP_UNIT[1:]) / 2  # where its differences sit
#: [px] the shortest side an edge fit takes on. A plate seen at 65-72 deg has sides of 4-8 px
#: across: its fitted corners were 0.24-0.28 px off (median) where the detector's own sub-pixel
#: ones, used below 8 px before, were 0.6-1.3 px off (EGL renders, 2 px pixel noise), and such
#: plates are often the only ones on the links near the base
MIN_SIDE_PX = 4.0
#: [px] how far across its edges the fit may move a corner from the detector's (further: a
#: fit to some other edge, refused); along a corner's bisector that allows 1 / sin of its angle
#: as much, at most 1 / MIN_SIN_CORNER
CORNER_MOVE_PX = 3.0
MIN_SIN_CORNER = 0.25
_NEXT, _PREV, _OPP = [1, 2, 3, 0], [3, 0, 1, 2], [2, 3, 0, 1]  # around a quad


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The z-component of the cross product of 2-vectors held as complex numbers."""
    return (a.conj() * b).imag


def principal_direction(s2: np.ndarray) -> np.ndarray:
    """Unit directions (complex) of the weighted total-least-squares lines whose centred
    points ``z`` give ``s2 = sum(w z^2)`` (= Sxx - Syy + 2i Sxy: twice the principal axis's
    angle, so its square root is the axis up to sign, the sign arbitrary). No direction (an
    isotropic scatter): ``1j``."""
    r = np.abs(s2)
    return np.where(r > 1e-12, np.sqrt(s2 / np.maximum(r, 1e-300)), 1j)


def refine_corners_by_edges(
    gray: np.ndarray, quads: np.ndarray, passes: int = 2
) -> tuple[np.ndarray, np.ndarray]:
    """Corners [px] from straight-line fits to the 4 outer edges of each marker's black square.

    ``quads``: M x 4 x 2 detector corners (any order around the square).
    Each edge is sampled at about one point per pixel of the longest edge (its
    middle 76 %); at each point a profile across the edge (bilinear, 13
    samples, at most 0.6 of a cell and 3 px on either side, so it stays in the
    black border and the white quiet zone) locates the dark-to-light step at
    the centroid of its gradient. A weighted total-least-squares line is fitted
    to each edge's points (points beyond 3 MADs dropped: a partly occluded
    edge) and the corners are the intersections of adjacent lines. A second
    pass re-centres the profiles on the first pass's lines, which removes the
    pull of the noise floor toward the window centre. The whole edge is used,
    not a few pixels around the corner: on our 20 px renders the corner error
    fell 0.35 -> 0.03 px RMS (EGL) and 0.67 -> 0.36 px (TinyRenderer), pixel
    noise sigma 2 included. All markers are fitted in one vectorised pass.
    Returns ``(corners M x 4 x 2, ok M)``; where ``ok`` is False (sides under
    MIN_SIDE_PX, degenerate lines, or a fit that moved a corner more than CORNER_MOVE_PX
    across its edges) the detector's corners are returned unchanged. The points are complex
    numbers ``x + iy``
    (half the numpy calls of x and y apart, and each call's overhead is most of this
    function's cost on a handful of markers).
    """
    g = gray if gray.dtype == np.float32 else gray.astype(np.float32)
    q0 = np.asarray(quads, float).reshape(-1, 4, 2)
    M = len(q0)
    ok = np.ones(M, bool)
    if M == 0:
        return q0.copy(), ok
    z0 = q0[..., 0] + 1j * q0[..., 1]  # M x 4
    pts, Np, rows = z0, len(_SP_UNIT), np.arange(4 * M)
    for _ in range(passes):
        a = pts
        d = a[:, _NEXT] - a  # M x 4: the edges
        length = np.abs(d)
        ok &= (length >= MIN_SIDE_PX).all(1)
        length = np.maximum(length, 1e-9)
        nrm = -1j * d / length  # the edge's normal, (dy, -dx) / |d|, turned outward:
        nrm = np.where((nrm.conj() * (a + d / 2 - a.mean(1, keepdims=True))).real >= 0, nrm, -nrm)
        # 0.6 of a cell (6 cells a side) across the edge: the square's extent along the edge's
        # normal (the opposite edge's middle from its line), not the edge's own length, which
        # on an oblique plate is several cells across it (the profile then reached the link
        # and the data cells, and blurred, their steps pulled the edge's)
        across = np.abs(_cross(d / length, (a + d / 2)[:, _OPP] - a))
        h = np.minimum(np.maximum(0.1 * across, 1.0), 3.0)
        S = int(min(max(length.max(), 8), 64))
        sa = 0.12 + (0.76 / (S - 1)) * np.arange(S)  # the middle 76 % of each edge
        base = a[..., None] + sa * d[..., None]  # M x 4 x S: the points along each edge
        hn = h * nrm
        zs = (base[..., None] + _SP_UNIT * hn[..., None, None]).reshape(-1, Np)
        prof = cv2.remap(
            g,
            zs.real.astype(np.float32),
            zs.imag.astype(np.float32),
            cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REPLICATE,
        ).reshape(M, 4, S, Np)
        grad = np.maximum(prof[..., 1:] - prof[..., :-1], 0)
        w = grad.sum(-1)  # M x 4 x S
        off = (grad @ _MID_UNIT) / np.maximum(w, 1e-9)  # [h] the step's centroid
        e = base + off * hn[..., None]  # M x 4 x S: the edge points
        keep = w > 0.05 * np.maximum(w.max(-1, keepdims=True), 1e-9)
        for _ in range(2):
            ww = w * keep
            m = (ww * e).sum(-1) / np.maximum(ww.sum(-1), 1e-9)  # M x 4: weighted centroids
            zc = e - m[..., None]
            u = principal_direction((ww * zc * zc).sum(-1))  # M x 4: the lines' directions
            res = np.abs(_cross(u[..., None], zc))
            cnt = np.maximum(keep.sum(-1), 1)
            srt = np.sort(np.where(keep, res, np.inf), axis=-1).reshape(-1, S)
            mad = srt[rows, ((cnt - 1) // 2).ravel()].reshape(M, 4) + 1e-3  # (lower) median
            keep &= res <= 3.0 * 1.4826 * mad[..., None] + 0.05
        ok &= (keep.sum(-1) >= 4).all(1)
        # corner k: lines k-1 and k meet
        mp, up = m[:, _PREV], u[:, _PREV]
        det = _cross(up, u)
        big = np.abs(det) > 1e-3
        ok &= big.all(1)
        out = mp + (_cross(m - mp, u) / np.where(big, det, 1.0)) * up
        # the fit may move a corner 3 px across its edges; along the bisector of a corner of
        # angle theta that is 3 / sin(theta) (an oblique plate's acute and obtuse corners,
        # where the detector's own corner is least sure: one 4.6 px off at 25 deg was refused
        # and came out as the detector's, a one-frame jump of the estimate)
        tol = CORNER_MOVE_PX / np.maximum(np.abs(det), MIN_SIN_CORNER)
        ok &= (np.abs(out - pts) <= tol).all(1) & np.isfinite(out).all(1)
        pts = np.where(ok[:, None], out, z0)
    return np.stack([pts.real, pts.imag], -1), ok


def predicted_box(
    predicted: dict[int, np.ndarray],
    sizes: dict[int, float],
    K: np.ndarray,
    shape: tuple[int, int],
    margin_px: float,
    lens=None,
    seen: np.ndarray | None = None,
    max_fraction: float = 0.6,
) -> tuple[int, int, int, int] | None:
    """The pixel box ``(x0, y0, x1, y1)`` (end exclusive) holding the corners of every
    ``predicted`` plate (``{id: T_cam_marker}`` [m]; ids not in ``sizes`` ignored) and the
    quads ``seen`` in the last image (M x 4 x 2 [px]), grown by ``margin_px`` plus the largest
    side [px] and clipped to the image (``shape``: rows, columns). Through ``lens`` (its
    ``project``) when given, else the pinhole ``K``; of the predicted plates only those that
    face the camera. None where a box does not pay or cannot be trusted: no plate, a plate
    within 5 cm of the camera plane or behind it, or a box over ``max_fraction`` of the image."""
    ids = [i for i in predicted if i in sizes]
    if not ids:
        return None
    T = np.stack([predicted[i] for i in ids])  # N x 4 x 4
    # every plate's corners at once: the unit plate's, scaled to each plate's side
    c = corners_local(1.0)[None] * np.array([sizes[i] for i in ids])[:, None, None]
    p = np.einsum("nij,ncj->nci", T[:, :3, :3], c) + T[:, None, :3, 3]  # N x 4 x 3
    if not np.all(p[..., 2] > 0.05):
        return None
    # a plate turned away from the camera cannot be seen: only those facing it count
    facing = np.einsum("ni,ni->n", T[:, :3, 2], T[:, :3, 3]) < 0
    p = p[facing]
    if not len(p):
        uv = np.zeros((0, 4, 2))
    elif lens is not None:
        uv = lens.project(p.reshape(-1, 3)).reshape(-1, 4, 2)
    else:
        uv = (p[..., :2] / p[..., 2:3]) * np.diag(K)[:2] + np.asarray(K)[:2, 2]
    if seen is not None and len(seen):
        uv = np.concatenate([uv, np.asarray(seen, float).reshape(-1, 4, 2)])
    if not len(uv) or not np.all(np.isfinite(uv)):
        return None
    side = np.linalg.norm(uv - np.roll(uv, 1, axis=1), axis=2).max()
    grow = margin_px + side
    (x0, y0), (x1, y1) = uv.reshape(-1, 2).min(0) - grow, uv.reshape(-1, 2).max(0) + grow
    h, w = shape
    x0, y0 = int(max(np.floor(x0), 0)), int(max(np.floor(y0), 0))
    x1, y1 = int(min(np.ceil(x1), w)), int(min(np.ceil(y1), h))
    if x1 - x0 < 8 or y1 - y0 < 8 or (x1 - x0) * (y1 - y0) > max_fraction * w * h:
        return None
    return x0, y0, x1, y1


def choose_flip(
    T1,
    e1,
    T2,
    e2,
    previous: np.ndarray | None,
    ratio_min: float = 25.0,
    max_jump_rad: float = 0.35,
    ratio_strong: float = 20.0,
) -> tuple[np.ndarray, float, float, bool]:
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
        a1, a2 = (
            rotation_angle(previous[:3, :3], T1[:3, :3]),
            rotation_angle(previous[:3, :3], T2[:3, :3]),
        )
        if a2 < a1 and a2 <= max_jump_rad and ratio < ratio_strong:
            return T2, e2, ratio, False
        if a1 <= max_jump_rad:
            return T1, e1, ratio, False
    if ratio >= ratio_min:
        return T1, e1, ratio, False
    return T1, e1, ratio, True


@dataclass(frozen=True)
class TrackerParams:
    """The marker_tracker parameters that shape detection (node, replay and the benchmark
    build their trackers from the same definition)."""

    corner_refinement: str = param(
        "edges",
        "edges: line fits to the square's edges; subpix: OpenCV's corners only",
        choices=("edges", "subpix"),
    )
    corner_offset_px: float = param(
        0.0, "outward corner correction (0.2 suits subpix)", "px", low=-2.0, high=2.0
    )
    roi: bool = param(
        True,
        "detect only in the box the predicted plates span (the whole image without a "
        "prediction, or when a plate is missed or touches the box's edge)",
    )
    roi_margin_px: float = param(
        16.0,
        "the box's margin beyond the predicted plates, besides their largest side",
        "px",
        low=0.0,
    )


def _detector_params() -> cv2.aruco.DetectorParameters:
    """The tracker's ArUco detector parameters: sub-pixel corners (OpenCV's
    ``DetectorParameters`` has no copy, so each detector gets its own from here)."""
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    params.cornerRefinementWinSize = 5
    params.relativeCornerRefinmentWinSize = 0.5
    params.cornerRefinementMaxIterations = 50
    params.cornerRefinementMinAccuracy = 0.01
    return params


class MarkerTracker:
    """Detect the configured markers in an image and estimate their poses.

    Args:
        dict_name: OpenCV ArUco dictionary name.
        sizes: ``{marker_id: black-square side [m]}`` of the markers to track
            (other ids are ignored).
        K: 3x3 intrinsics [px]; dist: distortion coefficients (None = none).
        lens: a :class:`visarm_core.lens.Lens` instead of ``K`` and ``dist``: the corners come
            out undistorted, in its ideal pinhole camera (``self.K``), the poses from them.
        corner_refinement: ``edges`` (default: OpenCV's sub-pixel corners, then
            :func:`refine_corners_by_edges`) or ``subpix`` (OpenCV's only).
        corner_offset_px: edge-bias correction after the refinement: every corner
            is moved this far [px] outward along both of its edges (OpenCV's
            sub-pixel L-corner is biased inward by about 0.2 px on our renders;
            the edge fit is not, so use 0 with ``edges``).
        roi, roi_margin_px: with a prediction, detect in :func:`predicted_box` only (the
            detector's perimeter limits scaled to the box, so that it finds what it finds in
            the whole image; the box holds the last image's markers too); the whole image when
            the box shows fewer than 2 markers or one within ``ROI_GUARD_PX`` of its edge
            inside the image, and every ``ROI_WHOLE_EVERY``-th image with a box.
    """

    ROI_GUARD_PX = 8.0  # [px] a quad this near the box's inner edge may be cut: the whole image
    ROI_WHOLE_EVERY = 30  # every this many images the whole one (a plate the box left out)

    REFINEMENTS = ("edges", "subpix")

    def __init__(
        self,
        dict_name: str,
        sizes: dict[int, float],
        K: np.ndarray,
        dist=None,
        corner_offset_px: float = 0.0,
        corner_refinement: str = "edges",
        lens=None,
        roi: bool = True,
        roi_margin_px: float = 16.0,
    ):
        if corner_refinement not in self.REFINEMENTS:
            raise ValueError(
                f"corner_refinement must be one of {', '.join(self.REFINEMENTS)}, "
                f"got '{corner_refinement}'"
            )
        self.edges = corner_refinement == "edges"
        params = _detector_params()
        self.detector = cv2.aruco.ArucoDetector(dictionary(dict_name), params)
        # a box's own detector: the perimeter limits are relative to the image's larger side,
        # so each box scales them (the whole image's detector keeps its own)
        self.box_params = _detector_params()
        self.box_detector = cv2.aruco.ArucoDetector(dictionary(dict_name), self.box_params)
        self.perimeter = (params.minMarkerPerimeterRate, params.maxMarkerPerimeterRate)
        self.roi, self.roi_margin = bool(roi), float(roi_margin_px)
        self.last_quads = np.zeros((0, 4, 2))  # [px] the last image's markers, raw
        self.full_frames = self.roi_frames = 0  # images detected whole / in a box
        self._boxed = 0  # images in a box since the last whole one
        self.sizes = dict(sizes)
        self.lens = lens if lens is not None and (lens.distorted or lens.rectified) else None
        self.K = np.asarray(K if lens is None else lens.ideal_K, float)
        self.dist = np.zeros(5) if dist is None or lens is not None else np.asarray(dist, float)
        self.previous: dict[int, np.ndarray] = {}
        self.corner_offset = float(corner_offset_px)

    def _found(self, gray: np.ndarray, box) -> dict[int, np.ndarray] | None:
        """``{id: 4 x 2 corners [px]}`` of the configured markers in ``gray`` (refined), or in
        the ``box`` of it: None when the box's result cannot stand for the whole image's (fewer
        than 2 markers, a quad at the box's inner edge)."""
        x0, y0 = (0, 0) if box is None else box[:2]
        sub = gray if box is None else gray[box[1] : box[3], box[0] : box[2]]
        detector = self.detector
        if box is not None:
            scale = max(gray.shape) / max(sub.shape)
            self.box_params.minMarkerPerimeterRate = self.perimeter[0] * scale
            self.box_params.maxMarkerPerimeterRate = self.perimeter[1] * scale
            self.box_detector.setDetectorParameters(self.box_params)
            detector = self.box_detector
        corners, ids, _ = detector.detectMarkers(sub)
        found: dict[int, np.ndarray] = {}
        for c, i in zip(corners, () if ids is None else ids.ravel()):
            if int(i) in self.sizes and int(i) not in found:
                found[int(i)] = c.reshape(4, 2).astype(np.float64)
        if box is not None:
            if len(found) < 2:  # a prediction that missed the arm must not hide it for good
                return None
            h, w = gray.shape
            g = self.ROI_GUARD_PX
            for q in found.values():
                (a, b), (c, d) = q.min(0), q.max(0)
                if (
                    (x0 > 0 and a < g)
                    or (y0 > 0 and b < g)
                    or (box[2] < w and c > sub.shape[1] - 1 - g)
                    or (box[3] < h and d > sub.shape[0] - 1 - g)
                ):
                    return None
        if self.edges and found:
            fitted, _ = refine_corners_by_edges(sub, np.array(list(found.values())))
            found = dict(zip(found, fitted))
        if box is not None:
            found = {i: q + (x0, y0) for i, q in found.items()}
        return found

    def detect(
        self, image: np.ndarray, predicted: dict[int, np.ndarray] | None = None
    ) -> dict[int, Detection]:
        """Detections of the configured markers in an RGB or grey image.

        ``predicted``: ``{id: T_cam_marker}`` expected from the kinematic model at
        the current estimate; used like the previous pose to resolve flips.
        """
        if predicted:
            self.previous = {**self.previous, **predicted}
        gray = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY) if image.ndim == 3 else image
        box = None
        if self.roi and predicted and self._boxed < self.ROI_WHOLE_EVERY - 1:
            lens = self.lens if self.lens is not None and self.lens.distorted else None
            box = predicted_box(
                predicted, self.sizes, self.K, gray.shape, self.roi_margin, lens, self.last_quads
            )
        found = self._found(gray, box) if box is not None else None
        if found is None:
            found = self._found(gray, None)
            self.full_frames, self._boxed = self.full_frames + 1, 0
        else:
            self.roi_frames, self._boxed = self.roi_frames + 1, self._boxed + 1
        self.last_quads = np.array(list(found.values())).reshape(-1, 4, 2)
        out: dict[int, Detection] = {}
        if not found:
            self.previous = {}
            return out
        for i, img_pts in found.items():
            if self.corner_offset:
                # detector edge bias: move each corner outward along both adjacent edges
                for k in range(4):
                    e1 = img_pts[k] - img_pts[(k + 1) % 4]
                    e2 = img_pts[k] - img_pts[(k - 1) % 4]
                    img_pts[k] = img_pts[k] + self.corner_offset * (
                        e1 / np.linalg.norm(e1) + e2 / np.linalg.norm(e2)
                    )
            if self.lens is not None:  # the lens's pixels -> its ideal pinhole camera's
                img_pts = self.lens.undistort(img_pts)
            n, rvecs, tvecs, errs = cv2.solvePnPGeneric(
                corners_local(self.sizes[i]),
                img_pts,
                self.K,
                self.dist,
                flags=cv2.SOLVEPNP_IPPE_SQUARE,
            )
            errs = np.asarray(errs).ravel()
            alt = None
            if n == 1:
                T, e, ratio, amb = _T(rvecs[0], tvecs[0]), float(errs[0]), np.inf, False
            else:
                Ta, Tb = _T(rvecs[0], tvecs[0]), _T(rvecs[1], tvecs[1])
                T, e, ratio, amb = choose_flip(
                    Ta, float(errs[0]), Tb, float(errs[1]), self.previous.get(i)
                )
                alt = Tb if T is Ta else Ta
            out[i] = Detection(i, img_pts, T, e, ratio, amb, alt)
        self.previous = {i: d.T_cam_marker for i, d in out.items() if not d.ambiguous}
        return out


class CameraTracker:
    """One camera's :class:`MarkerTracker`, rebuilt when the camera's intrinsics change (a
    CameraInfo comes with every image).

    Args:
        dict_name, sizes, kw: as :class:`MarkerTracker`.
    """

    def __init__(self, dict_name: str, sizes: dict[int, float], **kw):
        self.dict_name, self.sizes, self.kw = dict_name, dict(sizes), kw
        self.K: np.ndarray | None = None
        self.lens = None
        self.tracker: MarkerTracker | None = None

    def for_lens(self, lens) -> MarkerTracker:
        """The tracker for a camera's :class:`visarm_core.lens.Lens` (rebuilt when it
        changes)."""
        if self.tracker is not None and _same_lens(lens, self.lens):
            return self.tracker
        self.tracker = MarkerTracker(self.dict_name, self.sizes, None, lens=lens, **self.kw)
        self.lens, self.K = lens, self.tracker.K
        return self.tracker


def _same_lens(a, b) -> bool:
    """Whether two lenses are the same camera."""
    if a is b:
        return True
    if b is None:
        return False
    return (
        a.model == b.model
        and a.rectified == b.rectified
        and a.D.shape == b.D.shape
        and np.allclose(a.D, b.D)
        and np.allclose(a.K, b.K)
        and np.allclose(a.P, b.P)
    )


def skeleton_px(model, q: np.ndarray, T_cam_base: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Pixel positions [px] of every link origin of ``model`` at ``q`` [rad], seen by a camera
    at ``T_cam_base`` with intrinsics ``K`` (N x 2; the estimated skeleton to draw)."""
    pts = np.array([model.frame_pose(q, link)[:3, 3] for link in model.spec.link_names])
    pc = pts @ T_cam_base[:3, :3].T + T_cam_base[:3, 3]
    return (pc @ np.asarray(K).T)[:, :2] / pc[:, 2:3]


def annotate(
    rgb: np.ndarray, det: dict, K: np.ndarray, sizes: dict, skeleton: np.ndarray | None = None
) -> np.ndarray:
    """A copy of ``rgb`` with each detection outlined (green; blue when its pose is ambiguous),
    its axes drawn, and the ``skeleton`` [px] polyline when given."""
    img = np.ascontiguousarray(rgb.copy())
    for d in det.values():
        colour = (255, 0, 0) if d.ambiguous else (0, 255, 0)
        cv2.polylines(img, [d.corners.astype(np.int32)], True, colour, 1)
        rvec = cv2.Rodrigues(d.T_cam_marker[:3, :3])[0]
        t = d.T_cam_marker[:3, 3]
        cv2.drawFrameAxes(img, K, np.zeros(5), rvec, t, sizes[d.marker_id] * 0.75, 1)
    if skeleton is not None and np.all(np.isfinite(skeleton)):
        cv2.polylines(img, [skeleton.astype(np.int32)], False, (255, 200, 0), 2)
    return img


def tracking_status(
    seen: dict[str, int | None], dropped: int, tracked: int = 0
) -> tuple[str, str, dict]:
    """``(level ok|warn, message, values)`` of the tracker for the diagnostics: ``seen`` the
    markers each camera's last image showed (None: no image yet), ``dropped`` the images that
    could not be used, ``tracked`` those that were; warn while a camera shows fewer than 2
    markers or images were dropped."""
    values = {f"{c}_markers": "" if n is None else n for c, n in seen.items()}
    values["images_dropped"], values["images_tracked"] = dropped, tracked
    few = [c for c, n in seen.items() if n is not None and n < 2]
    if few:
        return "warn", f"{', '.join(few)}: fewer than 2 markers in view", values
    if dropped:
        return "warn", f"{dropped} image(s) dropped (see the log for the causes)", values
    if any(n is None for n in seen.values()):
        return "ok", "waiting for images", values
    return "ok", "tracking", values
