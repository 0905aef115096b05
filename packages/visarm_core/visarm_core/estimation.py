"""Joint-state estimation from camera observations of markers (no encoders).

Three estimators behind one interface (:class:`Estimator`), chosen by name
with :func:`make_estimator`:

* ``full`` — published baseline: one bounded COBYLA problem over all joints,
  cost ``sum_i ||cM_i - cT_0 0T_i(q)||_F^2`` on the marker poses (3x4 part).
* ``chained`` — published baseline: joint subsets solved in kinematic order,
  each from the first marker that depends on them, earlier joints fixed.
* ``reprojection`` — ours: robust (Huber) least squares of the reprojection
  error of every marker corner of every camera over ``q``, analytic Jacobians
  from Pinocchio, joint limits as bounds, warm start, a few Gauss-Newton
  iterations per frame. Also returns a per-joint uncertainty and flags joints
  the current view cannot observe.

Units: q [rad], lengths [m], pixels [px].
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from .camera import FrameTiming
from .markers import corners_local
from .model import RobotModel
from .scenario import MarkerConfig
from .transforms import make_T


@dataclass
class Observation:
    """What one camera saw in one frame.

    Attributes:
        camera: camera name.
        K: 3x3 intrinsics [px].
        T_cam_base: 4x4 camera <- robot base extrinsic [m].
        corners: ``{marker_id: 4 x 2 corners [px]}``.
        poses: ``{marker_id: 4x4 T_cam_marker}`` (unambiguous PnP poses).
        ambiguous: ``{marker_id: (T_a, T_b)}`` both planar-PnP solutions of markers
            whose flip the tracker could not resolve; the pose-based estimators
            pick the one closer to the kinematic prediction at the warm start.
        timing: when each image row saw the world (a rolling shutter, an exposure); the
            filtered estimator places each corner at its row's time (None: all at the stamp).
        corner_std: ``{marker_id: 4}`` each corner's noise relative to the others' (a lens's
            undistortion stretches some more than others; absent: 1).
        size: the image's ``(width, height)`` [px], None when not known.
    """

    camera: str
    K: np.ndarray
    T_cam_base: np.ndarray
    corners: dict[int, np.ndarray] = field(default_factory=dict)
    poses: dict[int, np.ndarray] = field(default_factory=dict)
    ambiguous: dict[int, tuple] = field(default_factory=dict)
    timing: FrameTiming | None = None
    corner_std: dict[int, np.ndarray] = field(default_factory=dict)
    size: tuple[int, int] | None = None


@dataclass
class Estimate:
    """Result of one estimation.

    Attributes:
        q: joint angles [rad].
        std: per-joint 1-sigma uncertainty [rad] (``inf`` where not observable).
        observable: per-joint flag (``False``: the joint's 1-sigma from this view exceeds the
            estimator's ``max_std``); what the estimator cannot tell of such joints keeps its
            previous value (:func:`hold_blind`).
        residual_px: RMS corner reprojection error at ``q`` [px].
        markers: number of markers used.
    """

    q: np.ndarray
    std: np.ndarray
    observable: np.ndarray
    residual_px: float
    markers: int
    qd: np.ndarray | None = None  # [rad/s], when the estimator tracks velocity
    base: np.ndarray | None = (
        None  # base displacement (v [m], w [rad]) from its calibrated pose, when estimated
    )
    base_std: np.ndarray | None = None  # its 1-sigma (v [m], w [rad]); inf where not estimated


class MarkerModel:
    """The robot's kinematics plus its markers: predicted marker poses and corners.

    Args:
        model: Pinocchio robot model.
        markers: scenario marker list (``id``, ``link``, ``size_m``, ``xyz``, ``rpy``).
    """

    def __init__(self, model: RobotModel, markers: list[MarkerConfig]):
        self.model = model
        self.n = model.n
        self.ids = [m.id for m in markers]
        self.link = {m.id: m.link for m in markers}
        self.T_link_marker = {m.id: make_T(m.xyz, m.rpy) for m in markers}
        self.corners_marker = {m.id: corners_local(m.size_m) for m in markers}
        self.size = {m.id: m.size_m for m in markers}
        self._fid = {m.id: (model.frame_id(m.link) if m.link != "base" else None) for m in markers}
        self._stacked = None  # marker_pose_array's frames and rows for the last ids
        # joints that move each marker (a link depends on the joints up to its parent joint)
        self.depends = {}
        for m in markers:
            fid = self._fid[m.id]
            jid = model.model.frames[fid].parentJoint if fid is not None else 0
            self.depends[m.id] = jid  # joint index 1..n (0 = base)
        # per joint index: which actuated joints move a link on it (its supports; none: base)
        sup = model.model.supports
        self._moved_by = [
            np.array([jid > 0 and k + 1 in sup[jid] for k in range(self.n)], float)
            for jid in range(model.model.njoints)
        ]

    def _update(self, q, jacobians: bool) -> None:
        if jacobians:
            pin.computeJointJacobians(self.model.model, self.model.data, q)
        else:
            pin.forwardKinematics(self.model.model, self.model.data, q)
        pin.updateFramePlacements(self.model.model, self.model.data)

    def link_pose(self, mid: int) -> np.ndarray:
        fid = self._fid[mid]
        return np.eye(4) if fid is None else self.model.data.oMf[fid].homogeneous

    def marker_poses(self, q: np.ndarray, ids=None) -> dict[int, np.ndarray]:
        """``{id: T_base_marker}`` at ``q`` [rad] (``ids``: default every marker)."""
        ids = self.ids if ids is None else list(ids)
        return dict(zip(ids, self.marker_pose_array(q, ids)))

    def marker_pose_array(self, q: np.ndarray, ids=None) -> np.ndarray:
        """``T_base_marker`` of ``ids`` (default every marker) at ``q`` [rad], k x 4 x 4 [m]:
        each link's pose read once and one stacked product (the tracker predicts every plate
        at every image)."""
        self._update(np.asarray(q, float), False)
        ids = self.ids if ids is None else list(ids)
        key = tuple(ids)
        if self._stacked is None or self._stacked[0] != key:
            frames = sorted({f for f in (self._fid[i] for i in ids) if f is not None})
            row = {f: k + 1 for k, f in enumerate(frames)}  # 0: the base (identity)
            index = np.array([row.get(self._fid[i], 0) for i in ids], int)
            self._stacked = (key, frames, index)
        _, frames, index = self._stacked
        oMf = self.model.data.oMf
        H = np.array([np.eye(4)] + [oMf[f].homogeneous for f in frames])
        # the placements as they are now (the bundle adjustment refines them in place)
        tlm = np.array([self.T_link_marker[i] for i in ids]).reshape(-1, 4, 4)
        return H[index] @ tlm

    def corners_and_jacobian(self, q: np.ndarray, ids) -> tuple[np.ndarray, np.ndarray]:
        """Corner points in the base frame (4k x 3) and d(points)/dq (4k x 3 x n)."""
        self._update(np.asarray(q, float), True)
        ids = list(ids)
        n, k = self.n, len(ids)
        if not k:
            return np.zeros((0, 3)), np.zeros((0, 3, n))
        # every plate at once (a loop over plates cost more than the rest of a Gauss-Newton step)
        T = np.array([self.link_pose(i) for i in ids]) @ np.array(
            [self.T_link_marker[i] for i in ids]
        )
        c = np.array([self.corners_marker[i] for i in ids])  # k x 4 x 3, in the plate's frame
        P = np.einsum("kij,kcj->kci", T[:, :3, :3], c) + T[:, None, :3, 3]
        J = np.zeros((k, 4, 3, n))
        rows: dict[int, list[int]] = {}  # per link frame, the plates on it
        for r, i in enumerate(ids):
            if self._fid[i] is not None:
                rows.setdefault(self._fid[i], []).append(r)
        data = self.model.data
        for fid, rs in rows.items():
            Jl = pin.getFrameJacobian(self.model.model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            d = P[rs] - data.oMf[fid].translation  # r x 4 x 3
            # dp/dq = Jv + w x d, the cross product written out (np.cross costs more)
            w, dx, dy, dz = Jl[3:], d[..., 0:1], d[..., 1:2], d[..., 2:3]
            J[rs, :, 0] = Jl[0] + w[1] * dz - w[2] * dy
            J[rs, :, 1] = Jl[1] + w[2] * dx - w[0] * dz
            J[rs, :, 2] = Jl[2] + w[0] * dy - w[1] * dx
        return P.reshape(-1, 3), J.reshape(-1, 3, n)

    def length_jacobian(self, ids) -> np.ndarray:
        """d(corner points)/d(origin lengths) (4k x 3 x n, :meth:`RobotModel.set_correction`'s
        lengths) at the pose of the last :meth:`corners_and_jacobian` call: lengthening joint
        ``j``'s origin moves every link after it along the origin's direction. (The zero
        offsets' Jacobian is that call's: an offset turns a joint as its angle does.)"""
        rm = self.model
        m, d = rm.model, rm.data
        # each origin's direction in the base frame (its parent joint's rotation), once
        cols = np.stack(
            [d.oMi[m.parents[k + 1]].rotation @ rm.directions[k] for k in range(self.n)], 1
        )
        out = np.zeros((4 * len(ids), 3, self.n))
        for r, i in enumerate(ids):
            out[4 * r : 4 * r + 4] = cols * self._moved_by[self.depends[i]]
        return out


def project(
    K: np.ndarray, T_cam_base: np.ndarray, p_base: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Pixels (N x 2) of base-frame points and d(uv)/d(p_base) (N x 2 x 3)."""
    R, t = T_cam_base[:3, :3], T_cam_base[:3, 3]
    pc = p_base @ R.T + t
    x, y, z = pc[:, 0], pc[:, 1], pc[:, 2]
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    uv = np.stack([fx * x / z + cx, fy * y / z + cy], 1)
    D = np.zeros((len(pc), 2, 3))
    D[:, 0, 0], D[:, 0, 2] = fx / z, -fx * x / z**2
    D[:, 1, 1], D[:, 1, 2] = fy / z, -fy * y / z**2
    return uv, D @ R


def camera_pose_jacobian(K: np.ndarray, T_cam_base: np.ndarray, p_base: np.ndarray):
    """Pixels of base-frame points, d(uv)/d(p_base) (N x 2 x 3), and d(uv)/d(xi) (2N x 6) for a
    left perturbation of the camera pose ``T <- exp(xi) T``, ``xi = (v, w)``: ``d(pc) = v + w x
    pc``."""
    uv, D = project(K, T_cam_base, p_base)
    pc = p_base @ T_cam_base[:3, :3].T + T_cam_base[:3, 3]
    Dc = D @ T_cam_base[:3, :3].T  # d(uv)/d(pc)
    x, y, z = pc[:, 0], pc[:, 1], pc[:, 2]
    o = np.zeros_like(x)
    minus_skew = np.stack(
        [np.stack([o, z, -y], 1), np.stack([-z, o, x], 1), np.stack([y, -x, o], 1)], 1
    )
    Jxi = np.concatenate([Dc, np.einsum("kij,kjl->kil", Dc, minus_skew)], 2)
    return uv, D, Jxi.reshape(-1, 6)


def skew_rows(P: np.ndarray) -> np.ndarray:
    """``[p]x`` of every row of ``P`` (N x 3 -> N x 3 x 3)."""
    S = np.zeros((len(P), 3, 3))
    S[:, 0, 1], S[:, 0, 2], S[:, 1, 2] = -P[:, 2], P[:, 1], -P[:, 0]
    return S - S.transpose(0, 2, 1)


def point_step_jacobian(D: np.ndarray, P: np.ndarray) -> np.ndarray:
    """d(uv)/d(xi) (N x 2 x 6) of points ``P`` (N x 3) moved by a small pose step ``xi = (v, w)``,
    ``dp = v + w x p``, given their d(uv)/d(p) ``D`` (N x 2 x 3): ``[D, -D [p]x]``. ``P`` and
    ``D`` in the frame the step is taken in (a plate's own corners and ``D R`` for a step of the
    plate; base-frame points about a centre for a step about it)."""
    return np.concatenate([D, -np.einsum("kij,kjl->kil", D, skew_rows(P))], 2)


def base_transform(b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation and translation of a base displacement ``b = (v [m], w [rad])``: ``p -> exp(w) p +
    v``."""
    return pin.exp3(np.asarray(b[3:], float)), np.asarray(b[:3], float)


def apply_pose_step(T: np.ndarray, xi: np.ndarray) -> np.ndarray:
    """``exp(xi) T`` (first order in the translation), ``xi = (v, w)``."""
    dT = np.eye(4)
    dT[:3, :3] = pin.exp3(xi[3:])
    dT[:3, 3] = xi[:3]
    return dT @ T


class TooFewMarkers(ValueError):
    """Fewer markers in view than the estimator needs: no estimate, the state untouched."""


class Estimator(ABC):
    """Joint angles from one frame's observations, warm-started at ``q0``."""

    name = "abstract"
    #: whether it reads the plates' PnP poses (``Observation.poses``), not only their corners
    uses_poses = False

    view_weighting = False
    placement_std: tuple[float, float] | None = None  # see ReprojectionEstimator
    # {marker id: 6 x 6} the placements' covariance after a refinement (see _placement_cov)
    placement_cov: dict = {}
    pixel_std = 1.0  # [px] the corners' 1-sigma

    def __init__(self, mm: MarkerModel, lower: np.ndarray, upper: np.ndarray):
        self.mm, self.lower, self.upper = mm, np.asarray(lower, float), np.asarray(upper, float)

    @abstractmethod
    def estimate(self, obs: list[Observation], q0: np.ndarray, t: float | None = None) -> Estimate:
        """Estimate ``q`` [rad] at image time ``t`` [s]; ValueError when too few markers are
        seen."""

    def reset(self) -> None:
        """Forget any temporal state (after a loss); memoryless estimators have none."""

    def _system(self, obs, q, base: np.ndarray | None = None, base_dofs=(), blocks=False):
        """Corner reprojection residuals [px] of all cameras (stacked u, v) and d(residual)/dq.

        With a ``base`` displacement (6, see :func:`base_transform`) the corners are moved by it
        and the Jacobian has a column per entry of ``base_dofs`` (indices into ``(v, w)``) after
        the joints: a left perturbation ``dp = dv + dw x p``. With ``blocks`` also each plate's
        placement Jacobian and its id, one per 8 rows (:meth:`_placement_jacobian`; None without
        ``placement_std``): ``(r, J, G, ids)``.
        """
        rs, Js, Gs, plate_ids = [], [], [], []
        ncol = self.mm.n + len(base_dofs)
        for o in obs:
            ids = [i for i in o.corners if i in self.mm.link]
            if not ids:
                continue
            P, JP = self.mm.corners_and_jacobian(q, ids)
            if base is not None:
                Rb, tb = base_transform(base)
                P = P @ Rb.T + tb
                JP = np.einsum("ij,kjn->kin", Rb, JP)
            uv, D = project(o.K, o.T_cam_base, P)
            r = (uv - np.concatenate([o.corners[i] for i in ids])).reshape(-1)
            J = np.einsum("kij,kjn->kin", D, JP).reshape(-1, self.mm.n)
            wrow = np.ones(len(r))
            if len(base_dofs):
                Jb = point_step_jacobian(D, P)[:, :, list(base_dofs)]
                J = np.concatenate([J, Jb.reshape(-1, len(base_dofs))], 1)
            if o.corner_std:
                rel = np.concatenate([o.corner_std.get(i, np.ones(4)) for i in ids])
                w = np.repeat(1.0 / rel, 2)
                r, J, wrow = r * w, J * w[:, None], wrow * w
            if self.view_weighting:
                # corners of a marker seen edge-on are less precise: weight by |cos| of the viewing
                # angle
                pc = (P @ o.T_cam_base[:3, :3].T + o.T_cam_base[:3, 3]).reshape(-1, 4, 3)
                nrm = np.cross(pc[:, 1] - pc[:, 0], pc[:, 3] - pc[:, 0])
                ray = pc.mean(1)
                cos = np.abs(np.sum(nrm * ray, 1)) / (
                    np.linalg.norm(nrm, axis=1) * np.linalg.norm(ray, axis=1)
                )
                w = np.repeat(np.clip(cos, 0.05, 1.0), 8)
                r, J, wrow = r * w, J * w[:, None], wrow * w
            if blocks and self.placement_std is not None:
                Gs.append(self._placement_jacobian(wrow, P, D))
                plate_ids += ids
            rs.append(r)
            Js.append(J)
        G = np.concatenate(Gs) if Gs else None
        if not rs:
            r, J = np.zeros(0), np.zeros((0, ncol))
        else:
            r, J = np.concatenate(rs), np.concatenate(Js)
        return (r, J, G, plate_ids) if blocks else (r, J)

    @staticmethod
    def _placement_jacobian(wrow, P, D) -> np.ndarray:
        """d(corner rows [px]) / d(plate pose) (plates x 8 x 6) for a step ``(v [m], w [rad])`` of
        each plate in its own marker frame (its axes from its corners, about its centre: the
        coordinates of the refinement's placement steps, the same whatever the arm's pose),
        weighted like the rows (``wrow``); ``P``: the corners [m] in the base frame (OpenCV
        order, :func:`markers.corners_local`), ``D``: d(uv)/d(P)."""
        npl = len(wrow) // 8
        C = P.reshape(npl, 4, 3)
        rel = C - C.mean(1, keepdims=True)
        e1 = C[:, 1] - C[:, 0]  # top-left -> top-right: the marker's x
        e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
        e2 = C[:, 0] - C[:, 3]  # bottom-left -> top-left: its y
        e2 -= np.sum(e2 * e1, 1, keepdims=True) * e1
        e2 /= np.linalg.norm(e2, axis=1, keepdims=True)
        R = np.stack([e1, e2, np.cross(e1, e2)], 2)  # plate -> base, per plate
        G = point_step_jacobian(D, rel.reshape(-1, 3)).reshape(npl, 8, 2, 3)
        G = np.einsum("pkab,pbc->pkac", G, R).reshape(npl, 8, 6)
        return G * wrow.reshape(npl, 8, 1)

    def _placement_cov(self, ids) -> np.ndarray:
        """Each plate's placement covariance (plates x 6 x 6) [m^2, rad^2] in its marker frame:
        the refinement's posterior (:attr:`placement_cov`) where there is one, else the prior
        ``placement_std`` (translation [m], rotation [rad], isotropic)."""
        st, sr = self.placement_std
        prior = np.diag(np.r_[np.full(3, st**2), np.full(3, sr**2)])
        return np.array([self.placement_cov.get(i, prior) for i in ids]).reshape(-1, 6, 6)

    def _placement_factors(self, G: np.ndarray, ids) -> np.ndarray:
        """Each plate's inverse Cholesky factor (plates x 8 x 8) of its corners' covariance in
        units of ``pixel_std^2``: ``I + G S G^T / pixel_std^2`` (``G``:
        :meth:`_placement_jacobian` of the plates ``ids``, ``S``: :meth:`_placement_cov`). The
        corners of a plate share its placement error on the link, a bias that no number of its
        corners averages away."""
        GSG = G @ self._placement_cov(ids) @ G.transpose(0, 2, 1) / self.pixel_std**2
        return np.linalg.inv(np.linalg.cholesky(np.eye(8) + GSG))

    @staticmethod
    def _whiten(Li: np.ndarray | None, x: np.ndarray) -> np.ndarray:
        """``x`` (rows, or rows x columns, in :meth:`_system`'s order) multiplied plate by plate
        by its inverse factor ``Li`` (:meth:`_placement_factors`; None: unchanged)."""
        if Li is None:
            return x
        return np.einsum("pij,pjk->pik", Li, x.reshape(len(Li), 8, -1)).reshape(x.shape)

    def _row_dt(self, obs) -> np.ndarray | None:
        """Each residual's time [s] relative to the stamp, in :meth:`_system`'s order (None:
        every corner at the stamp). Rows of the (undistorted) corners stand for sensor rows."""
        if not any(o.timing is not None and o.timing.span_s > 0 for o in obs):
            return None
        out = []
        for o in obs:
            ids = [i for i in o.corners if i in self.mm.link]
            if not ids:
                continue
            v = np.concatenate([o.corners[i] for i in ids])[:, 1]
            dt = o.timing.row_dt(v) if o.timing is not None else np.zeros(len(v))
            out.append(np.repeat(dt, 2))
        return np.concatenate(out) if out else None

    def reprojection_rms(self, obs, q) -> float:
        """RMS corner reprojection error [px] at ``q`` (the same figure for every estimator)."""
        r, _ = self._system(obs, q)
        return float(np.sqrt(np.mean(r**2))) if len(r) else 0.0


def hold_blind(
    q: np.ndarray,
    q0: np.ndarray,
    cov: np.ndarray,
    max_std: float,
    qd: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Keep what the estimator cannot tell at its previous value, and track the rest.

    Only the directions of ``cov`` (the joints' covariance [rad^2]: of one view, or the
    filter's posterior) with a 1-sigma above ``max_std`` [rad] keep ``q0`` [rad] and lose their
    velocity ``qd`` [rad/s]. Holding every joint with too large a 1-sigma would also drop what
    is known of them: two aligned axes (the iiwa's q1 and q3 with q2 near 0) are each uncertain
    while their sum is sharp, and holding both froze the sum while the arm turned. A joint of
    which nothing is known is held exactly.

    Returns:
        (q, qd): the joint angles [rad] and velocities [rad/s] (None when none given).
    """
    blind = np.flatnonzero(np.sqrt(np.clip(np.diag(cov), 0, None)) > max_std)
    if not len(blind):
        return q, qd
    w, V = np.linalg.eigh(cov[np.ix_(blind, blind)])
    B = V[:, np.sqrt(np.clip(w, 0, None)) > max_std]  # the directions not known
    keep = np.eye(len(blind)) - B @ B.T  # the part of a change in the blind joints that is known
    if B.shape[1] == len(blind):
        keep[:] = 0.0  # nothing known of them: exactly the previous values
    q = np.array(q, float)
    q[blind] = q0[blind] + keep @ (q[blind] - q0[blind])
    if qd is not None:
        qd = np.array(qd, float)
        qd[blind] = keep @ qd[blind]
    return q, qd


class ReprojectionEstimator(Estimator):
    """Robust Gauss-Newton on corner reprojection errors (ours).

    Args:
        iterations: Gauss-Newton iterations per frame (warm start makes a few enough).
        huber_px: Huber threshold [px].
        pixel_std: assumed corner noise [px] for the uncertainty.
        prior_std: weak prior toward ``q0`` [rad] that keeps unobservable joints still.
        max_std: joints with a larger 1-sigma [rad] from the view alone are flagged
            unobservable. What the estimator cannot tell within it keeps ``q0``
            (:func:`hold_blind`): memoryless, what the view cannot tell; filtered, what neither
            the view nor the constant-velocity model tells (the filter's own 1-sigma), so a
            weakly seen joint keeps what the views and its motion told of it.
        min_markers: fewer markers seen (all cameras) => no estimate.
        accel_std: with a time ``t`` given to :meth:`estimate`, the update is an
            iterated Kalman update of a constant-velocity model with this
            acceleration noise [rad/s^2] (0 = memoryless, frame by frame).
        view_weighting: weight each marker's corners by the cosine of its
            viewing angle (edge-on markers give biased corners).
        base_dofs: estimate the base's displacement from its calibrated pose too
            (a mobile or shaking platform): indices into ``(vx, vy, vz, wx, wy, wz)``
            [m, rad] of the base frame; () = a fixed base. Needs ``accel_std > 0``
            (the base is a constant-velocity state of the filter).
        base_accel_std: the base's acceleration noise (translation [m/s^2], rotation [rad/s^2]).
        base_revert_s: the base displacement decays toward the calibrated pose with this time
            constant [s] (a shaking platform moves about a fixed mean; ``inf``: a drifting one).
        placement_std: ``(sigma_t [m], sigma_r [rad])`` of each plate's placement on its link
            (None: exact placements, independent corners). A plate's 8 corner coordinates
            share its placement error, a constant bias no number of its corners averages away.
            Filtered, the errors are Schmidt consider states (:class:`ConsiderUpdate`): the
            filter carries their cross-covariance with its state, so a view that tells a joint
            only through the fine detail of one or two plates (an axis near a singularity) is
            not overrated while a change is followed at once. Memoryless, each plate's rows are
            whitened by its corners' covariance (:meth:`_placement_factors`).
    """

    name = "reprojection"

    def __init__(
        self,
        mm,
        lower,
        upper,
        iterations: int = 6,
        huber_px: float = 2.0,
        pixel_std: float = 0.5,
        prior_std: float = 0.5,
        max_std: float = np.radians(5.0),
        min_markers: int = 2,
        tol: float = 1e-7,
        accel_std: float = 0.0,
        view_weighting: bool = False,
        base_dofs=(),
        base_accel_std: tuple[float, float] = (2.0, 1.0),
        base_revert_s: float = 0.5,
        placement_std: tuple[float, float] | None = None,
    ):
        super().__init__(mm, lower, upper)
        self.placement_std = (
            None if placement_std is None else (float(placement_std[0]), float(placement_std[1]))
        )
        self.accel_std, self.view_weighting = accel_std, view_weighting
        self.base_dofs = tuple(int(i) for i in base_dofs)
        if self.base_dofs and not accel_std > 0:
            raise ValueError("base estimation needs the filtered estimator (accel_std > 0)")
        self.base_accel_std = tuple(float(a) for a in base_accel_std)
        self.base_revert_s = float(base_revert_s)
        self.placement_cov = {}
        self.filter: JointFilter | None = None
        self.iterations, self.huber, self.pixel_std = iterations, huber_px, pixel_std
        self.prior_w, self.max_std, self.min_markers, self.tol = (
            1.0 / prior_std**2,
            max_std,
            min_markers,
            tol,
        )

    def reset(self) -> None:
        """Forget the temporal state (after a loss)."""
        self.filter = None

    def estimate(self, obs, q0, t: float | None = None):
        n_markers = sum(len([i for i in o.corners if i in self.mm.link]) for o in obs)
        if n_markers < self.min_markers:
            raise TooFewMarkers(f"{n_markers} marker(s) seen, need {self.min_markers}")
        if t is not None and self.accel_std > 0:
            return self._filtered(obs, q0, t, n_markers)
        q0 = np.clip(np.asarray(q0, float), self.lower, self.upper)
        q = q0.copy()
        prior = self.prior_w * self.pixel_std**2
        wh = self._whiten
        # the plates' placement covariance at the prior, kept over the iterations
        at_prior, Li = self._system(obs, q, blocks=self.placement_std is not None), None
        if self.placement_std is not None:
            at_prior, Li = at_prior[:2], self._placement_factors(*at_prior[2:])
        for it in range(self.iterations):
            r, J = self._system(obs, q) if it else at_prior
            r, J = wh(Li, r), wh(Li, J)
            a = np.abs(r)
            w = np.where(a <= self.huber, 1.0, self.huber / np.maximum(a, 1e-12))
            JtW = J.T * w
            H = JtW @ J + prior * np.eye(self.mm.n)
            g = JtW @ r + prior * (q - q0)
            dq = -np.linalg.solve(H, g)
            q = np.clip(q + dq, self.lower, self.upper)
            if np.linalg.norm(dq) < self.tol:
                break
        r, J = self._system(obs, q)
        J = wh(Li, J)
        Hd = J.T @ J
        eps = 1e-9 * max(float(np.max(np.diag(Hd))), 1e-12)  # unseen directions -> huge variance
        cov = np.linalg.inv(Hd + eps * np.eye(self.mm.n)) * self.pixel_std**2
        std = np.sqrt(np.clip(np.diag(cov), 0, None))
        observable = std <= self.max_std
        q = hold_blind(q, q0, cov, self.max_std)[0]
        std = np.where(observable, std, np.inf)
        return Estimate(q, std, observable, float(np.sqrt(np.mean(r**2))), n_markers)


def _filtered_impl(self, obs, q0, t, n_markers):
    """Iterated Kalman update (information form) on all corners; the state is
    ``[q, b, qd, bd]`` (``b``: the estimated base displacement entries)."""
    n, nb = self.mm.n, len(self.base_dofs)
    m = n + nb
    if self.filter is None:
        at, ar = self.base_accel_std
        accel = np.r_[np.full(n, self.accel_std), [at if i < 3 else ar for i in self.base_dofs]]
        x0 = np.r_[np.clip(q0, self.lower, self.upper), np.zeros(nb)]
        revert = np.r_[np.full(n, np.inf), np.full(nb, self.base_revert_s)]
        self.filter = JointFilter(m, accel, x0, t, revert_s=revert)
        self.filter.P[:n, :n] = np.eye(n) * 1.0  # first frame: let the image decide
        for k, i in enumerate(self.base_dofs):  # the base starts near its calibrated pose
            self.filter.P[n + k, n + k] = 0.01**2 if i < 3 else np.radians(1.0) ** 2
            self.filter.P[2 * m - nb + k, 2 * m - nb + k] = (
                0.05**2 if i < 3 else np.radians(5.0) ** 2
            )
    x_pred, P_pred, F = self.filter.predict(t)
    x = x_pred.copy()
    s2 = self.pixel_std**2

    def system(x, blocks=False):
        if not nb:
            return self._system(obs, x[:n], blocks=blocks)
        b6 = np.zeros(6)
        b6[list(self.base_dofs)] = x[n:m]
        return self._system(obs, x[:n], b6, self.base_dofs, blocks=blocks)

    dt = self._row_dt(obs)
    # the plates' placement errors as consider states, their Jacobians at the prediction kept
    # over the iterations
    consider = Pinv = None
    at_pred = system(x, blocks=self.placement_std is not None)  # the first iteration's system
    if self.placement_std is not None:
        at_pred, (G, plate_ids) = at_pred[:2], at_pred[2:]
        S = self._placement_cov(plate_ids)
        consider = self.filter.consider_block(G, plate_ids, F, S)
    else:  # the information form's prior
        Pinv = np.linalg.inv(P_pred)

    def measurement(x, rJ=None):
        """``(r, J, w, H)``: the residuals [px], their Jacobians (joints; state), Huber weights
        / pixel_std^2 (of ``system(x)``, or of its result ``rJ``)."""
        r, J = system(x) if rJ is None else rJ
        H = np.zeros((len(r), 2 * m))
        H[:, :m] = J
        if dt is not None:  # a corner seen dt before the stamp: h(q + qd dt), to first order
            r = r + (J @ x[m:]) * dt
            H[:, m:] = J * dt[:, None]
        a = np.abs(r)
        w = np.where(a <= self.huber, 1.0, self.huber / np.maximum(a, 1e-12)) / s2
        return r, J, w, H

    for it in range(self.iterations):
        r, J, w, H = measurement(x, at_pred if it == 0 else None)
        # x_{i+1} = x_pred + K (z - h(x_i) - H (x_pred - x_i)), with z - h = -r
        if consider is None:  # information form: K = A^-1 H^T W
            HtW = H.T * w
            gain_of = np.linalg.solve(Pinv + HtW @ H, HtW @ (-r - H @ (x_pred - x)))
        else:
            gain_of = consider.gain(P_pred, H, w) @ (-r - H @ (x_pred - x))
        x_new = x_pred + gain_of
        x_new[:n] = np.clip(x_new[:n], self.lower, self.upper)
        done = np.linalg.norm(x_new - x) < self.tol
        x = x_new
        if done:
            break
    r, J, w, H = measurement(x)
    if consider is None:
        P = np.linalg.inv(Pinv + (H.T * w) @ H)
    else:
        P = consider.update(P_pred, H, w)
    P = (P + P.T) / 2
    self.filter.x, self.filter.P, self.filter.t = x, P, t
    std = np.sqrt(np.clip(np.diag(P)[:m], 0, None))
    # observability from this frame alone (the motion model must not hide a blind joint)
    Hd = J.T @ J
    eps = 1e-9 * max(float(np.max(np.diag(Hd))), 1e-12)
    frame_std = np.sqrt(np.clip(np.diag(np.linalg.inv(Hd + eps * np.eye(m)))[:n], 0, None))
    observable = frame_std * self.pixel_std <= self.max_std
    if not observable.all():
        # what this view does not tell follows the motion model while the filter is sure of it
        # within max_std; beyond, it keeps its value at zero velocity: hold, never run away
        x[:n], x[m : m + n] = hold_blind(
            x[:n],
            np.clip(np.asarray(q0, float), self.lower, self.upper),
            P[:n, :n],
            self.max_std,
            x[m : m + n],
        )
        self.filter.x = x
    q_std = np.where(observable, std[:n], np.inf)
    base = base_std = None
    if nb:
        base, base_std = np.zeros(6), np.full(6, np.inf)
        base[list(self.base_dofs)], base_std[list(self.base_dofs)] = x[n:m], std[n:m]
    return Estimate(
        x[:n].copy(),
        q_std,
        observable,
        float(np.sqrt(np.mean(r**2))),
        n_markers,
        qd=x[m : m + n].copy(),
        base=base,
        base_std=base_std,
    )


ReprojectionEstimator._filtered = _filtered_impl


def _pose_cost(mm: MarkerModel, obs: list[Observation], q: np.ndarray, ids_by_cam) -> float:
    poses = mm.marker_poses(q)
    c = 0.0
    for o, ids in zip(obs, ids_by_cam):
        for i in ids:
            d = (o.T_cam_base @ poses[i])[:3, :] - o.poses[i][:3, :]
            c += float(np.sum(d * d))
    return c


class FullEstimator(Estimator):
    """Published baseline: COBYLA over all joints on the marker-pose cost."""

    name = "full"
    uses_poses = True

    def __init__(
        self, mm, lower, upper, maxiter: int = 400, rhobeg: float = 0.05, min_markers: int = 2
    ):
        super().__init__(mm, lower, upper)
        self.maxiter, self.rhobeg, self.min_markers = maxiter, rhobeg, min_markers

    def _ids(self, obs):
        return [[i for i in o.poses if i in self.mm.link] for o in obs]

    def _resolve(self, obs, q0) -> list[Observation]:
        """Pick, for each ambiguous marker, the PnP solution closest to the model's prediction at
        ``q0``."""
        if not any(o.ambiguous for o in obs):
            return obs
        pred = self.mm.marker_poses(q0)
        out = []
        for o in obs:
            poses = dict(o.poses)
            for i, cands in o.ambiguous.items():
                if i in self.mm.link and i not in poses:
                    P = o.T_cam_base @ pred[i]
                    poses[i] = min(cands, key=lambda T: float(np.sum((T[:3, :] - P[:3, :]) ** 2)))
            out.append(Observation(o.camera, o.K, o.T_cam_base, o.corners, poses))
        return out

    def _solve(self, f, x0, lo, hi):
        from scipy.optimize import minimize  # here: the nodes that never optimise skip it

        res = minimize(
            f,
            x0,
            method="COBYLA",
            bounds=list(zip(lo, hi)),
            options={"maxiter": self.maxiter, "rhobeg": self.rhobeg, "tol": 1e-8},
        )
        return np.clip(res.x, lo, hi)

    def _finish(self, obs, q, n_markers):
        n = self.mm.n
        return Estimate(
            q, np.full(n, np.nan), np.ones(n, bool), self.reprojection_rms(obs, q), n_markers
        )

    def estimate(self, obs, q0, t: float | None = None):
        obs = self._resolve(obs, np.clip(np.asarray(q0, float), self.lower, self.upper))
        ids = self._ids(obs)
        n_markers = sum(map(len, ids))
        if n_markers < self.min_markers:
            raise TooFewMarkers(f"{n_markers} marker pose(s) seen, need {self.min_markers}")
        q0 = np.clip(np.asarray(q0, float), self.lower, self.upper)
        q = self._solve(lambda x: _pose_cost(self.mm, obs, x, ids), q0, self.lower, self.upper)
        return self._finish(obs, q, n_markers)


class ChainedEstimator(FullEstimator):
    """Published baseline: joint subsets in kinematic order, one marker each."""

    name = "chained"

    def estimate(self, obs, q0, t: float | None = None):
        obs = self._resolve(obs, np.clip(np.asarray(q0, float), self.lower, self.upper))
        ids = self._ids(obs)
        seen = sorted({i for s in ids for i in s}, key=lambda i: self.mm.depends[i])
        if len(seen) < self.min_markers:
            raise TooFewMarkers(f"{len(seen)} marker pose(s) seen, need {self.min_markers}")
        q = np.clip(np.asarray(q0, float), self.lower, self.upper).copy()
        done = 0  # joints 1..done are fixed
        for i in seen:
            last = self.mm.depends[i]
            if last <= done:
                continue
            sub = np.arange(done, last)
            one = [[i] if i in s else [] for s in ids]

            def f(x, sub=sub, one=one):
                qq = q.copy()
                qq[sub] = x
                return _pose_cost(self.mm, obs, qq, one)

            q[sub] = self._solve(f, q[sub], self.lower[sub], self.upper[sub])
            done = last
        return self._finish(obs, q, len(seen))


class ConsiderUpdate:
    """One frame's Kalman update with the plates' placement errors as Schmidt consider states.

    A plate's placement error on its link is a constant bias of all its corners in every frame:
    as fresh noise of each frame (the memoryless update's :meth:`Estimator._placement_factors`)
    it would make every frame tell less, also of a change, and a step be followed late. As a
    consider state its cross-covariance ``C`` with the filter's state is carried over the
    frames (the errors are never estimated and their covariance ``S`` stays as given): what a
    plate told before and tells now shares its bias, so a change is seen at once while the
    absolute pose keeps the bias's uncertainty. With ``M = H P H^T + H C G^T + G C^T H^T +
    G S G^T + R`` the innovation's covariance, ``K = (P H^T + C G^T) M^-1``,
    ``P+ = P - K M K^T``, ``C+ = C - K (H C + G S)``.

    ``M`` has a row per corner coordinate: it is never formed. ``B = R + G S G^T`` is inverted
    plate by plate (Woodbury, a 6 x 6 system per plate: a plate seen by two cameras is one
    error), and ``M = B + U O U^T`` with ``U = [H, G C^T]``, ``O = [[P, I], [I, 0]]``; then
    ``K = [(O^-1 + U^T B^-1 U)^-1]_top U^T B^-1``, a system of twice the state's size.

    Args:
        filt: the filter (its ``plate_col``, see :meth:`JointFilter.consider_block`), given
            the posterior ``C`` by :meth:`update`; C: the predicted cross-covariance.
        G: the frame's placement Jacobians (views x 8 x 6) [px / (m, rad)], rows as the
            measurement's; plate_ids: their plates' ids; S: their placement covariances
            (views x 6 x 6) [m^2, rad^2].
    """

    def __init__(
        self, filt: JointFilter, C: np.ndarray, G: np.ndarray, plate_ids: list, S: np.ndarray
    ):
        self.filt, self.C, self.G = filt, C, np.asarray(G, float)
        cols = np.asarray([filt.plate_col[i] for i in plate_ids], int)
        uniq, self.inv = np.unique(cols, return_inverse=True)  # view -> its plate's error
        self.nu = len(uniq)
        self.GT = self.G.transpose(0, 2, 1)
        self._w = self._Di = None  # the Huber weights of the plates' 6 x 6 inverses
        self.idx = (6 * uniq[:, None] + np.arange(6)).reshape(-1)
        first = np.unique(self.inv, return_index=True)[1]
        self.S = np.asarray(S, float)[first]  # (plates seen x 6 x 6)
        self.S_inv = np.linalg.inv(self.S)
        # the state's cross-covariance with the errors seen, per view: (views, 6, state)
        self.Cv = C[:, self.idx].reshape(len(C), self.nu, 6).transpose(1, 2, 0)[self.inv]

    def _per_plate(self, X: np.ndarray) -> np.ndarray:
        """``G^T X`` (plates seen x 6 x columns) of rows ``X``, the views of a plate summed."""
        g = self.GT @ X.reshape(len(self.G), 8, -1)
        if self.nu == len(g):  # each plate in one view
            out = np.empty_like(g)
            out[self.inv] = g
            return out
        out = np.zeros((self.nu,) + g.shape[1:])
        np.add.at(out, self.inv, g)
        return out

    def _solve(self, P: np.ndarray, H: np.ndarray, w: np.ndarray):
        """``(Zt, Ub, Y)``: the top rows of ``(O^-1 + Y)^-1``, ``B^-1 U`` and ``Y = U^T B^-1 U``
        for the measurement ``H`` with noise ``1 / w`` [px^2]."""
        ns = len(P)
        U = np.concatenate([H, (self.G @ self.Cv).reshape(len(H), ns)], 1)
        WU = w[:, None] * U
        if self._w is None or not np.array_equal(w, self._w):  # new Huber weights
            D = self._per_plate(w[:, None] * self.G.reshape(len(H), 6))
            D += self.S_inv
            self._w, self._Di = w.copy(), np.linalg.inv(D)
        sol = (self._Di @ self._per_plate(WU))[self.inv]
        Ub = WU - w[:, None] * (self.G @ sol).reshape(len(H), -1)
        Y = U.T @ Ub
        Oi = np.zeros((2 * ns, 2 * ns))
        Oi[:ns, ns:] = Oi[ns:, :ns] = np.eye(ns)
        Oi[ns:, ns:] = -P
        Zt = np.linalg.solve(Oi + Y, np.eye(2 * ns)[:, :ns]).T  # (O^-1 + Y) is symmetric
        return Zt, Ub, Y

    def gain(self, P: np.ndarray, H: np.ndarray, w: np.ndarray) -> np.ndarray:
        """The Kalman gain (state x rows) at the prior covariance ``P``."""
        Zt, Ub, _ = self._solve(P, H, w)
        return Zt @ Ub.T

    def update(self, P: np.ndarray, H: np.ndarray, w: np.ndarray) -> np.ndarray:
        """The posterior covariance; the filter's ``C`` updated with it."""
        Zt, Ub, Y = self._solve(P, H, w)
        ns = len(P)
        # K (H C + G S) = Zt (Ub^T H C + Ub^T G S), the second on the seen errors' columns
        KN = Zt @ (Ub.T @ H) @ self.C
        GS = self._per_plate(Ub).transpose(0, 2, 1) @ self.S  # Ub^T G S, plate by plate
        KN[:, self.idx] += Zt @ GS.transpose(1, 0, 2).reshape(2 * ns, -1)
        self.filt.C = self.C - KN
        return P - Zt @ Y @ np.r_[P, np.eye(ns)]


class JointFilter:
    """Constant-velocity Kalman state ``x = [q, qd]`` for the iterated update of
    :class:`ReprojectionEstimator` (white-noise acceleration model).

    Args:
        n: coordinates; accel_std: acceleration noise [rad/s^2] (one, or one per coordinate);
        q0: initial q [rad];
        revert_s: per coordinate, a time constant [s] with which it decays toward 0 (``inf``:
        none) —
            a displacement known to be zero-mean, like a shaking base's;
        q_std0 / qd_std0: initial 1-sigma [rad], [rad/s].
    """

    def __init__(
        self,
        n: int,
        accel_std,
        q0: np.ndarray,
        t0: float,
        q_std0: float = np.radians(2.0),
        qd_std0: float = 0.5,
        revert_s=None,
    ):
        self.n, self.qa = n, np.broadcast_to(np.asarray(accel_std, float) ** 2, (n,)).copy()
        self.revert = (
            None if revert_s is None else np.broadcast_to(np.asarray(revert_s, float), (n,)).copy()
        )
        self.x = np.concatenate([np.asarray(q0, float), np.zeros(n)])
        self.P = np.diag(np.r_[np.full(n, q_std0**2), np.full(n, qd_std0**2)])
        self.t = t0
        # consider states (see consider_block): cross-covariance with the plates' placement
        # errors (2n x 6 per plate) and each plate's column block; the errors' own covariance
        self.C: np.ndarray | None = None
        self.plate_col: dict = {}

    def predict(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Prior mean and covariance at time ``t`` [s], and the transition matrix ``F``."""
        dt = max(t - self.t, 0.0)
        n = self.n
        F = np.eye(2 * n)
        F[:n, n:] = dt * np.eye(n)
        if (
            self.revert is not None
        ):  # mean-reverting coordinates: position and velocity decay toward 0
            d = np.exp(-dt / self.revert)
            F[:n, :n] = np.diag(d)
            F[n:, n:] = np.diag(d)
        Q = np.zeros((2 * n, 2 * n))
        qa = np.diag(self.qa)
        Q[:n, :n], Q[:n, n:], Q[n:, :n], Q[n:, n:] = (
            qa * dt**3 / 3,
            qa * dt**2 / 2,
            qa * dt**2 / 2,
            qa * dt,
        )
        return F @ self.x, F @ self.P @ F.T + Q, F

    def consider_block(
        self, G: np.ndarray, plate_ids: list, F: np.ndarray, S: np.ndarray
    ) -> ConsiderUpdate:
        """The update's view of the plates' placement errors (Schmidt's consider states) for a
        frame with placement Jacobians ``G`` (views x 8 x 6) [px / (m, rad)] of ``plate_ids``
        and their placement covariances ``S`` (views x 6 x 6) [m^2, rad^2]: the
        cross-covariance of the state with every plate seen so far is carried from frame to
        frame (predicted with ``F``), the errors themselves are never estimated."""
        new = list(dict.fromkeys(i for i in plate_ids if i not in self.plate_col))
        for i in new:
            self.plate_col[i] = len(self.plate_col)
        C = np.zeros((2 * self.n, 0)) if self.C is None else self.C
        self.C = np.concatenate([C, np.zeros((2 * self.n, 6 * len(new)))], 1)
        return ConsiderUpdate(self, F @ self.C, G, plate_ids, S)


ESTIMATORS = {
    "full": FullEstimator,
    "chained": ChainedEstimator,
    "reprojection": ReprojectionEstimator,
}


def make_estimator(name: str, mm: MarkerModel, lower, upper, **kw) -> Estimator:
    """Estimator by name (``full`` | ``chained`` | ``reprojection``)."""
    try:
        cls = ESTIMATORS[name]
    except KeyError:
        raise ValueError(f"unknown estimator '{name}' (known: {', '.join(ESTIMATORS)})") from None
    return cls(mm, lower, upper, **kw)


def calibrate_extrinsic(
    mm: MarkerModel,
    q_home: np.ndarray,
    K: np.ndarray,
    corners: dict[int, np.ndarray],
    iterations: int = 20,
) -> tuple[np.ndarray, float]:
    """Camera <- base transform from one view of the arm at its known home ``q``.

    Candidates ``cT_0 = cM_i 0T_i^-1`` from both planar-PnP solutions of every
    marker (so no flip decision is needed); the one with the lowest
    reprojection error over all corners is refined by Gauss-Newton on all
    corners over the 6-DOF camera pose. Returns ``(T_cam_base, rms_px)``.
    """
    import cv2

    ids = [i for i in corners if i in mm.link]
    if not ids:
        raise ValueError("no known marker visible for extrinsic calibration")
    T_bm = mm.marker_poses(q_home, ids)
    P, _ = mm.corners_and_jacobian(q_home, ids)
    uv_obs = np.concatenate([corners[i] for i in ids])

    def rms(T):
        uv, _ = project(K, T, P)
        return float(np.sqrt(np.mean(np.sum((uv - uv_obs) ** 2, 1))))

    cands = []
    for i in ids:
        _, rvecs, tvecs, _ = cv2.solvePnPGeneric(
            mm.corners_marker[i],
            np.asarray(corners[i], float),
            K,
            np.zeros(5),
            flags=cv2.SOLVEPNP_IPPE_SQUARE,
        )
        for rv, tv in zip(rvecs, tvecs):
            Tm = np.eye(4)
            Tm[:3, :3], Tm[:3, 3] = cv2.Rodrigues(rv)[0], np.asarray(tv).ravel()
            cands.append(Tm @ np.linalg.inv(T_bm[i]))
    T = min(cands, key=rms)
    for _ in range(iterations):
        uv, _, Jm = camera_pose_jacobian(K, T, P)
        r = (uv - uv_obs).reshape(-1)
        xi = -np.linalg.lstsq(Jm, r, rcond=None)[0]
        T = apply_pose_step(T, xi)
        if np.linalg.norm(xi) < 1e-10:
            break
    return T, rms(T)


class VelocityFilter:
    """Constant-velocity (alpha-beta) filter per joint on position estimates.

    Args:
        alpha, beta: position and velocity correction gains (0..1).
    """

    def __init__(self, n: int, alpha: float = 0.6, beta: float = 0.15):
        self.alpha, self.beta = alpha, beta
        self.q = None
        self.qd = np.zeros(n)
        self.t = None

    def reset(self, q: np.ndarray, t: float) -> None:
        self.q, self.qd, self.t = np.asarray(q, float).copy(), np.zeros_like(q, dtype=float), t

    def update(self, q: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Filtered position [rad] and velocity [rad/s] after a measurement at ``t`` [s]."""
        if self.q is None or t <= self.t:
            self.reset(q, t)
            return self.q.copy(), self.qd.copy()
        dt = t - self.t
        pred = self.q + dt * self.qd
        r = np.asarray(q, float) - pred
        self.q = pred + self.alpha * r
        self.qd = self.qd + self.beta / dt * r
        self.t = t
        return self.q.copy(), self.qd.copy()


@dataclass(frozen=True)
class ModelFit:
    """The arm's model as a bundle adjustment calibrated it: per joint, the zero offset [rad]
    and origin length error [m] (:meth:`RobotModel.set_correction`), each one's posterior
    standard deviation (NaN: a parameter the arm does not have, as a prismatic joint's offset
    or an origin without a translation's length), and the priors' widths (a posterior about as
    wide as its prior: the data did not tell that parameter, see :meth:`identified`)."""

    offsets: np.ndarray
    lengths: np.ndarray
    offset_std: np.ndarray
    length_std: np.ndarray
    prior_offset: float
    prior_length: float

    def identified(self, offset_tol: float, length_tol: float) -> tuple[np.ndarray, np.ndarray]:
        """Which offsets and lengths the data determined to within ``offset_tol`` [rad] and
        ``length_tol`` [m] (1 sigma), and narrower than half their prior."""
        return (
            (self.offset_std <= offset_tol) & (self.offset_std < 0.5 * self.prior_offset),
            (self.length_std <= length_tol) & (self.length_std < 0.5 * self.prior_length),
        )


class Refinement(NamedTuple):
    """:func:`refine_extrinsics`'s result."""

    T: dict[str, np.ndarray]
    qs: list[np.ndarray]
    D_m: dict[int, np.ndarray]
    model: ModelFit | None
    # {marker_id: 6 x 6}: the placement's posterior covariance [m^2, rad^2] (a step in the
    # marker's own frame, as ``D_m``); empty unless asked for (and without ``marker_std``)
    placement_cov: dict[int, np.ndarray]


#: [px] the corner 1-sigma the bundle adjustment weighs every corner with (its priors are
#: relative to it); the joint filter's own ``pixel_std`` is apart
REFINE_PIXEL_STD = 1.0


def refine_extrinsics(
    mm: MarkerModel,
    T0: dict[str, np.ndarray],
    K: dict[str, np.ndarray],
    home_views: dict[str, dict[int, np.ndarray]],
    q_home: np.ndarray,
    frames: list[tuple[np.ndarray, dict[str, dict[int, np.ndarray]]]],
    lower,
    upper,
    iterations: int = 8,
    marker_std: tuple[float, float] | None = None,
    pixel_std: float = REFINE_PIXEL_STD,
    base_dofs=(),
    base_std: tuple[float, float] = (0.02, np.radians(2.0)),
    model_std: tuple[float, float] | None = None,
    placement_cov: bool = False,
) -> Refinement:
    """Bundle adjustment of the camera extrinsics (and the marker placements) over the home views
    and a few moving frames.

    Unknowns: a 6-DOF correction per camera, the joint angles of every moving
    frame and, with ``marker_std = (sigma_t [m], sigma_r [rad])``, a 6-DOF
    correction of every marker's placement on its link with that Gaussian
    prior (a marker glued 2 mm off is seen to move about the joint axes as the
    arm moves). The home views have their known ``q_home`` (the anchor). With
    ``base_dofs`` (a moving base, see :meth:`Estimator._system`) every moving
    frame also gets a base displacement, prior ``base_std`` ([m], [rad]).
    With ``model_std = (sigma_offset [rad], sigma_length [m])`` the arm's model is
    calibrated too: every joint's zero offset and origin length
    (:meth:`RobotModel.set_correction`; Gaussian priors of those widths around the nominal
    model). The home views, at their known joint reading, are what tells a zero offset from
    the joint's angle; the moving frames tell the lengths.
    ``frames``: ``[(q_guess, {camera: {marker_id: 4x2 corners}})]``.
    Returns the refined ``{camera: T_cam_base}``, the refined q of each frame,
    ``{marker_id: T_delta}`` (``T_link_marker <- T_link_marker @ T_delta``;
    identities without ``marker_std``), the model's :class:`ModelFit` (None without
    ``model_std``) and, with ``placement_cov`` (and ``marker_std``), each placement's posterior
    covariance (else an empty dict: a dense inverse of every unknown). ``mm`` is not modified.
    """
    cams = list(T0)
    n, nc, nf = mm.n, len(cams), len(frames)
    mids = [i for i in mm.ids if mm._fid[i] is not None] if marker_std is not None else []
    col_m = {i: 6 * nc + n * nf + 6 * k for k, i in enumerate(mids)}
    nb = len(base_dofs)
    col_b = 6 * nc + n * nf + 6 * len(mids)
    col_o = col_b + nb * nf  # the model's zero offsets (n), then its origin lengths (n)
    nx = col_o + (2 * n if model_std is not None else 0)
    rm = mm.model
    entry = (rm.offsets.copy(), rm.lengths.copy())
    bs = [np.zeros(6) for _ in range(nf)]
    T = {c: T0[c].copy() for c in cams}
    qs = [np.asarray(q, float).copy() for q, _ in frames]
    D_m = {i: np.eye(4) for i in mm.ids}
    base_T = dict(mm.T_link_marker)
    prior = np.zeros(nx)
    if mids:
        st, sr = marker_std
        for i in mids:
            prior[col_m[i] : col_m[i] + 3] = (pixel_std / st) ** 2
            prior[col_m[i] + 3 : col_m[i] + 6] = (pixel_std / sr) ** 2
    for k in range(nf):
        for j, i in enumerate(base_dofs):
            prior[col_b + nb * k + j] = (pixel_std / base_std[0 if i < 3 else 1]) ** 2
    xm = np.zeros(nx)  # accumulated marker, base and model corrections (for the prior)
    if model_std is not None:
        # parameters a joint does not have (a prismatic joint's offset, an origin without a
        # translation's length) are pinned at 0 by a prior of 1 um / 1 urad
        has_o, has_l = rm.has_offset, rm.has_length
        prior[col_o : col_o + n] = np.where(has_o, (pixel_std / model_std[0]) ** 2, 1e12)
        prior[col_o + n :] = np.where(has_l, (pixel_std / model_std[1]) ** 2, 1e12)
        xm[col_o : col_o + n], xm[col_o + n :] = entry
    all_frames = [(q_home, home_views, None)] + [(qs[k], v, k) for k, (_, v) in enumerate(frames)]
    try:
        for _ in range(iterations):
            for i in mm.ids:
                mm.T_link_marker[i] = base_T[i] @ D_m[i]
            # the normal equations summed block by block over each block's non-zero columns (a
            # frame touches its camera, its joints, its plates: a tenth of the unknowns); the
            # product of the whole Jacobian was a third of a refinement's time
            info, g = np.zeros((nx, nx)), np.zeros(nx)
            n_res, wr2 = 0, 0.0
            for q, views, k in all_frames:
                qq = q if k is None else qs[k]
                for ci, c in enumerate(cams):
                    corners = views.get(c, {})
                    ids = [i for i in corners if i in mm.link]
                    if not ids:
                        continue
                    P, JP = mm.corners_and_jacobian(qq, ids)
                    Rb, tb = base_transform(bs[k]) if k is not None else (np.eye(3), np.zeros(3))
                    Pb = P @ Rb.T + tb
                    uv, Db, Jxi = camera_pose_jacobian(K[c], T[c], Pb)
                    D = np.einsum("kij,jl->kil", Db, Rb)  # d(uv)/d(p) before the base displacement
                    r = (uv - np.concatenate([corners[i] for i in ids])).reshape(-1)
                    J = np.zeros((len(r), nx))
                    J[:, 6 * ci : 6 * ci + 6] = Jxi
                    if k is not None:
                        J[:, 6 * nc + n * k : 6 * nc + n * (k + 1)] = np.einsum(
                            "kij,kjn->kin", D, JP
                        ).reshape(-1, n)
                    if k is not None and nb:
                        Jb = point_step_jacobian(Db, Pb)[:, :, list(base_dofs)]
                        J[:, col_b + nb * k : col_b + nb * (k + 1)] = Jb.reshape(-1, nb)
                    for j, i in enumerate(ids):
                        if i not in col_m:
                            continue
                        # corner p = T_base_marker (exp(xi) c): dp = R (v + w x c) = R v - R [c]x w
                        R = (mm.link_pose(i) @ mm.T_link_marker[i])[:3, :3]
                        cl = mm.corners_marker[i]
                        Dj = D[4 * j : 4 * j + 4]  # 4 x 2 x 3 d(uv)/d(p_base)
                        dv = np.einsum("kij,jl->kil", Dj, R)
                        J[8 * j : 8 * j + 8, col_m[i] : col_m[i] + 6] = point_step_jacobian(
                            dv, cl
                        ).reshape(8, 6)
                    if model_std is not None:
                        J[:, col_o : col_o + n] = np.einsum("kij,kjn->kin", D, JP).reshape(-1, n)
                        J[:, col_o + n :] = np.einsum(
                            "kij,kjn->kin", D, mm.length_jacobian(ids)
                        ).reshape(-1, n)
                    w = np.where(np.abs(r) <= 2.0, 1.0, 2.0 / np.maximum(np.abs(r), 1e-12))
                    nz = np.flatnonzero(J.any(0))
                    Jn = J[:, nz]
                    Jw = Jn.T * w
                    info[np.ix_(nz, nz)] += Jw @ Jn  # the corners' information (1 px)
                    g[nz] += Jw @ r
                    n_res, wr2 = n_res + len(r), wr2 + float((w * r**2).sum())
            H = info + np.diag(prior) + 1e-6 * np.eye(nx)
            dx = -np.linalg.solve(H, g + prior * xm)
            for ci, c in enumerate(cams):
                T[c] = apply_pose_step(T[c], dx[6 * ci : 6 * ci + 6])
            for k in range(nf):
                qs[k] = np.clip(qs[k] + dx[6 * nc + n * k : 6 * nc + n * (k + 1)], lower, upper)
            for k in range(nf):
                bs[k][list(base_dofs)] += dx[col_b + nb * k : col_b + nb * (k + 1)]
                xm[col_b + nb * k : col_b + nb * (k + 1)] = bs[k][list(base_dofs)]
            for i in mids:
                xm[col_m[i] : col_m[i] + 6] += dx[col_m[i] : col_m[i] + 6]
                xi = xm[col_m[i] : col_m[i] + 6]
                D_m[i] = np.eye(4)
                D_m[i][:3, :3], D_m[i][:3, 3] = pin.exp3(xi[3:]), xi[:3]
            if model_std is not None:
                xm[col_o:] += dx[col_o:]
                rm.set_correction(xm[col_o : col_o + n], xm[col_o + n :])
            if np.linalg.norm(dx) < 1e-9:
                break
        fit, posterior = None, {}
        if model_std is not None or (placement_cov and mids):
            # the posterior's spread: the corners' information of the last linearisation at the
            # noise their residuals show (not the 1 px the weights assume), plus the priors
            dof = max(n_res - nx, 1)
            s2 = max(wr2 / dof, 1e-4)
            cov = np.linalg.inv(info / s2 + np.diag(prior) / pixel_std**2 + 1e-6 * np.eye(nx))
            if placement_cov:
                posterior = {
                    i: cov[col_m[i] : col_m[i] + 6, col_m[i] : col_m[i] + 6] for i in mids
                }
        if model_std is not None:
            sd = np.sqrt(np.clip(np.diag(cov)[col_o:], 0.0, None))
            sd[~np.concatenate([has_o, has_l])] = np.nan  # parameters the arm does not have
            fit = ModelFit(
                rm.offsets.copy(), rm.lengths.copy(), sd[:n], sd[n:], model_std[0], model_std[1]
            )
    finally:
        mm.T_link_marker.update(base_T)
        rm.set_correction(*entry)
    return Refinement(T, qs, D_m, fit, posterior)
