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
    """Angle [rad] of the rotation between two rotation matrices."""
    c = (np.trace(Ra.T @ Rb) - 1) / 2
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


def _smallest_eigenvector(sxx: np.ndarray, sxy: np.ndarray, syy: np.ndarray) -> np.ndarray:
    """Unit eigenvectors (... x 2) of the smallest eigenvalue of the symmetric 2 x 2 matrices
    ``[[sxx, sxy], [sxy, syy]]`` in closed form (``np.linalg.eigh`` costs more than the rest of
    an edge fit on a handful of markers); the sign is arbitrary, as eigh's. A multiple of the
    identity (no direction): ``(1, 0)``."""
    lam = (sxx + syy) / 2 - np.hypot((sxx - syy) / 2, sxy)
    v1 = np.stack([sxy, lam - sxx], -1)
    v2 = np.stack([lam - syy, sxy], -1)
    n1, n2 = np.hypot(v1[..., 0], v1[..., 1]), np.hypot(v2[..., 0], v2[..., 1])
    v, n = np.where((n1 >= n2)[..., None], v1, v2), np.maximum(n1, n2)
    return np.where((n > 1e-12)[..., None], v / np.maximum(n, 1e-300)[..., None], [1.0, 0.0])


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
    8 px, degenerate lines, or a fit that left the quad by > 3 px) the
    detector's corners are returned unchanged.
    """
    g = gray if gray.dtype == np.float32 else gray.astype(np.float32)
    q0 = np.asarray(quads, float).reshape(-1, 4, 2)
    M = len(q0)
    pts, ok = q0.copy(), np.ones(M, bool)
    if M == 0:
        return pts, ok
    sp_unit = np.linspace(-1.0, 1.0, 13)
    for _ in range(passes):
        a = pts
        d = np.roll(pts, -1, axis=1) - a  # M x 4 x 2
        length = np.linalg.norm(d, axis=2)
        ok &= np.all(length >= 8.0, axis=1)
        length = np.maximum(length, 1e-9)
        nrm = np.stack([d[..., 1], -d[..., 0]], -1) / length[..., None]
        outward = np.sum(nrm * (a + d / 2 - pts.mean(1, keepdims=True)), -1) >= 0
        nrm = np.where(outward[..., None], nrm, -nrm)
        h = np.clip(0.1 * length, 1.0, 3.0)  # 0.6 of a cell: the 4x4 square is 6 cells wide
        sa = np.linspace(0.12, 0.88, int(np.clip(length.max(), 8, 64)))
        sp = sp_unit * h[..., None]  # M x 4 x P
        S, Np = len(sa), len(sp_unit)
        # the profiles' sample points, x and y apart (M x 4 x S x P each)
        px, py = (
            (
                a[:, :, c, None, None]
                + sa[:, None] * d[:, :, c, None, None]
                + sp[:, :, None, :] * nrm[:, :, c, None, None]
            )
            .reshape(-1, Np)
            .astype(np.float32)
            for c in (0, 1)
        )
        prof = cv2.remap(g, px, py, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        prof = prof.reshape(M, 4, S, Np)
        grad = np.clip(np.diff(prof, axis=-1), 0, None)
        w = grad.sum(-1)  # M x 4 x S
        mid = (sp[..., :-1] + sp[..., 1:]) / 2
        off = (grad @ mid[..., None])[..., 0] / np.maximum(w, 1e-9)
        # the edge points, x and y apart (M x 4 x S each): small arrays, few numpy calls
        ex = a[:, :, 0, None] + sa * d[:, :, 0, None] + off * nrm[:, :, 0, None]
        ey = a[:, :, 1, None] + sa * d[:, :, 1, None] + off * nrm[:, :, 1, None]
        keep = w > 0.05 * np.maximum(w.max(-1, keepdims=True), 1e-9)
        for _ in range(2):
            ww = w * keep
            wsum = np.maximum(ww.sum(-1), 1e-9)
            mx, my = (ww * ex).sum(-1) / wsum, (ww * ey).sum(-1) / wsum
            X, Y = ex - mx[..., None], ey - my[..., None]
            n_line = _smallest_eigenvector(
                (ww * X * X).sum(-1), (ww * X * Y).sum(-1), (ww * Y * Y).sum(-1)
            )  # M x 4 x 2: the line's normal
            res = np.abs(X * n_line[..., 0, None] + Y * n_line[..., 1, None])
            cnt = np.maximum(keep.sum(-1), 1)
            srt = np.sort(np.where(keep, res, np.inf), axis=-1)
            mad = (
                np.take_along_axis(srt, ((cnt - 1) // 2)[..., None], -1)[..., 0] + 1e-3
            )  # (lower) median
            keep = keep & (res <= 3.0 * 1.4826 * mad[..., None] + 0.05)
        ok &= np.all(keep.sum(-1) >= 4, axis=1)
        c = n_line[..., 0] * mx + n_line[..., 1] * my
        # corner k: lines k-1 and k meet (Cramer's rule on the 2 x 2 system)
        (ax, ay), cp = np.moveaxis(np.roll(n_line, 1, axis=1), -1, 0), np.roll(c, 1, axis=1)
        bx, by = n_line[..., 0], n_line[..., 1]
        det = ax * by - ay * bx
        ok &= np.all(np.abs(det) > 1e-3, axis=1)
        det = np.where(np.abs(det) > 1e-3, det, 1.0)
        out = np.stack([(cp * by - ay * c) / det, (ax * c - cp * bx) / det], -1)
        ok &= np.all(np.linalg.norm(out - pts, axis=2) <= 3.0, axis=1) & np.all(
            np.isfinite(out), axis=(1, 2)
        )
        pts = np.where(ok[:, None, None], out, q0)
    return pts, ok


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
    """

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
    ):
        if corner_refinement not in self.REFINEMENTS:
            raise ValueError(
                f"corner_refinement must be one of {', '.join(self.REFINEMENTS)}, "
                f"got '{corner_refinement}'"
            )
        self.edges = corner_refinement == "edges"
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        params.cornerRefinementWinSize = 5
        params.relativeCornerRefinmentWinSize = 0.5
        params.cornerRefinementMaxIterations = 50
        params.cornerRefinementMinAccuracy = 0.01
        self.detector = cv2.aruco.ArucoDetector(dictionary(dict_name), params)
        self.sizes = dict(sizes)
        self.lens = lens if lens is not None and (lens.distorted or lens.rectified) else None
        self.K = np.asarray(K if lens is None else lens.ideal_K, float)
        self.dist = np.zeros(5) if dist is None or lens is not None else np.asarray(dist, float)
        self.previous: dict[int, np.ndarray] = {}
        self.corner_offset = float(corner_offset_px)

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
        corners, ids, _ = self.detector.detectMarkers(gray)
        out: dict[int, Detection] = {}
        if ids is None:
            self.previous = {}
            return out
        found = {}
        for c, i in zip(corners, ids.ravel()):
            if int(i) in self.sizes and int(i) not in found:
                found[int(i)] = c.reshape(4, 2).astype(np.float64)
        if self.edges and found:
            fitted, _ = refine_corners_by_edges(gray, np.array(list(found.values())))
            found = dict(zip(found, fitted))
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
