"""Cold start, ROS-free: the camera extrinsics and the joints from one view, the arm anywhere.

An arm without encoders cannot promise to be at its home pose when the system starts. A plate
fixed to the base (``link: base``, the robot's base link, or ``world`` for a fixed base) gives
each camera's extrinsic from its PnP pose alone (:func:`base_extrinsic`); then the joints come
from that single view by a global search (:func:`solve_joints`): Gauss-Newton on the corner
reprojection errors from many starts — a scrambled Halton set over the joint limits (home
first), and seeds from the plates' own PnP poses: inverse kinematics of the most distal link's
(:func:`link_pose_seeds`) and of each seen link's in turn down the arm (:func:`chain_seeds`) —
the best kept and refined. It reports *converged* only when the answer can be trusted: the
corners fit within ``accept_px``, every joint is observable in this view (and known to
:data:`CONVERGED_STD_DEG` from it), and no other start reached an equally good fit at a
different pose (a view that cannot decide: :data:`AMBIGUOUS_RATIO`) — unless what the view does
*not* show rules all but one of them out: a pose at which the camera would see a plate plainly
(:func:`expected_plates`: in frame, facing it, large, no link of the arm's own geometry in the
way, :class:`ArmGeometry`) that it did not see is not the arm's. (Kinematic twins fit the same
corners; their undecided links turn their plates towards the camera in one twin and away in the
other.) A wrong answer reported as converged would move a heavy arm on a false belief; "not
converged" makes the caller wait for a better view (or fall back to the home hold).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .estimation import MarkerModel, Observation, ReprojectionEstimator, calibrate_extrinsic

#: another pose fitting within this factor of the best fit's corner RMS (plus
#: :data:`AMBIGUOUS_PX`) fits as well: the view cannot decide. The best fit's RMS is the corner
#: noise; a worse fit by more is a different pose the corners rule out (tens of corners)
AMBIGUOUS_RATIO, AMBIGUOUS_PX = 1.25, 0.05

#: a converged answer's every joint known to this 1-sigma [deg] from the view alone (its
#: corners at 1 px): a fit that the view pins down more loosely can be degrees off and still
#: fit (the Panda's stretched elbow: 1.3-2.1 deg off at 1.8-4.5 deg, against 1.2 or less for
#: the answers within 1 deg that the bench's 50 iiwa poses gave)
CONVERGED_STD_DEG = 1.5

#: the global search's successive halving: every start gets ``QUICK_ITERATIONS`` Gauss-Newton
#: steps, the best ``KEEP_SHARE`` of them (at least ``KEEP_MIN``) ``COARSE_ITERATIONS`` more
QUICK_ITERATIONS, COARSE_ITERATIONS, KEEP_SHARE, KEEP_MIN = 3, 7, 0.25, 8

#: rounds of twin checks (a twin that fits better than the best has twins of its own)
TWIN_ROUNDS = 3

#: :func:`link_pose_seeds`: starts per plate pose, Gauss-Newton steps, and how close [m, rad]
#: to the plate's pose a seed must end
IK_STARTS, IK_ITERATIONS, IK_TOL_M, IK_TOL_RAD = 12, 25, 0.01, 0.05

#: :func:`chain_seeds`: starts per link and partial pose, steps, the partial poses kept per link
#: and how close [m, rad] to the plate's pose each link must come (a plate's PnP pose is good to
#: millimetres when it is the right one of its two; the joints fixed before it add their error)
CHAIN_STARTS, CHAIN_ITERATIONS, CHAIN_KEEP, CHAIN_TOL_M, CHAIN_TOL_RAD = 6, 15, 4, 0.03, 0.15

#: links a plate fixed to the robot's base (or a fixed cell) may name
BASE_LINKS = ("base", "world")

#: :func:`expected_plates`, a plate the camera cannot miss: facing it within this angle [deg],
#: every side at least this long [px] (several times the detector's least), this share of the
#: image width clear of its border, and no link within this radius [m] of the lines of sight
#: to its centre and its corners (drawn in by ``EXPECT_INSET``), which stop this short [m] of
#: the plate (its own link's surface beneath it)
EXPECT_ANGLE_DEG, EXPECT_SIDE_PX, EXPECT_BORDER, EXPECT_RAY_M = 50.0, 12.0, 0.03, 0.005
EXPECT_INSET, EXPECT_STOP_M = 0.8, 0.01
#: a plate's outline in the image, its quiet zone and a mounting board, out to this many times
#: its black square's side: no other plate may overlap it
EXPECT_PLATE_SCALE = 1.35


def base_plate_ids(mm: MarkerModel, base_link: str) -> list[int]:
    """Ids of the plates that do not move with any joint (on ``base``, ``world`` or the robot's
    ``base_link``)."""
    return [i for i in mm.ids if mm.link[i] in BASE_LINKS + (base_link,) or mm.depends[i] == 0]


def base_extrinsic(
    mm: MarkerModel, base_link: str, K: np.ndarray, corners: dict[int, np.ndarray]
) -> tuple[np.ndarray, float, int]:
    """``(T_cam_base, rms_px, plates)`` from the base plates one camera sees (any arm pose);
    ValueError when it sees none."""
    ids = [i for i in base_plate_ids(mm, base_link) if i in corners]
    if not ids:
        raise ValueError("no base plate visible (a plate on the base or the cell is needed)")
    q_any = np.zeros(mm.n)  # base plates do not depend on the joints
    T, rms = calibrate_extrinsic(mm, q_any, K, {i: corners[i] for i in ids})
    return T, rms, len(ids)


@dataclass
class ColdStartResult:
    """One view's global search: ``q`` [rad] (the best fit, trusted only when ``converged``),
    its ``residual_px``, ``reason`` (why not converged, or "converged"), the starts tried,
    how many reached a fit within ``accept_px``, and how many other poses fitting as well the
    view ruled out by the plates they would show (:func:`expected_plates`)."""

    q: np.ndarray
    converged: bool
    residual_px: float
    reason: str
    starts: int
    good_starts: int
    ruled_out: int = 0


class ArmGeometry:
    """The arm's own shape, its URDF's visual meshes (Pinocchio and coal): which lines of sight
    its links block at a pose. Only the arm: a tool, a cable or the cell's furniture in the way
    is not in it."""

    def __init__(self, mm: MarkerModel):
        import coal
        import pinocchio as pin

        self._pin, self._coal, self.mm = pin, coal, mm
        rm = mm.model
        self.geom = pin.buildGeomFromUrdf(
            rm.model, str(rm.spec.urdf), pin.VISUAL, package_dirs=[str(rm.spec.urdf.parent)]
        )
        self.data = self.geom.createData()
        self._req, self._res = coal.CollisionRequest(), coal.CollisionResult()

    @classmethod
    def load(cls, mm: MarkerModel) -> tuple[ArmGeometry | None, str]:
        """``(geometry, "")``, or ``(None, why)`` when the URDF's meshes do not load (then no
        view rules a pose out by what it does not show)."""
        try:
            return cls(mm), ""
        except Exception as err:  # a mesh format or path coal cannot read: degrade, say why
            return None, f"{type(err).__name__}: {err}"

    def blocked(self, q: np.ndarray, eye: np.ndarray, points: np.ndarray) -> np.ndarray:
        """Per point (k x 3, base frame [m]): whether a link at ``q`` [rad] comes within
        :data:`EXPECT_RAY_M` of the segment from ``eye`` [m] to it (stopped
        :data:`EXPECT_STOP_M` short)."""
        pin, coal = self._pin, self._coal
        rm = self.mm.model
        pin.updateGeometryPlacements(rm.model, rm.data, self.geom, self.data, np.asarray(q, float))
        links = [
            (o.geometry, coal.Transform3s(M.rotation, M.translation))
            for o, M in zip(self.geom.geometryObjects, self.data.oMg)
        ]
        out = np.zeros(len(points), bool)
        for k, p in enumerate(np.asarray(points, float)):
            d = p - eye
            length = float(np.linalg.norm(d)) - EXPECT_STOP_M
            if length <= 0:
                continue
            z = d / np.linalg.norm(d)
            x = np.cross(z, [0.0, 0.0, 1.0] if abs(z[2]) < 0.9 else [1.0, 0.0, 0.0])
            x /= np.linalg.norm(x)
            R = np.column_stack([x, np.cross(z, x), z])
            ray = coal.Capsule(EXPECT_RAY_M, length)  # radius, length; centred on its middle
            tf = coal.Transform3s(R, eye + z * length / 2)
            for g, M in links:
                self._res.clear()
                if coal.collide(ray, tf, g, M, self._req, self._res):
                    out[k] = True
                    break
        return out


def image_size(o: Observation) -> tuple[float, float]:
    """``(width, height)`` [px] of an observation's image: its own, or twice the principal
    point's when it does not say."""
    if o.size is not None:
        return float(o.size[0]), float(o.size[1])
    return 2.0 * float(o.K[0, 2]), 2.0 * float(o.K[1, 2])


def expected_plates(
    mm: MarkerModel, geometry: ArmGeometry, o: Observation, q: np.ndarray, ids=None
) -> set[int]:
    """The plates among ``ids`` (default: every plate) that camera ``o`` would plainly see
    with the arm at ``q`` [rad]: facing it within :data:`EXPECT_ANGLE_DEG`, every side at
    least :data:`EXPECT_SIDE_PX`, clear of the image border and of the arm's own links
    (:class:`ArmGeometry`). Conservative: a plate it names the detector does not miss."""
    from .estimation import project

    ids = list(mm.ids if ids is None else ids)
    if not ids:
        return set()
    every = _plate_corners(mm, q)  # every plate once: its neighbours are needed too
    row = {i: k for k, i in enumerate(mm.ids)}
    Pb = every[[row[i] for i in ids]]  # plates x 4 x 3, base frame
    R, t = o.T_cam_base[:3, :3], o.T_cam_base[:3, 3]
    pc = Pb @ R.T + t
    centre = pc.mean(1)
    normal = np.cross(pc[:, 1] - pc[:, 0], pc[:, 3] - pc[:, 0])  # away from the printed face
    cos = np.sum(normal * centre, 1) / (
        np.linalg.norm(normal, axis=1) * np.linalg.norm(centre, axis=1) + 1e-12
    )
    front = np.all(pc[..., 2] > 0.05, 1) & (cos >= np.cos(np.radians(EXPECT_ANGLE_DEG)))
    if not front.any():
        return set()
    w, h = image_size(o)
    m = EXPECT_BORDER * w
    uv = project(o.K, o.T_cam_base, Pb.reshape(-1, 3))[0].reshape(len(ids), 4, 2)
    side = np.linalg.norm(uv - np.roll(uv, -1, axis=1), axis=2).min(1)
    inside = np.all((uv[..., 0] >= m) & (uv[..., 0] <= w - m), 1)
    inside &= np.all((uv[..., 1] >= m) & (uv[..., 1] <= h - m), 1)
    keep = np.flatnonzero(front & inside & (side >= EXPECT_SIDE_PX))
    if not len(keep):
        return set()
    hidden = _crowded(mm, o, every, [row[ids[k]] for k in keep])
    rest = np.flatnonzero(~hidden)
    if len(rest):
        mid = Pb[keep[rest]].mean(1, keepdims=True)
        pts = np.concatenate([mid, mid + EXPECT_INSET * (Pb[keep[rest]] - mid)], 1)  # k x 5 x 3
        eye = -R.T @ t  # the camera's centre in the base frame
        hidden[rest] = geometry.blocked(q, eye, pts.reshape(-1, 3)).reshape(len(rest), 5).any(1)
    return {ids[k] for k, hid in zip(keep, hidden) if not hid}


def _plate_corners(mm: MarkerModel, q: np.ndarray) -> np.ndarray:
    """Every plate's black-square corners at ``q`` [rad] (``mm.ids`` order x 4 x 3, base frame
    [m]), without the Jacobians of :meth:`MarkerModel.corners_and_jacobian`."""
    T = mm.marker_pose_array(q)
    c = np.array([mm.corners_marker[i] for i in mm.ids])  # plates x 4 x 3, in each plate
    return np.einsum("kij,kcj->kci", T[:, :3, :3], c) + T[:, None, :3, 3]


def _crowded(mm: MarkerModel, o: Observation, corners: np.ndarray, rows: list[int]) -> np.ndarray:
    """Per plate ``rows[k]`` (of ``corners``, :func:`_plate_corners`): whether another plate in
    front of camera ``o`` overlaps it in the image, each out to :data:`EXPECT_PLATE_SCALE` of its
    side (in front of it, it hides it; behind it, touching its quiet zone, the detector loses
    its outline)."""
    import cv2

    from .estimation import project

    mid = corners.mean(1, keepdims=True)
    P = (mid + EXPECT_PLATE_SCALE * (corners - mid)).reshape(-1, 3)  # the outlines
    z = P @ o.T_cam_base[2, :3] + o.T_cam_base[2, 3]
    front = np.all(z.reshape(-1, 4) > 0.05, 1)
    uv = project(o.K, o.T_cam_base, P)[0].reshape(-1, 4, 2).astype(np.float32)
    lo, hi = uv.min(1), uv.max(1)
    out = np.zeros(len(rows), bool)
    for r, a in enumerate(rows):
        near = front & np.all(lo <= hi[a], 1) & np.all(hi >= lo[a], 1)  # the boxes meet
        near[a] = False
        for b in np.flatnonzero(near):
            area, _ = cv2.intersectConvexConvex(uv[a], uv[b])
            if area > 0.0:
                out[r] = True
                break
    return out


def unseen_expected(
    mm: MarkerModel, geometry: ArmGeometry, obs: list[Observation], q: np.ndarray
) -> int:
    """How many plates the cameras would plainly see at ``q`` (:func:`expected_plates`) but
    did not detect."""
    return sum(
        len(expected_plates(mm, geometry, o, q, [i for i in mm.ids if i not in o.corners]))
        for o in obs
    )


def halton(n: int, d: int, seed: int = 0) -> np.ndarray:
    """``n`` points of a scrambled ``d``-dimensional Halton sequence in [0, 1)."""
    primes = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37][:d]
    rng = np.random.default_rng(seed)
    out = np.zeros((n, d))
    for j, b in enumerate(primes):
        perm = rng.permutation(b)  # digit scrambling
        for i in range(n):
            f, x, k = 1.0, 0.0, i + 1
            while k:
                f /= b
                x += f * perm[k % b]
                k //= b
            out[i, j] = x
    return out


def solve_joints(
    mm: MarkerModel,
    obs: list[Observation],
    lower: np.ndarray,
    upper: np.ndarray,
    q_home: np.ndarray | None = None,
    starts: int = 32,
    accept_px: float = 2.0,
    distinct_rad: float = np.radians(3.0),
    seed: int = 0,
    geometry: ArmGeometry | None = None,
) -> ColdStartResult:
    """The joints from one frame's observations with no prior (see the module docstring).

    ``starts``: starting poses tried (home first when given, then a Halton set over the
    limits), besides the seeds from the plates' own poses (:func:`link_pose_seeds`,
    :func:`chain_seeds`); ``accept_px``: the corner RMS [px] a converged fit stays within;
    ``distinct_rad``: two fits this far apart on some joint are different poses;
    ``geometry``: the arm's shape, with which the plates a pose would show but the view does
    not rule it out (None: equally good fits stay ambiguous).
    """
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)

    def gn(iterations: int, **kw) -> ReprojectionEstimator:
        return ReprojectionEstimator(mm, lower, upper, iterations=iterations, prior_std=10.0, **kw)

    quick, coarse = gn(QUICK_ITERATIONS, huber_px=4.0), gn(COARSE_ITERATIONS, huber_px=4.0)
    fine = gn(30)
    pts = lower + halton(starts, mm.n, seed) * (upper - lower)
    if q_home is not None:
        pts = np.vstack([q_home, pts[:-1]])
    try:
        fits = sorted((quick.estimate(obs, q0) for q0 in pts), key=lambda e: e.residual_px)
    except ValueError as err:  # too few plates: no start will do better
        return ColdStartResult(np.asarray(pts[0]), False, np.inf, str(err), 0, 0)
    # successive halving: a start in the right basin has its corners near after a few steps,
    # so only the best share goes on (the twins below are checked whatever the starts found);
    # the seeds from the plates' poses go on in any case
    keep = max(KEEP_MIN, int(np.ceil(KEEP_SHARE * len(fits))))
    levels = plate_link_poses(mm, obs)
    seeds = np.vstack(
        [
            link_pose_seeds(mm, obs, lower, upper, seed=seed, levels=levels),
            chain_seeds(mm, obs, lower, upper, seed=seed, levels=levels),
        ]
    )
    fits = [coarse.estimate(obs, q0) for q0 in list(seeds) + [e.q for e in fits[:keep]]] + fits[
        keep:
    ]
    fits.sort(key=lambda e: e.residual_px)
    tried = len(seeds) + len(pts)
    best = fine.estimate(obs, fits[0].q)
    # the kinematic twins of the best fit: a flip of a roll-pitch-roll triple moves the links
    # between, not the ones after; unseen links between, the view cannot tell them apart
    twins: list = []
    triples = twin_triples(mm.model)  # a few forward kinematics
    for _ in range(TWIN_ROUNDS):  # a better twin found: its own twins are checked in turn
        new = [fine.estimate(obs, q) for q in flips(best.q, lower, upper, triples)]
        twins += new
        better = [
            e
            for e in new
            if e.residual_px < best.residual_px - 1e-6
            and np.abs(e.q - best.q).max() > distinct_rad
        ]
        if not better:
            break
        best = min(better, key=lambda e: e.residual_px)  # a better minimum the starts missed
    good = [(e, False) for e in fits if e.residual_px <= accept_px]
    good += [(e, True) for e in twins if e.residual_px <= accept_px]

    ruled_out = 0

    def result(ok: bool, reason: str) -> ColdStartResult:
        return ColdStartResult(best.q, ok, best.residual_px, reason, tried, len(good), ruled_out)

    if best.residual_px > accept_px:
        return result(False, f"no fit within {accept_px} px (best {best.residual_px:.1f} px)")
    if not best.observable.all():
        hidden = [f"q{j + 1}" for j in np.flatnonzero(~best.observable)]
        return result(False, f"{', '.join(hidden)} not observable in this view")

    def as_good(e) -> bool:  # fits as well as the best
        return e.residual_px <= AMBIGUOUS_RATIO * best.residual_px + AMBIGUOUS_PX

    def is_new(q, poses) -> bool:  # a pose none of ``poses`` is
        return _distinct(q, [p.q for p in poses], distinct_rad)

    rivals: list = []  # the other poses fitting as well, one per pose
    for e, refined in good:
        if not is_new(e.q, [best] + rivals):
            continue
        other = e if refined else fine.estimate(obs, e.q)
        if as_good(other) and is_new(other.q, [best] + rivals):
            rivals.append(other)
    if rivals and geometry is not None:  # what the view does not show may decide
        poses = [best] + rivals  # and every twin of theirs: one left out might be the arm
        for x in twin_closure([p.q for p in poses], lower, upper, triples, distinct_rad):
            e = fine.estimate(obs, x)
            if as_good(e) and is_new(e.q, poses):
                poses.append(e)
        clean = [p for p in poses if unseen_expected(mm, geometry, obs, p.q) == 0]
        if len(clean) == 1 and clean[0].observable.all():
            best, rivals, ruled_out = clean[0], [], len(poses) - 1
    if not rivals and (best.std > np.radians(CONVERGED_STD_DEG)).any():
        j = int(np.argmax(best.std))
        return result(
            False,
            f"q{j + 1} known only to {np.degrees(best.std[j]):.1f} deg (1-sigma at 1 px) in "
            f"this view; converged needs {CONVERGED_STD_DEG} deg",
        )
    if rivals:
        other = rivals[0]
        j = int(np.argmax(np.abs(other.q - best.q)))
        return result(
            False,
            f"ambiguous: two poses fit ({best.residual_px:.2f} and {other.residual_px:.2f} "
            f"px, q{j + 1} {np.degrees(best.q[j]):.1f} vs {np.degrees(other.q[j]):.1f} deg)",
        )
    return result(True, "converged")


def plate_link_poses(mm: MarkerModel, obs: list[Observation]) -> dict[int, tuple]:
    """Per number of joints moving a link (``mm.depends``), the largest plate seen on such a link
    (the biggest in its image: the best planar PnP): ``{depends: (area [px^2], [T_base_link
    of both PnP solutions], the link's frame id)}``; base plates left out."""
    import cv2

    by_depth: dict[int, list] = {}  # the plates seen on moving links, per depth
    for o in obs:
        for i, uv in o.corners.items():
            if i in mm.link and mm.depends[i] > 0:
                area = abs(cv2.contourArea(np.asarray(uv, np.float32)))
                by_depth.setdefault(mm.depends[i], []).append((area, i, uv, o))
    out: dict[int, tuple] = {}
    for d, seen in by_depth.items():
        for area, i, uv, o in sorted(seen, key=lambda s: -s[0]):  # the largest a PnP solves
            ok, rvecs, tvecs, _ = cv2.solvePnPGeneric(
                np.asarray(mm.corners_marker[i], np.float64),
                np.asarray(uv, np.float64),
                np.asarray(o.K, np.float64),
                None,
                flags=cv2.SOLVEPNP_IPPE,
            )
            if not ok:
                continue
            Ts = []
            for rv, tv in zip(rvecs, tvecs):
                T = np.eye(4)
                T[:3, :3], T[:3, 3] = cv2.Rodrigues(rv)[0], np.ravel(tv)
                Ts.append(np.linalg.inv(o.T_cam_base) @ T @ np.linalg.inv(mm.T_link_marker[i]))
            out[d] = (area, Ts, mm._fid[i])
            break
    return out


def _reach(mm: MarkerModel, q, fid, T, cols, iterations, lower, upper):
    """Damped least squares moving the joints ``cols`` of ``q`` [rad] (within the limits) to
    put frame ``fid`` at ``T`` (4x4, base frame): ``(q, position error [m], rotation error
    [rad])``."""
    import pinocchio as pin

    model, data = mm.model.model, mm.model.data
    target, q = pin.SE3(T[:3, :3], T[:3, 3]), np.array(q, float)
    damping = 1e-4 * np.eye(len(cols))
    for k in range(iterations + 1):
        pin.computeJointJacobians(model, data, q)  # the joints' placements and Jacobians
        err = pin.log6(pin.updateFramePlacement(model, data, fid).actInv(target)).vector
        J = pin.getFrameJacobian(model, data, fid, pin.LOCAL)[:, cols]
        if k == iterations or err @ err < 1e-14:  # there (or out of steps)
            break
        q[cols] = np.clip(
            q[cols] + np.linalg.solve(J.T @ J + damping, J.T @ err), lower[cols], upper[cols]
        )
    return q, float(np.linalg.norm(err[:3])), float(np.linalg.norm(err[3:]))


def link_pose_seeds(
    mm: MarkerModel,
    obs: list[Observation],
    lower: np.ndarray,
    upper: np.ndarray,
    seed: int = 0,
    levels: dict | None = None,
) -> np.ndarray:
    """Starts for the global search from the plates' own poses: the plate seen on the link
    furthest down the arm (the largest one in the image there) gives that link's pose in the
    base frame by planar PnP (both of its solutions), and inverse kinematics of that pose from
    ``IK_STARTS`` starts gives joint configurations that put it there — spread over the arm's
    self-motion and its twins, which the other plates' corners then tell apart. Empty when no
    plate on a moving link is seen. (Random starts alone rarely land in the basin of a pose far
    from all of them.) ``levels``: :func:`plate_link_poses` of ``obs``, if already known."""
    levels = plate_link_poses(mm, obs) if levels is None else levels
    if not levels:
        return np.zeros((0, mm.n))
    _, Ts, fid = levels[max(levels)]
    cols, starts = np.arange(mm.n), lower + halton(IK_STARTS, mm.n, seed + 1) * (upper - lower)
    out = []
    for T in Ts:
        for q in starts:
            q, e_m, e_rad = _reach(mm, q, fid, T, cols, IK_ITERATIONS, lower, upper)
            if e_m < IK_TOL_M and e_rad < IK_TOL_RAD:
                out.append(q)
    return np.array(out).reshape(-1, mm.n)


def chain_seeds(
    mm: MarkerModel,
    obs: list[Observation],
    lower: np.ndarray,
    upper: np.ndarray,
    seed: int = 0,
    distinct_rad: float = np.radians(5.0),
    levels: dict | None = None,
) -> np.ndarray:
    """Starts for the global search from the plates' poses chained down the arm: the joints up
    to the first link with a plate seen are solved for that link's pose (both PnP solutions,
    ``CHAIN_STARTS`` starts each), the best ``CHAIN_KEEP`` distinct solutions kept; from each,
    the joints up to the next link with a plate for that link's pose; and so on down the arm.
    Each link's plate fixes the joints before it, the elbow of a redundant arm included, which
    the most distal plate alone (:func:`link_pose_seeds`) leaves free. A link whose plate no
    partial pose reaches (the wrong one of its two PnP solutions, a plate misread) is passed
    over. Empty when no plate on a moving link is seen. ``levels``: as for
    :func:`link_pose_seeds`."""
    levels = plate_link_poses(mm, obs) if levels is None else levels
    parts, done = [np.clip(np.zeros(mm.n), lower, upper)], 0
    for d in sorted(levels):
        _, Ts, fid = levels[d]
        cols = np.arange(done, d)
        x0s = lower[cols] + halton(CHAIN_STARTS, len(cols), seed + d) * (upper - lower)[cols]
        found = []
        for q0, T, x0 in ((q0, T, x0) for q0 in parts for T in Ts for x0 in x0s):
            q = q0.copy()
            q[cols] = x0
            q, e_m, e_rad = _reach(mm, q, fid, T, cols, CHAIN_ITERATIONS, lower, upper)
            if e_m < CHAIN_TOL_M and e_rad < CHAIN_TOL_RAD:
                found.append((e_m + 0.1 * e_rad, q))  # 1 cm ~ 0.1 rad
        kept: list[np.ndarray] = []
        for _, q in sorted(found, key=lambda f: f[0]):
            if all(np.abs(q[:d] - k[:d]).max() > distinct_rad for k in kept):
                kept.append(q)
            if len(kept) == CHAIN_KEEP:
                break
        if kept:
            parts, done = kept, d
    return np.array(parts) if done else np.zeros((0, mm.n))


def twin_triples(model, tol: float = 1e-6, seed: int = 0) -> list[int]:
    """The roll-pitch-roll triples of a :class:`~visarm_core.model.RobotModel`: each ``i``
    (0-based) whose flip ``(q_i + pi, -q_{i+1}, q_{i+2} + pi)`` leaves the child link of joint
    ``i + 2`` (and so every link after it) where it was, to ``tol`` [m, and rotation entries],
    at a generic pose. Only a plate on the child link of joint ``i`` or ``i + 1`` tells such a
    pose from its twin (:func:`twin_deciders`)."""
    spec, n = model.spec, model.n
    q = np.random.default_rng(seed).uniform(-1.0, 1.0, n)  # generic: no joint at zero
    out = []
    for i in range(n - 2):
        if any(spec.joint_types[j] != "revolute" for j in (i, i + 1, i + 2)):
            continue
        x = q.copy()
        x[i], x[i + 1], x[i + 2] = x[i] + np.pi, -x[i + 1], x[i + 2] + np.pi
        a, b = (model.frame_pose(v, spec.link_names[i + 2]) for v in (q, x))
        if np.abs(a - b).max() < tol:
            out.append(i)
    return out


def twin_deciders(mm: MarkerModel, triples: list[int]) -> np.ndarray:
    """Triples x plates (``mm.ids`` order): the plates whose view decides each twin (those on
    the child links of joints ``i`` and ``i + 1``; ``mm.depends`` counts joints from 1)."""
    dep = np.array([mm.depends[m] for m in mm.ids])
    return np.array([(dep == i + 1) | (dep == i + 2) for i in triples], bool).reshape(
        len(triples), len(mm.ids)
    )


def twin_closure(
    qs: list[np.ndarray],
    lower: np.ndarray,
    upper: np.ndarray,
    triples: list[int] | None,
    distinct_rad: float,
    limit: int = 64,
) -> list[np.ndarray]:
    """The poses :func:`flips` reaches from ``qs`` [rad], flip after flip (two triples sharing
    a joint make twins no single flip reaches), each more than ``distinct_rad`` from the others
    and from ``qs``; at most ``limit``."""
    seen, out, frontier = [np.asarray(q, float) for q in qs], [], list(qs)
    while frontier and len(out) < limit:
        new = []
        for q in frontier:
            for x in flips(q, lower, upper, triples):
                if _distinct(x, seen, distinct_rad):
                    seen.append(x)
                    new.append(x)
        out += new
        frontier = new
    return out[:limit]


def _distinct(q: np.ndarray, others, distinct_rad: float) -> bool:
    """Whether ``q`` [rad] is more than ``distinct_rad`` from each of ``others`` on some
    joint: a different pose."""
    return all(np.abs(q - y).max() > distinct_rad for y in others)


def _wrap_into(x: float, lo: float, hi: float) -> float | None:
    """``x`` [rad] moved by a multiple of 2 pi into ``[lo, hi]``, or None."""
    for k in (0, -1, 1):
        y = x + 2 * np.pi * k
        if lo <= y <= hi:
            return y
    return None


def flips(
    q: np.ndarray, lower: np.ndarray, upper: np.ndarray, triples: list[int] | None = None
) -> list[np.ndarray]:
    """The poses a roll-pitch-roll flip of ``q`` reaches within the limits: for joints
    ``(i, i+1, i+2)``, ``(q_i + pi, -q_{i+1}, q_{i+2} + pi)`` (the links from ``i + 2`` on stay
    where they were when the axes of ``i`` and ``i + 2`` meet on that of ``i + 1``, as on the
    iiwa, the Panda, most 6- and 7-axis arms), singly and in pairs; ``triples``: the ``i`` to
    flip (:func:`twin_triples`; None: every one, whose twins on an arm without that structure
    simply fit worse)."""
    n = len(q)
    singles = []
    for i in range(n - 2) if triples is None else triples:
        a = _wrap_into(q[i] + np.pi, lower[i], upper[i])
        c = _wrap_into(q[i + 2] + np.pi, lower[i + 2], upper[i + 2])
        if a is None or c is None or not lower[i + 1] <= -q[i + 1] <= upper[i + 1]:
            continue
        singles.append({i: a, i + 1: -q[i + 1], i + 2: c})
    out = []
    for k, f in enumerate(singles):
        out.append(f)
        for g in singles[k + 1 :]:
            if not set(f) & set(g):
                out.append({**f, **g})
    res = []
    for f in out:
        x = np.array(q, float)
        for j, v in f.items():
            x[j] = v
        res.append(x)
    return res
