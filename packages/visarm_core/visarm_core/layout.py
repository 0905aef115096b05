"""Marker layouts for any view: candidate plates around every link, their predicted
information, and the greedy choice of the plates that serve the worst-observed joint.

The prediction is the Fisher information of the corner observations, with
what a real camera would see accounted for: a plate counts in a view only
when its four corners are in the image, it faces the camera (viewing angle
below ``max_view_deg``), its black square spans at least ``min_side_px``
and no ray from the camera to its corners or centre hits the robot (self
occlusion, PyBullet ray tests on the collision geometry) or a surface.
Corner noise grows as the marker shrinks in the image (an edge fit averages
along the edge) and as it turns away (the estimator's own viewing-angle
weight): ``sigma = corner_std_px * (ref_side_px / side)^2 / cos^2``; a plate's residual
placement error (what the bundle adjustment leaves of a plate glued off its nominal pose,
``placement_std_mm`` / ``placement_std_deg``) moves its four corners together and is
marginalised out of each plate's information. The imaging defaults are measured on this
tracker (EGL renders, 2 px pixel noise, 8 cm markers at 1.5-4 m and 0-80 deg): detected down
to ~8 px of foreshortened side, none beyond ~65-70 deg, corner error 0.01-0.05 px facing the
camera at ~20 px and ~1 px at 60-70 deg.

Candidates stand off the *real* link geometry: around each link's principal
axis (from ray hits on its collision shape) a ring of plates at one or two
stations, each lifted ``standoff_m`` above the highest point of the link
under its whole footprint, so the link never pierces it.

ROS-free; positions [m], angles [rad], pixels [px].
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pybullet as pb

from . import markers as mk
from .camera import PinholeCamera
from .cold_start import twin_deciders, twin_triples
from .estimation import (
    REFINE_PIXEL_STD,
    MarkerModel,
    camera_pose_jacobian,
    point_step_jacobian,
    project,
)
from .model import RobotModel
from .robots import deg_to_q, q_to_deg
from .scenario import CameraConfig, MarkerConfig, Scenario
from .transforms import rpy_from_R

RAY_BATCH = 16000  # PyBullet's rayTestBatch limit is 16384 rays per call


@dataclass
class ViewModel:
    """What a camera needs to see a plate (see the module docstring)."""

    max_view_deg: float = 65.0
    min_side_px: float = 8.0
    margin_px: float = 4.0
    corner_std_px: float = 0.03
    ref_side_px: float = 20.0
    placement_std_mm: float = (
        0.35  # a plate's placement error left after the bundle adjustment [mm]
    )
    placement_std_deg: float = 0.5  # ... and its orientation error [deg]
    prior_deg: float = (
        10.0  # a joint no plate observes predicts this 1-sigma (capped, not infinite)
    )
    # A layout's prediction (not the greedy's ranking) follows the calibration itself: each
    # plate is mounted off its nominal pose by these (per axis) [mm] / [deg], the extrinsics and
    # placements are bundle-adjusted over the home views and moving frames, and what that leaves
    # biases every estimate (see InfoTable.calibration_bias).
    mount_std_mm: float = 1.2  # 2 mm off in any direction
    mount_std_deg: float = 0.5


@dataclass
class Candidate:
    """One possible plate: ``link``, pose ``T`` in the link frame, black-square side ``size_m``."""

    link: str
    T: np.ndarray
    size_m: float
    station: int = 0
    angle: int = 0

    def as_marker(self, marker_id: int, digits: int | None = 4) -> MarkerConfig:
        """This plate as a scenario marker (rounded to ``digits``, as a layout file keeps it;
        None: exact)."""

        def r(x):
            return float(x) if digits is None else round(float(x), digits)

        return MarkerConfig(
            id=int(marker_id),
            link=self.link,
            size_m=r(self.size_m),
            xyz=[r(x) for x in self.T[:3, 3]],
            rpy=[r(x) for x in rpy_from_R(self.T[:3, :3])],
        )


@dataclass
class Prediction:
    """Predicted per-joint 1-sigma [rad or m] per camera (RMS over poses), and visibility
    counts."""

    sigma: np.ndarray  # cameras x joints
    home_visible: np.ndarray  # cameras: plates each camera sees at home
    visible_frac: np.ndarray  # cameras: fraction of poses with >= 2 plates seen
    cameras: list[str] = field(default_factory=list)
    #: cameras: fraction of poses where the view tells every kinematic twin from the pose (a
    #: plate seen on a link a roll-pitch-roll flip moves; what a cold start needs)
    decided_frac: np.ndarray | None = None

    def worst(self) -> np.ndarray:
        """Per joint, the worst camera's sigma."""
        return self.sigma.max(0)


# ---------------------------------------------------------------- geometry
def _ray_hits(cid: int, body: int, a: np.ndarray, b: np.ndarray) -> list:
    out = []
    for k in range(0, len(a), RAY_BATCH):
        out += pb.rayTestBatch(
            a[k : k + RAY_BATCH].tolist(), b[k : k + RAY_BATCH].tolist(), physicsClientId=cid
        )
    return out


def link_surface(world, link: str, n_rays: int = 600, seed: int = 0) -> np.ndarray:
    """Points [m] on ``link``'s collision surface in the link frame (ray hits from a sphere around
    it)."""
    idx = world.link_index[link]
    try:
        lo, hi = pb.getAABB(world.robot, idx, physicsClientId=world.cid)
    except pb.error:
        return np.zeros((0, 3))
    lo, hi = np.asarray(lo), np.asarray(hi)
    if np.any(hi - lo < 1e-6) or np.linalg.norm(hi - lo) > 50:
        return np.zeros((0, 3))
    c, r = (lo + hi) / 2, np.linalg.norm(hi - lo) / 2 + 0.05
    d = np.random.default_rng(seed).normal(size=(n_rays, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    # rays from a sphere around the link to points scattered inside its box
    tgt = lo + np.random.default_rng(seed + 1).uniform(size=(n_rays, 3)) * (hi - lo)
    hits = _ray_hits(world.cid, world.robot, c + r * d, tgt)
    pts = np.array([h[3] for h in hits if h[0] == world.robot and h[1] == idx]).reshape(-1, 3)
    T = world.link_pose(link)
    return (pts - T[:3, 3]) @ T[:3, :3]


def _parent_axis(world, link: str) -> np.ndarray | None:
    """The axis (link frame) of the joint that moves ``link`` (None for a fixed link; the root
    link's z axis, the one it stands on, for the root)."""
    idx = world.link_index[link]
    if idx < 0:
        return np.array([0.0, 0.0, 1.0])
    info = pb.getJointInfo(world.robot, idx, physicsClientId=world.cid)
    if info[2] == pb.JOINT_FIXED:
        return None
    ax = np.asarray(info[13], float)
    return ax / np.linalg.norm(ax) if np.linalg.norm(ax) > 0 else None


def link_candidates(
    world,
    link: str,
    size_m: float,
    dict_name: str,
    ring: int = 8,
    standoffs=(0.015, 0.06, 0.12),
    tilts_deg=(0.0, 35.0, -35.0),
    axial_tilts_deg=(70.0, -70.0),
) -> list[Candidate]:
    """Rings of ``ring`` plates around the link's long axis (its joint's axis for a squat link), at
    one station (two on a link longer than three plates), facing out of the axis or tilted by
    ``tilts_deg`` toward either end (seen from above or below), each standing off the geometry
    under its whole footprint by each of ``standoffs`` [m] (a collar, or brackets: lever arm).

    ``axial_tilts_deg``: plates facing nearly along the axis (a flange ring seen by a camera
    looking down the link, where the collar's plates are edge-on), on radial brackets that clear
    the link's outline by each of ``standoffs``; one with other geometry in front of it within
    0.3 m at home is left out."""
    pts = link_surface(world, link)
    if len(pts) < 30:
        return []
    c = pts.mean(0)
    w, V = np.linalg.eigh(np.cov((pts - c).T))
    a = V[:, 2]
    jax = _parent_axis(world, link)
    if w[2] < 1.5 * w[1] and jax is not None:  # no clear long axis: ring around the joint axis
        a = jax
    s_ax = (pts - c) @ a
    side = size_m * mk.plate_scale(dict_name)
    length = s_ax.max() - s_ax.min()
    stations = [0.0] if length < 3 * side else [-length / 4, length / 4]
    ref = np.cross(a, [1.0, 0, 0] if abs(a[0]) < 0.9 else [0, 1.0, 0])
    ref /= np.linalg.norm(ref)
    T_link = world.link_pose(link)
    idx = world.link_index[link]
    out = []
    g = np.linspace(-side / 2, side / 2, 5)
    for si, st in enumerate(stations):
        o = c + (st + (s_ax.max() + s_ax.min()) / 2) * a
        for k, tilt in ((k, t) for t in tilts_deg for k in range(ring)):
            n0, n, x, y = _plate_axes(a, ref, 2 * np.pi * k / ring, tilt)
            far = 1.0
            foot = np.array([o + u * x + v * y for u in g for v in g])
            A = (foot + far * n) @ T_link[:3, :3].T + T_link[:3, 3]
            B = (foot - 0.05 * n) @ T_link[:3, :3].T + T_link[:3, 3]
            hits = _ray_hits(world.cid, world.robot, A, B)
            hh = [far * (1 - h[2]) for h in hits if h[0] == world.robot and h[1] == idx]
            if len(hh) < 5:  # nothing of this link under the plate
                continue
            # other geometry under the footprint at home (a neighbouring link) lifts it too
            hh += [
                far * (1 - h[2])
                for h in hits
                if h[0] == world.robot and h[1] != idx and far * (1 - h[2]) < 0.3
            ]
            for so in standoffs:
                T = np.eye(4)
                T[:3, 0], T[:3, 1], T[:3, 2] = x, y, n
                T[:3, 3] = o + (max(hh) + so) * n
                out.append(Candidate(link, T, size_m, si, k))
        if si == 0 and axial_tilts_deg:
            out += _axial_candidates(
                world, link, pts, o, a, ref, size_m, side, ring, standoffs, axial_tilts_deg
            )
    return out


def _plate_axes(a: np.ndarray, ref: np.ndarray, th: float, tilt_deg: float):
    """Radial direction ``n0`` at ring angle ``th`` [rad] around axis ``a``, and the plate's frame
    (normal ``n`` tilted ``tilt_deg`` from ``n0`` toward ``a``; ``x`` in the axial plane)."""
    n0 = np.cos(th) * ref + np.sin(th) * np.cross(a, ref)
    t = np.radians(tilt_deg)
    n = np.cos(t) * n0 + np.sin(t) * a
    x = np.cos(t) * a - np.sin(t) * n0
    return n0, n, x, np.cross(n, x)


def _axial_candidates(
    world, link, pts, o, a, ref, size_m, side, ring, standoffs, tilts_deg
) -> list[Candidate]:
    """Plates facing nearly along the link's axis on radial brackets (see
    :func:`link_candidates`)."""
    T_link = world.link_pose(link)
    idx = world.link_index[link]
    g = np.linspace(-side / 2, side / 2, 5)
    out = []
    for k, tilt in ((k, t) for t in tilts_deg for k in range(ring)):
        n0, n, x, y = _plate_axes(a, ref, 2 * np.pi * k / ring, tilt)
        reach = float(np.max((pts - o) @ n0))  # the link's outline in this direction
        for so in standoffs:
            ctr = o + (reach + side / 2 * abs(np.sin(np.radians(tilt))) + so) * n0
            foot = np.array([ctr + u * x + v * y for u in g for v in g])
            A = (foot + 1.0 * n) @ T_link[:3, :3].T + T_link[:3, 3]
            B = (foot - 0.05 * n) @ T_link[:3, :3].T + T_link[:3, 3]
            hits = [
                (h[1], 1.05 * (1 - h[2]) - 0.05)  # height above the footprint [m]
                for h in _ray_hits(world.cid, world.robot, A, B)
                if h[0] == world.robot
            ]
            if any(lk != idx and d < 0.3 for lk, d in hits):
                continue  # a neighbouring link in front of it
            lift = max([d for lk, d in hits if lk == idx] + [0.0])  # its own link under it
            T = np.eye(4)
            T[:3, 0], T[:3, 1], T[:3, 2] = x, y, n
            T[:3, 3] = ctr + (lift + 0.005) * n
            out.append(Candidate(link, T, size_m, 0, k))
    return out


def plates_overlap(
    a: Candidate, b: Candidate, gap_m: float = 0.005, dict_name: str = "DICT_4X4_50"
) -> bool:
    """Whether two plates (quiet zones included) on one link intersect or touch within
    ``gap_m``."""
    if a.link != b.link:
        return False
    for p, q in ((a, b), (b, a)):
        h = p.size_m * mk.plate_scale(dict_name) / 2
        g = np.linspace(-h, h, 7)
        pts = np.array([p.T[:3, 3] + u * p.T[:3, 0] + v * p.T[:3, 1] for u in g for v in g])
        loc = (pts - q.T[:3, 3]) @ q.T[:3, :3]
        hq = q.size_m * mk.plate_scale(dict_name) / 2 + gap_m
        if np.any(
            (np.abs(loc[:, 2]) < gap_m) & (np.abs(loc[:, 0]) < hq) & (np.abs(loc[:, 1]) < hq)
        ):
            return True
        # one in front of the other (stacked): the footprint of p covers q's centre within 10 cm
        c = (q.T[:3, 3] - p.T[:3, 3]) @ p.T[:3, :3]
        if (
            abs(c[0]) < 2 * h
            and abs(c[1]) < 2 * h
            and abs(c[2]) < 0.1
            and p.T[:3, 2] @ q.T[:3, 2] > 0.5
        ):
            return True
    return False


def candidates(
    world,
    size_m: float,
    dict_name: str,
    links=None,
    ring: int = 8,
    standoffs=(0.015, 0.06, 0.12),
    tilts_deg=(0.0, 35.0, -35.0),
) -> list[Candidate]:
    """Candidates on every moving link of the robot (or on ``links``)."""
    spec = world.spec
    if links is None:
        links = [
            lk
            for lk in spec.links
            if lk not in ("base", spec.base_link)
            and world.link_index.get(lk, -1) >= 0
            and not _fixed_to_root(world, lk)
        ]
    out = []
    for lk in links:
        out += link_candidates(world, lk, size_m, dict_name, ring, standoffs, tilts_deg)
    return out


def base_plates(
    world, count: int, size_m: float, dict_name: str, first_id: int, tilt_deg: float = 35.0
) -> list[MarkerConfig]:
    """``count`` plates in a ring around the robot's base link, tilted ``tilt_deg`` up toward
    the arm (cameras look down at a cell), on the link's surface: what gives every camera its
    extrinsic from any arm pose (a cold start). Ids from ``first_id``."""
    link = world.spec.base_link
    cands = link_candidates(
        world,
        link,
        size_m,
        dict_name,
        ring=count,
        standoffs=(0.015,),
        tilts_deg=(tilt_deg, -tilt_deg),
        axial_tilts_deg=(),
    )
    T_link = world.link_pose(link)
    up = [c for c in cands if (T_link[:3, :3] @ c.T[:3, 2])[2] > 0]  # facing up
    if not up:
        raise ValueError(f"no room for a plate on the base link '{link}'")
    picked = {c.angle: c for c in up}
    return [c.as_marker(first_id + k) for k, c in enumerate(picked.values())][:count]


def floor_plates(
    world,
    count: int,
    size_m: float,
    first_id: int,
    tilt_deg: float = 20.0,
    radius_m: float | None = None,
) -> list[MarkerConfig]:
    """``count`` plates (link ``base``) in a ring on the plane the robot's base stands on (z = 0
    of its base frame: the cell's floor or the pedestal), ``radius_m`` [m] from the base's axis
    (None: the diagonal of the base's largest half-extent, its height included, plus 1.5 plate
    sides: clear of its footprint), each tilted ``tilt_deg`` [deg] up
    away from the arm. The arm's own links hide the plates on its base from many views at many
    poses; the floor around it stays in view of any camera looking at the arm, so this is the
    ring that gives every camera its extrinsic at any pose (a cold start). Ids from
    ``first_id``."""
    if radius_m is None:
        lo, hi = (np.asarray(v) for v in pb.getAABB(world.robot, -1, physicsClientId=world.cid))
        T = world.link_pose("base")
        ext = np.abs(lo - T[:3, 3]).max(), np.abs(hi - T[:3, 3]).max()
        radius_m = float(np.hypot(max(ext), max(ext)) + 1.5 * size_m)
    t = np.radians(tilt_deg)
    out = []
    for k in range(count):
        a = 2 * np.pi * (k + 0.5) / count
        n = np.array([np.cos(a) * np.sin(t), np.sin(a) * np.sin(t), np.cos(t)])
        x = np.array([-np.sin(a), np.cos(a), 0.0])  # along the ring
        R = np.column_stack([x, np.cross(n, x), n])
        out.append(
            MarkerConfig(
                id=first_id + k,
                link="base",
                size_m=round(float(size_m), 4),
                xyz=[
                    round(float(v), 4) for v in (radius_m * np.cos(a), radius_m * np.sin(a), 0.01)
                ],
                rpy=[round(float(v), 4) for v in rpy_from_R(R)],
            )
        )
    return out


def _fixed_to_root(world, link: str) -> bool:
    """A link that does not move with any joint (fixed to the base)."""
    q0 = np.array(
        [pb.getJointState(world.robot, j, physicsClientId=world.cid)[0] for j in world.joints]
    )
    T0 = world.link_pose(link)
    world.set_joint_positions(q0 + 0.3)
    moved = np.abs(world.link_pose(link) - T0).max() > 1e-6
    world.set_joint_positions(q0)
    return not moved


# ---------------------------------------------------------------- cameras and poses
def shell_cameras(
    model: RobotModel,
    q_home: np.ndarray,
    count: int,
    seed: int,
    r_min: float = 1.4,
    r_max: float = 2.5,
    elev_deg: tuple[float, float] = (-10.0, 75.0),
    fov_deg: float = 60.0,
    width: int = 640,
    height: int = 480,
    poses=None,
    rate_hz: float = 30.0,
) -> list[dict]:
    """``count`` seeded random cameras on a shell ``r_min``..``r_max`` [m] around the base, looking
    at the arm (a point near its centre); a pose is rejected only when the arm is out of frame
    (a link origin at home, or at any of ``poses``, outside the image)."""
    rng = np.random.default_rng(seed)
    qs = [q_home] + list(poses if poses is not None else [])
    pts = np.array(
        [model.frame_pose(q, lk)[:3, 3] for q in qs for lk in model.spec.link_names]
        + [model.frame_pose(q, model.spec.ee_link)[:3, 3] for q in qs]
    )
    centre = (pts.min(0) + pts.max(0)) / 2
    out = []
    tries = 0
    while len(out) < count:
        tries += 1
        if tries > 200 * count:
            raise ValueError("could not place cameras on the shell with the arm in frame")
        az = rng.uniform(-np.pi, np.pi)
        el = np.radians(rng.uniform(*elev_deg))
        r = rng.uniform(r_min, r_max)
        pos = r * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        look = centre + rng.normal(scale=0.05, size=3)
        cam = CameraConfig(
            name=f"cam{len(out)}",
            position=pos.round(4).tolist(),
            look_at=look.round(4).tolist(),
            width=width,
            height=height,
            fov_deg=fov_deg,
            rate_hz=rate_hz,
        )
        pc = PinholeCamera.from_scenario(cam)
        Tcw = np.linalg.inv(pc.T_world_cam)
        z = pts @ Tcw[:3, 2] + Tcw[2, 3]
        uv = pc.project(pts)
        if np.all(z > 0.1) and np.all((uv >= 0) & (uv <= [width - 1, height - 1])):
            out.append(cam)
    return out


def trajectory_poses(
    scenario: Scenario, count: int, model: RobotModel | None = None, accelerations: bool = False
):
    """``count`` poses [rad] along the scenario's reference, evenly in time (home first); with
    ``accelerations`` also the reference's joint accelerations there [rad/s^2] (finite
    differences)."""
    from .trajectory import make_trajectory

    traj = make_trajectory(scenario, model)
    ts = np.linspace(0.0, scenario.duration_s, count)
    q = np.array([traj.sample(t)[0] for t in ts])
    if not accelerations:
        return q
    h = 1e-3
    a = np.array(
        [
            (traj.sample(t + h)[1] - traj.sample(max(t - h, 0.0))[1]) / (t + h - max(t - h, 0.0))
            for t in ts
        ]
    )
    return q, a


def random_poses(spec, home_deg, count: int, spread_deg: float, seed: int) -> np.ndarray:
    """``count`` poses uniformly within ``spread_deg`` of home (clipped to the limits; home
    first)."""
    rng = np.random.default_rng(seed)
    h = deg_to_q(spec, home_deg)
    span = deg_to_q(spec, np.full(spec.n, spread_deg))
    qs = [h] + [
        np.clip(h + rng.uniform(-span, span), spec.lower, spec.upper) for _ in range(count - 1)
    ]
    return np.array(qs)


# ---------------------------------------------------------------- information
def _square_targets(T: np.ndarray, size_m: np.ndarray) -> np.ndarray:
    """K x 5 x 3: the four corners and the centre of each plate's black square (K x 4 x 4 world
    poses, sides ``size_m`` [m]), 2 mm in front of it (what a ray must reach to see it)."""
    loc = 0.5 * np.array([[-1, 1], [1, 1], [1, -1], [-1, -1], [0, 0]], float)  # 5 x 2
    u = loc[None, :, :1] * size_m[:, None, None]  # K x 5 x 1
    v = loc[None, :, 1:] * size_m[:, None, None]
    R, o = T[:, None, :3, :3], T[:, None, :3, 3]
    return o + u * R[..., 0] + v * R[..., 1] + 0.002 * R[..., 2]


class InfoTable:
    """Per (camera, pose, plate): whether it is seen and its corners' information matrix (n x n).

    Args:
        world: a :class:`~visarm_core.sim_world.World` of the scenario (for the ray tests).
        plates: the plates (candidates, or a layout as candidates).
        cameras: validated camera dicts; poses: joint configurations [rad], home first.
    """

    def __init__(
        self,
        world,
        plates: list[Candidate],
        cameras: list[CameraConfig],
        poses: np.ndarray,
        vm: ViewModel | None = None,
        dict_name: str = "DICT_4X4_50",
        accels: np.ndarray | None = None,
        frame_dt: float = 1 / 30,
        accel_std: float | None = None,
        jacobians: bool = False,
        pose_times: np.ndarray | None = None,
    ):
        self.vm = vm or ViewModel()
        spec = world.spec
        model = RobotModel(spec)
        n, K_, C, P = spec.n, len(plates), len(cameras), len(poses)
        mm = MarkerModel(model, [c.as_marker(k, digits=None) for k, c in enumerate(plates)])
        ids = list(range(K_))
        self.deciders = twin_deciders(mm, twin_triples(model))  # twins x plates
        self.cams = [PinholeCamera.from_scenario(c) for c in cameras]
        self.names = [c.name for c in cameras]
        self.seen = np.zeros((C, P, K_), bool)
        self.A = np.zeros((C, P, K_, n, n))
        self.G = np.zeros((C, P, K_, n, 6))  # how each plate's placement error moves the estimate
        # per (camera, pose): {plate: (d uv / d q, d extrinsic, d placement; corner sigma)}
        self.jac = [[{} for _ in range(P)] for _ in range(C)] if jacobians else None
        # for the plates' occlusion of one another (which depends on the plates chosen)
        self.blocked = np.zeros((C, P, K_), bool)
        self.eyes = np.array([cam.T_world_cam[:3, 3] for cam in self.cams]).reshape(C, 3)
        self.plate_world = np.zeros((P, K_, 4, 4))
        self.plate_half = np.array([c.size_m * mk.plate_scale(dict_name) / 2 for c in plates])
        self.targets = np.zeros((P, K_, 5, 3))
        self.placement_var = np.r_[
            np.full(3, (self.vm.placement_std_mm / 1000) ** 2),
            np.full(3, np.radians(self.vm.placement_std_deg) ** 2),
        ]
        surfaces = set(world.surfaces)
        cos_min = np.cos(np.radians(self.vm.max_view_deg))
        T_wb = world.T_world_base
        for p, q in enumerate(poses):
            world.set_joint_positions(q)
            P3, J3 = mm.corners_and_jacobian(q, ids)  # 4K x 3 (base frame), 4K x 3 x n
            poses_m = mm.marker_poses(q, ids)
            ctr = np.array([T_wb @ poses_m[k] for k in ids])  # K x 4 x 4 world
            self.plate_world[p] = ctr
            self.targets[p] = _square_targets(ctr, np.array([c.size_m for c in plates]))
            for c, cam in enumerate(self.cams):
                T_cb = np.linalg.inv(cam.T_world_cam) @ T_wb
                eye = cam.T_world_cam[:3, 3]
                uv, D = project(cam.K, T_cb, P3)
                pc = P3 @ T_cb[:3, :3].T + T_cb[:3, 3]
                uv4, z4 = uv.reshape(K_, 4, 2), pc[:, 2].reshape(K_, 4)
                inimg = np.all(
                    (z4 > cam.near)
                    & (uv4[..., 0] >= self.vm.margin_px)
                    & (uv4[..., 0] <= cam.width - 1 - self.vm.margin_px)
                    & (uv4[..., 1] >= self.vm.margin_px)
                    & (uv4[..., 1] <= cam.height - 1 - self.vm.margin_px),
                    1,
                )
                to_cam = eye - ctr[:, :3, 3]
                dist = np.linalg.norm(to_cam, axis=1)
                cos = np.einsum("ki,ki->k", ctr[:, :3, 2], to_cam) / dist
                side = np.min(np.linalg.norm(uv4 - np.roll(uv4, 1, axis=1), axis=2), 1)
                ok = inimg & (cos > cos_min) & (side >= self.vm.min_side_px)
                cand = np.flatnonzero(ok)
                if len(cand):
                    # Occlusion: camera -> the 4 corners of the black square and its centre, 2 mm
                    # in front. The black square: ArUco needs it (and a rim of white), not the
                    # whole plate.
                    tgts = self.targets[p, cand].reshape(-1, 3)
                    hits = _ray_hits(
                        world.cid, world.robot, np.repeat(eye[None], len(tgts), 0), tgts
                    )
                    blocked = np.array(
                        [h[0] == world.robot or h[0] in surfaces for h in hits]
                    ).reshape(-1, 5)
                    ok[cand] = ~blocked.any(1)
                self.seen[c, p] = ok
                for k in np.flatnonzero(ok):
                    sl = slice(4 * k, 4 * k + 4)
                    J = np.einsum("kij,kjn->kin", D[sl], J3[sl]).reshape(8, n)
                    sig = (
                        self.vm.corner_std_px
                        * (self.vm.ref_side_px / side[k]) ** 2
                        / max(cos[k], 0.05) ** 2
                    )
                    # the plate's residual placement error moves its 4 corners together, the same
                    # in every frame: a bias the filter does not average out (see _pred)
                    R = poses_m[k][:3, :3]
                    cl = mm.corners_marker[k]
                    dv = np.einsum("kij,jl->kil", D[sl], R)  # 4 x 2 x 3
                    Jm = point_step_jacobian(dv, cl).reshape(8, 6)
                    self.A[c, p, k] = J.T @ J / sig**2
                    self.G[c, p, k] = J.T @ Jm / sig**2
                    if self.jac is not None:
                        Je = camera_pose_jacobian(cam.K, T_cb, P3[sl])[2]
                        self.jac[c][p][int(k)] = (J, Je, Jm, sig)
        self.prior = np.eye(n) / np.radians(self.vm.prior_deg) ** 2
        self.n, self.P = n, P
        self.poses = np.asarray(poses, float)
        self.pose_times = None if pose_times is None else np.asarray(pose_times, float)
        self.accels = (
            np.zeros_like(self.poses) if accels is None else np.abs(np.asarray(accels, float))
        )
        if accel_std is None:
            from .pipeline import PipelineParams

            accel_std = PipelineParams().accel_std
        self.frame_dt, self.accel_std = float(frame_dt), float(accel_std)

    def occluded_by(self, j: int, among=None) -> np.ndarray:
        """Cameras x poses x plates (all, or the indices ``among``): the plates whose black
        square plate ``j`` (its whole face, quiet zone included) hides from the camera (its
        centre, or two of its corners)."""
        among = np.arange(self.seen.shape[2]) if among is None else np.asarray(among, int)
        C, P, K_ = self.seen.shape[0], self.seen.shape[1], len(among)
        targets = self.targets[:, among]
        T = self.plate_world[:, j]  # P x 4 x 4
        c, x, y, nrm = T[:, :3, 3], T[:, :3, 0], T[:, :3, 1], T[:, :3, 2]
        h = self.plate_half[j]
        out = np.zeros((C, P, K_), bool)
        for ci, e in enumerate(self.eyes):
            d = targets - e  # P x K x 5 x 3: camera -> target
            den = np.einsum("pkvi,pi->pkv", d, nrm)
            num = np.einsum("pi,pi->p", c - e, nrm)[:, None, None]
            with np.errstate(divide="ignore", invalid="ignore"):
                s_ = num / den
            hit = (s_ > 0) & (s_ < 1)
            pt = e + np.nan_to_num(s_)[..., None] * d - c[:, None, None]
            inside = (np.abs(np.einsum("pkvi,pi->pkv", pt, x)) < h) & (
                np.abs(np.einsum("pkvi,pi->pkv", pt, y)) < h
            )
            hid = hit & inside
            # a white rim over one corner still lets the tracker find the square: the centre or
            # two corners behind the plate hide it
            out[ci] = hid[..., 4] | (hid[..., :4].sum(2) >= 2)
        out[:, :, among == j] = False
        return out & self.seen[:, :, among]

    def block(self, j: int) -> np.ndarray:
        """Plate ``j`` is on the arm: the views it hides from now on (cameras x poses x plates,
        the newly hidden ones)."""
        new = self.occluded_by(j) & ~self.blocked
        self.blocked |= new
        return new

    def info(self, k: int) -> np.ndarray:
        """Cameras x poses x n x n: plate ``k``'s information where no chosen plate hides it."""
        return self.A[:, :, k] * ~self.blocked[:, :, k, None, None]

    def bias(self, chosen, together: bool = False) -> np.ndarray:
        """Cameras x poses x n x n (one "camera" ``together``): ``sum_k G_k Sm G_k^T`` over the
        plates' placement errors (covariance ``Sm`` each, independent between plates, the same
        plate seen by several cameras together), where no chosen plate hides them."""
        chosen = list(chosen)
        G = self.G[:, :, chosen] * ~self.blocked[:, :, chosen, None, None]
        if together:
            G = G.sum(0, keepdims=True)
        return np.einsum("cpkia,a,cpkja->cpij", G, self.placement_var, G)

    def calibration_bias(self, chosen, cams) -> np.ndarray:
        """Poses x joints: the variance [rad^2] of the bias a run's calibration leaves in the
        estimates of the cameras ``cams`` together (needs ``jacobians``).

        The calibration as the estimator runs it: every camera's extrinsic is fitted to the
        ``calibration_frames`` home views (the arm at its known home: the table's first pose)
        with the plates where the layout says, while they are really mounted off by
        ``mount_std_mm`` / ``mount_std_deg``; then extrinsics and placements are bundle-adjusted
        over the home views and the first 10, 20, ... ``refine_frames`` frames after them (the
        table's poses in that time, from ``pose_times`` [s]; joints unknown; all its poses
        without times), the placements under the estimator's prior (``marker_std_mm`` /
        ``marker_std_deg``). What each stage gets wrong is seen through the estimate (least
        squares over the plates seen there) of the poses until the next stage."""
        from .pipeline import PipelineParams

        pp = PipelineParams()
        chosen, cams = list(chosen), list(cams)
        n, P, dt = self.n, self.P, self.frame_dt
        col = {k: 6 * len(cams) + 6 * i for i, k in enumerate(chosen)}
        nem = 6 * len(cams) + 6 * len(chosen)
        t0 = pp.calibration_frames * dt
        R = int(pp.refine_frames)
        if self.pose_times is None:
            stages = [(-np.inf, list(range(1, P)), R)]
        else:
            tt = self.pose_times
            ends = sorted({min(R, 10 * 2**k) for k in range(12)}) if R > 0 else []
            stages = [(-np.inf, [], 0)] + [
                (t0 + e * dt, [p for p in range(1, P) if t0 - 1e-9 <= tt[p] < t0 + e * dt], e)
                for e in ends
            ]
        Es = [self._calibration_error(chosen, cams, col, nem, mv, fr, pp) for _, mv, fr in stages]
        out = np.zeros((P, n))
        for p in range(P):
            t = np.inf if self.pose_times is None else self.pose_times[p]
            E = Es[max(i for i, st in enumerate(stages) if st[0] <= t + 1e-9)]
            Hq = self.prior.copy()
            M = np.zeros((n, nem))
            for ci, c in enumerate(cams):
                for k, (Jq, Je, Jm, sig) in self.jac[c][p].items():
                    if k not in col or not self.seen[c, p, k]:
                        continue
                    # the estimator's weight of the plate's corners: with placement_in_update
                    # its placement error, what the calibration left of it, shared by its 8
                    # coordinates (a plate the others contradict counts less), else 1 / sig^2
                    if pp.placement_in_update:
                        m = slice(col[k], col[k] + 6)
                        W = np.linalg.inv(sig**2 * np.eye(len(Jq)) + Jm @ E[m, m] @ Jm.T)
                    else:
                        W = np.eye(len(Jq)) / sig**2
                    JqW = Jq.T @ W
                    Hq += JqW @ Jq
                    M[:, 6 * ci : 6 * ci + 6] += JqW @ Je
                    M[:, col[k] : col[k] + 6] += JqW @ Jm
            M = np.linalg.solve(Hq, M)
            out[p] = np.einsum("ij,jk,ik->i", M, E, M)
        return out

    def _calibration_error(self, chosen, cams, col, nem, moving, frames, pp) -> np.ndarray:
        """Covariance of the (extrinsics, placements) errors after the home fit (``moving``
        empty) or the bundle adjustment over the home views and ``moving`` poses standing for
        ``frames`` frames (see :meth:`calibration_bias`)."""
        n = self.n
        slot = {p: i for i, p in enumerate(moving)}
        dim = nem + n * len(moving)
        # the estimator weighs every corner alike (1 px) and sees the home views once, averaged:
        # its information Hc and the noise it takes in, N (a sandwich, not Fisher)
        Hc, N = np.zeros((dim, dim)), np.zeros((dim, dim))
        w_move = float(frames) / max(len(moving), 1)
        for ci, c in enumerate(cams):
            for p in [0] + list(moving):
                for k, (Jq, Je, Jm, sig) in self.jac[c][p].items():
                    if k not in col or not self.seen[c, p, k]:
                        continue
                    cols = [np.arange(6 * ci, 6 * ci + 6), np.arange(col[k], col[k] + 6)]
                    Js = [Je, Jm]
                    if p > 0:
                        q0 = nem + n * slot[p]
                        cols.append(np.arange(q0, q0 + n))
                        Js.append(Jq)
                    idx, J = np.concatenate(cols), np.concatenate(Js, 1)
                    w = 1.0 if p == 0 else w_move
                    var = sig**2 / (pp.calibration_frames if p == 0 else 1.0)
                    Hc[np.ix_(idx, idx)] += w * J.T @ J
                    N[np.ix_(idx, idx)] += w * var * J.T @ J
        true = np.zeros(dim)
        sdt = np.r_[
            np.full(3, self.vm.mount_std_mm / 1000), np.full(3, np.radians(self.vm.mount_std_deg))
        ]
        for k in chosen:
            true[col[k] : col[k] + 6] = sdt**2
        e = np.arange(6 * len(cams))
        if not moving:  # the home fit: extrinsics only, the plates where the layout says
            Hee = Hc[np.ix_(e, e)] + 1e-9 * np.eye(len(e))
            A = np.zeros((nem, nem))
            A[np.ix_(e, e)] = np.linalg.inv(Hee)
            # e = -Hee^-1 (Hem dm + J^T noise), m = dm (est - true = -mount: same covariance)
            G = np.eye(nem)
            G[np.ix_(e, np.arange(len(e), nem))] = -np.linalg.solve(
                Hee, Hc[np.ix_(e, np.arange(len(e), nem))]
            )
            G[np.ix_(e, e)] = 0.0
            return G @ np.diag(true[:nem]) @ G.T + A @ N[:nem, :nem] @ A
        prior = np.zeros(dim)
        sd0 = np.r_[np.full(3, pp.marker_std_mm / 1000), np.full(3, np.radians(pp.marker_std_deg))]
        for k in chosen:
            prior[col[k] : col[k] + 6] = (REFINE_PIXEL_STD / sd0) ** 2
        S = np.linalg.pinv(Hc + np.diag(prior))
        # error = S (J^T noise - prior * mounting error): its covariance
        return (S @ (N + np.diag(prior**2 * true)) @ S)[:nem, :nem]

    def predict(self, chosen) -> Prediction:
        """The prediction for a set of plate indices."""
        chosen = list(chosen)
        H = (
            (self.A[:, :, chosen] * ~self.blocked[:, :, chosen, None, None]).sum(2) + self.prior
            if chosen
            else np.broadcast_to(self.prior, self.A.shape[:2] + (self.n, self.n))
        )
        if self.jac is not None:
            cb = np.array([self.calibration_bias(chosen, [c]) for c in range(len(self.cams))])
            return self._pred(H, chosen, bias_var=cb)
        return self._pred(H, chosen, self.bias(chosen))

    def _filtered(self, var: np.ndarray) -> np.ndarray:
        """Per-frame variance through the estimator's constant-velocity filter (steady state of the
        alpha-beta filter of the same noises, Kalata's tracking index): less noise, and a lag under
        the reference's acceleration ``a`` of ``a T^2 (1 - alpha) / beta``."""
        T = self.frame_dt
        sv = np.sqrt(np.maximum(var, 1e-18))
        lam = self.accel_std * T**2 / sv
        r = (4 + lam - np.sqrt(8 * lam + lam**2)) / 4
        alpha = 1 - r**2
        beta = np.maximum(2 * (2 - alpha) - 4 * np.sqrt(np.maximum(1 - alpha, 0)), 1e-9)
        lag = self.accels[None] * T**2 * (1 - alpha) / beta
        return alpha * var + lag**2

    def predict_together(self, chosen) -> np.ndarray:
        """Per-joint 1-sigma [rad] of all cameras together (RMS over the poses)."""
        chosen = list(chosen)
        A = self.A[:, :, chosen] * ~self.blocked[:, :, chosen, None, None]
        H = A.sum((0, 2))[None] + self.prior
        if self.jac is not None:
            cb = self.calibration_bias(chosen, range(len(self.cams)))[None]
            return self._pred(H, chosen, bias_var=cb).sigma[0]
        return self._pred(H, chosen, self.bias(chosen, together=True)).sigma[0]

    def _pred(self, H, chosen, B=None, bias_var=None) -> Prediction:
        """``H``: the corners' information (noise only); the placement bias from ``B``
        (:meth:`bias` of ``chosen``) or its variance ``bias_var`` (C x P x n)."""
        Hi = np.linalg.inv(H)
        noise = np.diagonal(Hi, axis1=-2, axis2=-1)  # C x P x n
        bias = np.diagonal(Hi @ B @ Hi, axis1=-2, axis2=-1) if bias_var is None else bias_var
        var = noise + bias
        # the estimator holds a joint it cannot observe (1-sigma above 5 deg) at its last observed
        # value, or at home where it starts (the poses are in time order, home first): its error
        # there is how far it moved since
        seen = var <= np.radians(5.0) ** 2
        P = var.shape[1]
        last = np.maximum.accumulate(np.where(seen, np.arange(P)[None, :, None], -1), axis=1)
        li = np.clip(last, 0, None)
        q = self.poses
        moved = q[None] - np.take_along_axis(np.broadcast_to(q[None], var.shape), li, axis=1)
        held = moved**2 + np.where(last >= 0, np.take_along_axis(var, li, axis=1), 0.0)
        filtered = self._filtered(noise) + bias
        var = np.where(seen, filtered, held)
        sigma = np.sqrt(var.mean(1))
        vis = (self.seen & ~self.blocked)[:, :, chosen]
        nseen = vis.sum(2)
        # per twin, a deciding plate seen
        decided = np.einsum("cpk,tk->cpt", vis, self.deciders[:, chosen]) > 0
        if len(sigma) != len(nseen):  # all cameras together
            nseen, decided = nseen.sum(0, keepdims=True), decided.any(0, keepdims=True)
        return Prediction(
            sigma, nseen[:, 0], (nseen >= 2).mean(1), list(self.names), decided.all(2).mean(1)
        )


def objective(
    pred: Prediction, min_home: int = 3, power: float = 2.0, twins: bool = False
) -> float:
    """Soft maximum over cameras and joints of the predicted sigma [rad], plus a penalty per
    missing home plate (a camera calibrates from the plates it sees at home), per view with
    fewer than 2 plates and, with ``twins``, per view that cannot tell the arm from a kinematic
    twin (a cold start there cannot decide)."""
    s = pred.sigma
    soft = float(np.mean(s**power) ** (1 / power))
    short = np.clip(min_home - pred.home_visible, 0, None).sum()
    undecided = float(np.sum(1 - pred.decided_frac)) if twins else 0.0
    return soft + 0.1 * float(short) + 0.05 * (float(np.sum(1 - pred.visible_frac)) + undecided)


def greedy(
    table: InfoTable,
    plates: list[Candidate],
    count: int,
    keep=(),
    progress=None,
    dict_name: str = "DICT_4X4_50",
    shortlist: int = 12,
    decide_from: int | None = None,
) -> list[list[int]]:
    """Greedy selection: the plate that lowers :func:`objective` most, ``count`` times; the
    plates after the first ``decide_from`` (None: none) also for the views that tell every
    kinematic twin apart (a cold start's plates: they would cost the first ones accuracy).

    Plates that would overlap a chosen one (:func:`plates_overlap`) are out. A plate can hide
    chosen ones from some cameras: the ``shortlist`` best by their own information are scored
    again with what they would hide taken off. Returns the chosen indices after each step
    (``steps[k]`` = the first k + 1 plates).
    """
    chosen = list(keep)
    steps = []
    for j in chosen:
        table.block(j)
    H = sum((table.info(j) for j in chosen), np.zeros_like(table.A[:, :, 0])) + table.prior
    B = table.bias(chosen)
    banned: set[int] = set()
    for j in chosen:
        banned |= {
            k
            for k in range(len(plates))
            if plates_overlap(plates[k], plates[j], dict_name=dict_name)
        }
    while len(chosen) < count:
        free = [k for k in range(len(plates)) if k not in chosen and k not in banned]
        if not free:
            break
        twins = decide_from is not None and len(chosen) >= decide_from
        first = sorted(
            (
                objective(
                    table._pred(H + table.info(k), chosen + [k], B + table.bias([k])), twins=twins
                ),
                k,
            )
            for k in free
        )
        best, best_f = None, np.inf
        for _, k in first[:shortlist]:
            Hk, Bk = H + table.info(k), B + table.bias([k])
            if chosen:
                hid = table.occluded_by(k, chosen) & ~table.blocked[:, :, chosen]
                Hk = Hk - np.einsum("cpj,cpjab->cpab", hid, table.A[:, :, chosen])
                G = table.G[:, :, chosen] * hid[..., None, None]
                Bk = Bk - np.einsum("cpkia,a,cpkja->cpij", G, table.placement_var, G)
            f = objective(table._pred(Hk, chosen + [k], Bk), twins=twins)
            if f < best_f:
                best, best_f = k, f
        hidden = table.block(best)  # it may hide plates chosen before
        for j in chosen:
            H = H - table.A[:, :, j] * hidden[:, :, j, None, None]
        chosen.append(best)
        H = H + table.info(best)
        B = table.bias(chosen)
        banned |= {k for k in free if plates_overlap(plates[k], plates[best], dict_name=dict_name)}
        steps.append(list(chosen))
        if progress:
            progress(len(chosen), best_f, plates[best])
    return steps


def layout_candidates(markers: list[MarkerConfig]) -> list[Candidate]:
    """An existing layout's markers as :class:`Candidate` plates."""
    from .transforms import make_T

    return [Candidate(m.link, make_T(m.xyz, m.rpy), m.size_m) for m in markers]


def format_sigma(spec, sigma_rad: np.ndarray) -> str:
    """Per-joint sigma in file units ([deg], [mm] prismatic), as one line."""
    return " ".join(f"{x:6.3f}" for x in q_to_deg(spec, sigma_rad))


# ---------------------------------------------------------------- a scenario's view
MIN_HOME_PLATES = 3  # a camera calibrates its extrinsic from the plates it sees at home


def predict_layout(
    scenario: Scenario,
    markers: list[MarkerConfig] | None = None,
    cameras: list[CameraConfig] | None = None,
    poses: np.ndarray | None = None,
    vm: ViewModel | None = None,
    accels: np.ndarray | None = None,
    pose_times: np.ndarray | None = None,
) -> tuple[Prediction, InfoTable]:
    """Predicted per-camera, per-joint 1-sigma of a layout (default: the scenario's) for the
    scenario's cameras (or ``cameras``) over ``poses`` (default: 16 along its reference, with
    the reference's accelerations ``accels`` [rad/s^2] at them), at ``pose_times`` [s] (for the
    calibration's moving frames, see :meth:`InfoTable.calibration_bias`)."""
    from .sim_world import World

    markers = scenario.markers if markers is None else markers
    cameras = scenario.cameras if cameras is None else cameras
    world = World(scenario)
    try:
        if poses is None:
            poses, accels = trajectory_poses(
                scenario, 16, RobotModel(world.spec), accelerations=True
            )
            pose_times = np.linspace(0.0, scenario.duration_s, 16)
        plates = layout_candidates(markers)
        table = InfoTable(
            world,
            plates,
            cameras,
            poses,
            vm,
            scenario.marker_dictionary,
            accels=accels,
            jacobians=True,
            pose_times=pose_times,
        )
    finally:
        world.close()
    for j in range(len(plates)):
        table.block(j)
    table.seen &= ~table.blocked  # what each camera sees of this layout
    return table.predict(range(len(plates))), table


def view_problems(
    scenario: Scenario, pred: Prediction, source: str = "SCENARIO.yaml", weak_deg: float = 2.0
) -> list[str]:
    """One line per problem a run would hit: a camera that cannot calibrate, a joint no camera
    observes well; each with the fix."""
    spec_name = scenario.robot
    fix = (
        f"fix: add or move a camera (`visarm markers check {source}` shows what each one "
        "sees), or make a "
        f"layout for these cameras with `visarm markers suggest {spec_name} --scenario "
        f"{source} --count 16 "
        "--out layout.yaml` (then markers: layout.yaml)"
    )
    out = []
    for c, name in enumerate(pred.cameras):
        if pred.home_visible[c] < 2:
            out.append(
                f"camera {name} sees {pred.home_visible[c]} marker plate(s) at home: it "
                "cannot calibrate "
                f"(needs 2, better {MIN_HOME_PLATES}) and will give no estimates; {fix}"
            )
    from .robots import get_robot

    spec = get_robot(scenario.robot)
    best = q_to_deg(spec, pred.sigma.min(0)) if len(pred.sigma) else np.full(spec.n, np.inf)
    weak = [f"q{j + 1} ({best[j]:.1f})" for j in range(spec.n) if best[j] > weak_deg]
    if weak:
        out.append(
            "joint(s) no camera observes well along the reference, predicted 1-sigma "
            "[deg]: " + ", ".join(weak) + f"; {fix}"
        )
    return out
