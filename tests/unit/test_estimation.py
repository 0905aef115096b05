"""Estimators on synthetic exact observations; Jacobians vs finite differences."""

from dataclasses import replace

import numpy as np
import pytest

from visarm_core.camera import PinholeCamera
from visarm_core.estimation import (
    MarkerModel,
    Observation,
    VelocityFilter,
    calibrate_extrinsic,
    hold_blind,
    make_estimator,
    project,
    refine_extrinsics,
)
from visarm_core.model import RobotModel
from visarm_core.scenario import validate_scenario


@pytest.fixture(scope="module")
def setup():
    s = validate_scenario({"name": "t", "robot": "iiwa", "duration_s": 1.0})
    model = RobotModel(__import__("visarm_core.robots", fromlist=["get_robot"]).get_robot("iiwa"))
    mm = MarkerModel(model, s.markers)
    cam = PinholeCamera.from_scenario(s.cameras[0])
    T_cam_base = np.linalg.inv(cam.T_world_cam)
    return s, model, mm, cam, T_cam_base


def synth(mm, cam, T_cam_base, q, noise=0.0, rng=None):
    corners, poses = {}, {}
    Tb = mm.marker_poses(q)
    for i in mm.ids:
        P, _ = mm.corners_and_jacobian(q, [i])
        uv, _ = project(cam.K, T_cam_base, P)
        if noise:
            uv = uv + rng.normal(0, noise, uv.shape)
        corners[i] = uv
        poses[i] = T_cam_base @ Tb[i]
    return Observation("cam0", cam.K, T_cam_base, corners, poses)


def home_and_moving_views(mm, cam, T_cam_base, q_home, amplitude_rad, rng):
    """A bundle adjustment's input from ``mm``'s arm: the home view's corners, 30 moving poses
    (every joint on a sinusoid of ``amplitude_rad``) and their frames (guesses 0.5 deg off)."""
    home = synth(mm, cam, T_cam_base, q_home, noise=0.1, rng=rng).corners
    qs = [q_home + amplitude_rad * np.sin(2 * np.pi * k / 30 + np.arange(7)) for k in range(1, 31)]
    frames = [
        (q + np.radians(0.5), {"cam0": synth(mm, cam, T_cam_base, q, noise=0.1, rng=rng).corners})
        for q in qs
    ]
    return home, qs, frames


def test_corner_jacobian_matches_finite_differences(setup):
    s, model, mm, cam, T = setup
    rng = np.random.default_rng(4)
    spec = model.spec
    for _ in range(3):
        q = rng.uniform(spec.lower * 0.5, spec.upper * 0.5)
        P, J = mm.corners_and_jacobian(q, mm.ids)
        h = 1e-6
        for j in range(model.n):
            e = np.zeros(model.n)
            e[j] = h
            Pp, _ = mm.corners_and_jacobian(q + e, mm.ids)
            Pm, _ = mm.corners_and_jacobian(q - e, mm.ids)
            np.testing.assert_allclose(J[:, :, j], (Pp - Pm) / (2 * h), atol=1e-7)


def test_projection_jacobian_matches_finite_differences(setup):
    s, model, mm, cam, T = setup
    p = np.array([[0.3, 0.1, 0.7], [0.5, -0.2, 0.9]])
    _, D = project(cam.K, T, p)
    h = 1e-7
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        fd = (project(cam.K, T, p + e)[0] - project(cam.K, T, p - e)[0]) / (2 * h)
        np.testing.assert_allclose(D[:, :, k], fd, rtol=1e-5, atol=1e-4)


@pytest.mark.parametrize(
    "name, tol_deg", [("reprojection", 1e-4), ("full", 0.05), ("chained", 0.05)]
)
def test_estimators_recover_q_from_exact_observations(setup, name, tol_deg):
    s, model, mm, cam, T = setup
    q_home = np.radians(s.home_deg)
    q_true = q_home + np.radians([4, -3, 2, 5, -3, 4, 6])
    est = make_estimator(name, mm, model.spec.lower, model.spec.upper)
    e = est.estimate([synth(mm, cam, T, q_true)], q_home)
    if name == "reprojection":
        for _ in range(3):  # warm start from the previous estimate, as in a running tracker
            e = est.estimate([synth(mm, cam, T, q_true)], e.q)
        assert e.observable.all() and np.all(
            e.std < np.radians(3)
        )  # 1-sigma at 0.5 px, one camera
    np.testing.assert_allclose(np.degrees(e.q), np.degrees(q_true), atol=tol_deg)


def test_reprojection_with_pixel_noise_is_accurate(setup):
    s, model, mm, cam, T = setup
    rng = np.random.default_rng(5)
    q_true = np.radians(s.home_deg) + np.radians([2, 2, -2, 3, 1, -2, 3])
    est = make_estimator("reprojection", mm, model.spec.lower, model.spec.upper)
    errs = []
    q = np.radians(s.home_deg)
    for _ in range(20):
        e = est.estimate([synth(mm, cam, T, q_true, noise=0.3, rng=rng)], q)
        q = e.q
        errs.append(e.q - q_true)
    rmse = np.degrees(np.sqrt(np.mean(np.square(errs[5:]), axis=0)))
    assert np.all(rmse < 1.5), rmse


def test_too_few_markers_is_an_error_not_a_guess(setup):
    s, model, mm, cam, T = setup
    obs = synth(mm, cam, T, np.radians(s.home_deg))
    obs.corners = {0: obs.corners[0]}
    obs.poses = {0: obs.poses[0]}
    for name in ("reprojection", "full", "chained"):
        with pytest.raises(ValueError, match="need 2"):
            make_estimator(name, mm, model.spec.lower, model.spec.upper).estimate(
                [obs], np.radians(s.home_deg)
            )


def test_unobservable_joints_are_flagged_and_kept(setup):
    s, model, mm, cam, T = setup
    q_home = np.radians(s.home_deg)
    obs = synth(mm, cam, T, q_home + np.radians([0, 0, 0, 0, 0, 0, 10]))
    upper = ("lbr_iiwa_link_5", "lbr_iiwa_link_6", "lbr_iiwa_link_7")
    obs.corners = {i: c for i, c in obs.corners.items() if mm.link[i] not in upper}
    e = make_estimator("reprojection", mm, model.spec.lower, model.spec.upper).estimate(
        [obs], q_home
    )
    assert not e.observable[6] and e.q[6] == q_home[6] and np.isinf(e.std[6])


def test_hold_blind_keeps_only_the_directions_it_cannot_tell():
    """Two joints whose sum is known to 0.1 deg and their difference to 30 deg, a third known:
    the sum and the third follow the new values, the difference keeps the old one."""
    c = np.sqrt(0.5)
    R = np.array([[c, c, 0], [c, -c, 0], [0, 0, 1]])  # columns: sum, difference, third
    cov = R @ np.diag(np.radians([0.1, 30.0, 0.1]) ** 2) @ R.T
    q0, q = np.zeros(3), np.radians([4.0, 0.0, 1.0])  # moved: the sum by 4, the third by 1
    held, qd = hold_blind(q, q0, cov, np.radians(5.0), qd=np.radians([2.0, 0.0, 1.0]))
    np.testing.assert_allclose(np.degrees(held), [2.0, 2.0, 1.0], atol=1e-9)
    np.testing.assert_allclose(np.degrees(qd), [1.0, 1.0, 1.0], atol=1e-9)
    # nothing known of a joint: exactly its previous value and no velocity
    cov = np.diag(np.radians([0.1, 0.1, 1e4]) ** 2)
    q0 = np.radians([3.0, 2.0, 1.0])
    held, qd = hold_blind(q, q0, cov, np.radians(5.0), qd=np.ones(3))
    assert held[2] == q0[2] and qd[2] == 0.0 and held[0] == q[0] and qd[0] == 1.0


def test_aligned_axes_are_tracked_together_when_neither_is_told_apart(setup):
    """q2 = 0 aligns the iiwa's q1 and q3 axes; with the plates of links 1-3 out of view each is
    blind but their sum is seen: a turn of q1 moves the estimated sum with it (holding both joints
    froze the sum)."""
    s, model, mm, cam, T = setup
    q0 = np.radians(s.home_deg) * np.r_[1, 0, 1, 1, 1, 1, 1]
    est = make_estimator("reprojection", mm, model.spec.lower, model.spec.upper)
    q = q0 + np.radians([6.0, 0, 0, 0, 0, 0, 0])
    obs = synth(mm, cam, T, q)
    early = ("lbr_iiwa_link_1", "lbr_iiwa_link_2", "lbr_iiwa_link_3")
    obs.corners = {i: c for i, c in obs.corners.items() if mm.link[i] not in early}
    e = est.estimate([obs], q0)
    assert not e.observable[0] and not e.observable[2]
    assert abs(np.degrees(e.q[0] + e.q[2] - q0[0] - q0[2]) - 6.0) < 0.05
    np.testing.assert_allclose(e.q[3:], q[3:], atol=np.radians(0.05))


def test_filtered_estimator_holds_a_joint_it_stops_seeing(setup):
    """q7 moving at 20 deg/s, then its plates hidden for 1.5 s: flagged blind at once; the motion
    model carries it only while the filter is sure of it within ``max_std``, then it keeps its
    value at zero velocity (the constant-velocity model alone would extrapolate it for ever)."""
    s, model, mm, cam, T = setup
    est = make_estimator("reprojection", mm, model.spec.lower, model.spec.upper, accel_std=0.5)
    q0 = np.radians(s.home_deg)
    q_prev, held = q0, []
    for k in range(75):
        t = k / 30
        q = q0 + np.r_[np.zeros(6), np.radians(20.0) * t]
        obs = synth(mm, cam, T, q)
        if k >= 30:
            obs.corners = {i: c for i, c in obs.corners.items() if mm.link[i] != "lbr_iiwa_link_7"}
        e = est.estimate([obs], q_prev, t)
        if k == 29:
            assert e.observable[6] and abs(e.qd[6] - np.radians(20.0)) < np.radians(2.0)
        if k >= 30:
            assert not e.observable[6] and np.isinf(e.std[6])
            assert np.allclose(e.q[:6], q[:6], atol=np.radians(0.2))  # the others still tracked
            held.append(e.qd[6] == 0.0 and e.q[6] == q_prev[6])
            # while carried, the model's constant velocity is the truth's
            assert e.qd[6] == 0.0 or abs(e.q[6] - q[6]) < np.radians(0.5)
        q_prev = e.q
    assert all(held[-15:]) and not all(held)  # held at the end, after a carried stretch


def test_extrinsic_calibration_from_home(setup):
    s, model, mm, cam, T = setup
    q_home = np.radians(s.home_deg)
    obs = synth(mm, cam, T, q_home, noise=0.2, rng=np.random.default_rng(6))
    Tc, rms = calibrate_extrinsic(mm, q_home, cam.K, obs.corners)
    assert np.linalg.norm(Tc[:3, 3] - T[:3, 3]) < 5e-3 and rms < 0.5


def test_bundle_adjustment_recovers_marker_placements(setup):
    """Markers glued 2 mm / 1 deg off the model: the moving frames reveal it (the home anchors
    q)."""
    from visarm_bench.estimation import perturbed_markers

    s, model, mm, cam, T = setup
    rng = np.random.default_rng(8)
    bad = [
        replace(
            m, rpy=(np.asarray(m.rpy) + np.radians(1.0) * rng.normal(size=3) / np.sqrt(3)).tolist()
        )
        for m in perturbed_markers(s.markers, 0.002, seed=3)
    ]
    mm_bad = MarkerModel(model, bad)
    q_home = np.radians(s.home_deg)
    home, qs, frames = home_and_moving_views(mm, cam, T, q_home, np.radians(15), rng)
    T0, _ = calibrate_extrinsic(mm_bad, q_home, cam.K, home)
    before = {i: mm_bad.T_link_marker[i].copy() for i in mm_bad.ids}
    args = (
        mm_bad,
        {"cam0": T0},
        {"cam0": cam.K},
        {"cam0": home},
        q_home,
        frames,
        model.spec.lower,
        model.spec.upper,
    )
    _, q_plain, _, _, none = refine_extrinsics(*args)
    Tr, q_cal, D, _, cov = refine_extrinsics(
        *args, marker_std=(0.003, np.radians(2.0)), placement_cov=True
    )
    # each placement's posterior: a covariance, never wider than the prior, narrower where seen
    assert none == {} and set(cov) == set(mm_bad.ids)
    prior = np.r_[np.full(3, 0.003**2), np.full(3, np.radians(2.0) ** 2)]
    for i, c in cov.items():
        assert np.allclose(c, c.T) and np.linalg.eigvalsh(c).min() > 0
        assert np.all(np.diag(c) <= prior * (1 + 1e-6))
    assert np.median([np.diag(c)[:3].sum() / prior[:3].sum() for c in cov.values()]) < 0.5
    assert all(
        np.array_equal(mm_bad.T_link_marker[i], before[i]) for i in mm_bad.ids
    )  # the model is not modified
    err = lambda qq: np.degrees(np.sqrt(np.mean((np.array(qq) - np.array(qs)) ** 2)))  # noqa: E731
    assert err(q_cal) < 0.6 * err(q_plain), (err(q_cal), err(q_plain))  # measured 0.20 vs 0.42 deg
    placed = [
        np.linalg.norm((before[i] @ D[i])[:3, 3] - mm.T_link_marker[i][:3, 3]) for i in mm.ids
    ]
    assert np.mean(placed) < 0.7 * 0.002, placed  # measured 1.2 mm (the prior holds some back)
    assert np.linalg.norm(Tr["cam0"][:3, 3] - T[:3, 3]) < 3e-3  # plain: 4.9 mm, measured 2.0 mm


def test_every_placement_refinement_is_centred_on_the_layout(setup):
    """The pipeline refines the placements after 10, 20 and 30 moving frames; each refinement's
    prior is centred on the layout, as the arm model's is: the placements it ends with are one
    refinement's from the layout over all the frames, not corrections stacked on the earlier
    ones' (each would then be held back by the prior alone)."""
    from visarm_bench.estimation import perturbed_markers
    from visarm_core.pipeline import FramePipeline, View

    s, model, mm, cam, T = setup
    rng = np.random.default_rng(5)
    bad = perturbed_markers(s.markers, 0.002, seed=4)  # the model; mm's are the true placements
    std = (0.005, np.radians(3.0))
    pipe = FramePipeline(s, markers=bad, calibration_frames=2, refine_frames=30, marker_std=std)
    layout = {i: T_.copy() for i, T_ in pipe.mm.T_link_marker.items()}
    q_home = np.radians(s.home_deg)
    for k in range(34):  # 2 home views, then every joint moving
        q = q_home + np.radians(12) * (
            np.sin(2 * np.pi * max(k - 1, 0) / 40 + np.arange(7)) - np.sin(np.arange(7))
        )
        obs = synth(mm, cam, T, q, noise=0.1, rng=rng)
        pipe.add_frame(k / 30, {"cam0": View(cam.K, obs.corners)})
    log = [t for _, t in pipe.pop_log()]
    assert sum(t.startswith("marker placements refined") for t in log) == 3, log
    # the last refinement again, from the layout, on what the pipeline had: the same placements
    ref = MarkerModel(model, bad)
    _, _, D, _, _ = refine_extrinsics(
        ref,
        pipe.T,  # where the pipeline's refinements left the camera: the start, not the answer
        pipe._K,
        pipe._home_views,
        q_home,
        pipe._refine_buf,
        model.spec.lower,
        model.spec.upper,
        marker_std=std,
    )
    moved = [
        np.linalg.norm((layout[i] @ D[i])[:3, 3] - pipe.mm.T_link_marker[i][:3, 3])
        for i in ref.ids
    ]
    assert max(moved) < 1e-6, max(moved)  # the same answer (stacked: 0.3 mm off)
    shift = [np.linalg.norm(pipe.mm.T_link_marker[i][:3, 3] - layout[i][:3, 3]) for i in ref.ids]
    assert max(shift) > 5e-4  # and the placements did move


def test_a_background_refinement_estimates_on_and_lands_where_the_inline_one_does(setup):
    """Real time: the refinement runs on a worker thread while the frames are estimated with the
    old calibration; once done, it is applied to the next frame. Same frames: the extrinsics and
    placements end where the inline (lockstep) refinement puts them, and no frame goes without
    an estimate meanwhile."""
    from visarm_bench.estimation import perturbed_markers
    from visarm_core.pipeline import FramePipeline, View

    s, model, mm, cam, T = setup
    bad = perturbed_markers(s.markers, 0.002, seed=4)
    std = (0.005, np.radians(3.0))
    q_home = np.radians(s.home_deg)
    pipes = {
        bg: FramePipeline(
            s,
            markers=bad,
            calibration_frames=2,
            refine_frames=20,
            marker_std=std,
            background_refine=bg,
        )
        for bg in (False, True)
    }
    rng = np.random.default_rng(7)
    frames = []
    for k in range(40):
        q = q_home + np.radians(10) * (
            np.sin(2 * np.pi * max(k - 1, 0) / 40 + np.arange(7)) - np.sin(np.arange(7))
        )
        frames.append(synth(mm, cam, T, q, noise=0.1, rng=rng).corners)
    estimates, fresh = {bg: 0 for bg in pipes}, {bg: [] for bg in pipes}
    for k, corners in enumerate(frames):
        for bg, pipe in pipes.items():
            estimates[bg] += pipe.add_frame(k / 30, {"cam0": View(cam.K, corners)}) is not None
            if pipe.recalibrated_now:  # the first estimate with the refined calibration
                fresh[bg].append(k)
            if bg:
                pipe.poll_refinement(wait=True)  # done before the next frame (as in lockstep)
    assert fresh[True] == fresh[False] and len(fresh[True]) == 2, fresh
    inline, background = pipes[False], pipes[True]
    assert estimates[True] == estimates[False] == 40 - 2  # the home views calibrate
    log = [t for _, t in background.pop_log()]
    assert sum(t.startswith("extrinsics refined") for t in log) == 2, log  # 10 and 20 frames
    assert np.abs(background.T["cam0"] - inline.T["cam0"]).max() < 1e-4
    for i in inline.mm.ids:
        d = background.mm.T_link_marker[i][:3, 3] - inline.mm.T_link_marker[i][:3, 3]
        assert np.linalg.norm(d) < 1e-4, (i, d)


def test_base_displacement_is_estimated_not_blamed_on_the_joints(setup):
    """A shaking base (5 mm at 2 Hz), two cameras: with the base translation in the filter state
    the joints stay right. (Without a marker on the base its tilt is the shoulder joints'
    motion: only translation is estimated.)"""
    from visarm_core.estimation import base_transform

    s, model, mm, cam, T = setup
    cam2 = PinholeCamera.from_scenario(replace(s.cameras[0], position=[0.0, 1.5, 1.4]))
    T2 = np.linalg.inv(cam2.T_world_cam)
    rng = np.random.default_rng(9)
    q_home = np.radians(s.home_deg)
    errs, base_err = {}, []
    for dofs in ((), (0, 1, 2)):
        est = make_estimator(
            "reprojection",
            mm,
            model.spec.lower,
            model.spec.upper,
            accel_std=0.5,
            pixel_std=0.3,
            base_dofs=dofs,
        )
        e_q, q_prev = [], q_home
        for k in range(60):
            t = k / 30
            q = q_home + np.radians(5) * np.sin(2 * np.pi * t / 4 + np.arange(7))
            b = np.r_[
                0.005 * np.sin(4 * np.pi * t), 0.005 * np.cos(4 * np.pi * t), 0.0, 0.0, 0.0, 0.0
            ]
            R, v = base_transform(b)
            Tb = np.eye(4)
            Tb[:3, :3], Tb[:3, 3] = R, v
            obs = [
                Observation(c.name, c.K, Tc, synth(mm, c, Tc @ Tb, q, noise=0.3, rng=rng).corners)
                for c, Tc in ((cam, T), (cam2, T2))
            ]
            e = est.estimate(obs, q_prev, t)
            q_prev = e.q
            if k >= 10:
                e_q.append(e.q - q)
                if dofs:
                    base_err.append(e.base[:3] - b[:3])
                    assert np.all(np.isinf(e.base_std[3:])) and np.all(np.isfinite(e.base_std[:3]))
                else:
                    assert e.base is None
        errs[len(dofs)] = float(np.degrees(np.sqrt(np.mean(np.square(e_q)))))
    assert errs[3] < 0.3 * errs[0], errs  # measured 0.20 vs 0.86 deg
    assert 1000 * np.sqrt(np.mean(np.square(base_err))) < 1.5  # [mm], measured 0.72
    with pytest.raises(ValueError, match="base estimation needs the filtered estimator"):
        make_estimator("reprojection", mm, -np.ones(7), np.ones(7), base_dofs=(0, 1, 2))


def test_velocity_filter_tracks_a_ramp():
    f = VelocityFilter(1)
    for k in range(60):
        q, qd = f.update(np.array([0.5 * k / 30]), k / 30)
    assert qd[0] == pytest.approx(0.5, rel=1e-3) and q[0] == pytest.approx(0.5 * 59 / 30, abs=1e-3)


def test_flip_resolution_on_a_near_fronto_parallel_marker():
    """IPPE's two solutions of a small, nearly fronto-parallel marker are close in error:
    the previous pose decides; with no previous pose the result is flagged ambiguous."""
    import cv2

    from visarm_core.markers import corners_local
    from visarm_core.tracking import choose_flip, rotation_angle
    from visarm_core.transforms import make_T

    K = np.array([[600.0, 0, 320], [0, 600, 240], [0, 0, 1]])
    T_true = make_T([0.05, -0.02, 1.5], [np.radians(8), np.radians(-6), 0.3])
    obj = corners_local(0.08)
    pc = obj @ T_true[:3, :3].T + T_true[:3, 3]
    uv = pc @ K.T
    uv = uv[:, :2] / uv[:, 2:3]
    rng = np.random.default_rng(8)
    flipped_first, decided = 0, 0
    for _ in range(50):
        noisy = uv + rng.normal(0, 0.3, uv.shape)
        n, rvecs, tvecs, errs = cv2.solvePnPGeneric(
            obj, noisy, K, np.zeros(5), flags=cv2.SOLVEPNP_IPPE_SQUARE
        )
        Ts = []
        for rv, tv in zip(rvecs, tvecs):
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = cv2.Rodrigues(rv)[0], tv.ravel()
            Ts.append(T)
        e = np.asarray(errs).ravel()
        right = min(Ts, key=lambda T: rotation_angle(T[:3, :3], T_true[:3, :3]))
        if (e[0] <= e[1]) != (right is Ts[0]):
            flipped_first += 1  # the lower-error solution is the wrong one: the case that matters
        T, _, _, amb = choose_flip(Ts[0], e[0], Ts[1], e[1], previous=T_true)
        assert not amb and T is right
        T, _, ratio, amb = choose_flip(Ts[0], e[0], Ts[1], e[1], previous=None)
        if not amb:
            decided += 1
            assert T is right  # a decided flip is the right one
        else:
            assert ratio < 25.0
    assert flipped_first > 0  # the test really exercises the ambiguity


def test_base_metrics_measure_from_the_calibration_pose():
    from visarm_core.metrics import base_metrics

    t = np.arange(0, 3, 0.01)
    p = np.c_[0.005 * np.sin(4 * np.pi * t), np.zeros_like(t), np.zeros_like(t)] + [1.0, 2.0, 0.5]
    te = t[::3]
    hold = t < 0.5
    v = np.c_[0.005 * np.sin(4 * np.pi * te), np.zeros_like(te), np.zeros_like(te)] - (
        p[hold].mean(0) - [1.0, 2.0, 0.5]
    )
    m = base_metrics(t, p, te, v + 0.001, 0.5)  # 1 mm off in x and y and z
    assert (
        abs(m["base_rmse_mm"] - np.sqrt(3.0)) < 1e-3 and abs(m["base_motion_rms_mm"] - 3.54) < 0.05
    )
    assert base_metrics(t, p, [], [], 0.5)["base_rmse_mm"] is None


def test_estimate_base_parameter_is_checked():
    from visarm_core.pipeline import FramePipeline, pipeline_from_params
    from visarm_core.scenario import as_dict

    cams = [
        {"name": "a", "position": [1.0, 1.5, 1.1], "look_at": [0.25, 0, 0.6]},
        {"name": "b", "position": [0.0, 1.5, 1.4], "look_at": [0.25, 0, 0.6]},
    ]
    s = validate_scenario(
        {
            "name": "t",
            "robot": "iiwa",
            "duration_s": 1.0,
            "cameras": cams,
            "environment": {"base_motion": {"amplitude_m": [0.005, 0, 0], "frequency_hz": 2.0}},
        }
    )
    with pytest.raises(
        ValueError, match="'estimate_base': expected one of auto, always, never, got 'on'"
    ):
        pipeline_from_params(s, {"estimate_base": "on"})
    assert pipeline_from_params(s, {}).base_dofs == (0, 1, 2)  # auto: the scenario's base moves
    assert pipeline_from_params(s, {"estimate_base": "never"}).base_dofs == ()
    assert pipeline_from_params(s, {"method": "full"}).base_dofs == ()  # baselines: fixed base
    one = validate_scenario({**as_dict(s), "cameras": cams[:1]})
    assert (
        pipeline_from_params(one, {}).base_dofs == ()
    )  # auto: one camera sees the base too weakly
    assert pipeline_from_params(one, {"estimate_base": "always"}).base_dofs == (0, 1, 2)
    with pytest.raises(ValueError, match="needs the reprojection estimator"):
        FramePipeline(s, "full", estimate_base=True)


def test_estimate_output_filters_or_passes_the_kalman_velocity(tmp_path):
    from visarm_core.estimation import Estimate
    from visarm_core.pipeline import EstimateOutput, load_extrinsics, save_extrinsics

    out = EstimateOutput(2, alpha=0.6, beta=0.15)
    obs = np.array([True, False])
    e0 = Estimate(np.zeros(2), np.array([0.01, np.inf]), obs, 0.1, 4)
    first = out(e0, 0.0, was_lost=True)
    assert np.allclose(first.qd, 0) and first.q_std[1] == 1e3  # unobserved: a large sigma
    e1 = Estimate(np.array([0.1, 0.0]), np.array([0.01, 0.01]), obs, 0.1, 4)
    second = out(e1, 0.1, was_lost=False)
    assert second.qd[0] > 0 and np.allclose(second.q[0], 0.06)  # alpha-beta: 0.6 of the step
    e2 = Estimate(np.ones(2), np.ones(2), obs, 0.1, 4, qd=np.full(2, 3.0))
    assert np.allclose(out(e2, 0.2, False).qd, 3.0)  # the estimator's own velocity
    f = tmp_path / "ext.yaml"
    assert load_extrinsics(f, ["cam0"]) == {}  # not there yet: calibrate
    T = np.eye(4)
    T[:3, 3] = [0.1, 0.2, 0.3]
    save_extrinsics(f, {"cam0": T})
    assert np.allclose(load_extrinsics(f, ["cam0", "cam1"])["cam0"], T)
    f.write_text("[1, 2]\n")
    with pytest.raises(ValueError, match="expected a mapping"):
        load_extrinsics(f, ["cam0"])


def test_the_arm_models_calibration_is_saved_with_the_extrinsics(tmp_path):
    """extrinsics_file carries the arm model's calibration: a later run (no home views, so no
    refinement) estimates with it; an unusable one is a clear error."""
    from visarm_core.estimation import ModelFit
    from visarm_core.pipeline import FramePipeline, load_calibration, save_extrinsics

    s = validate_scenario({"name": "t", "robot": "iiwa", "duration_s": 1.0})
    f = tmp_path / "ext.yaml"
    T = {"cam0": np.eye(4)}
    save_extrinsics(f, T)
    assert load_calibration(f, ["cam0"], 7)[1] is None  # none saved
    off, ln = np.radians(np.linspace(-1, 1, 7)), np.linspace(-0.003, 0.003, 7)
    fit = ModelFit(off, ln, np.zeros(7), np.zeros(7), 0.03, 0.005)
    save_extrinsics(f, T, fit)
    T2, arm = load_calibration(f, ["cam0"], 7)
    assert (
        np.allclose(T2["cam0"], np.eye(4)) and np.allclose(arm[0], off) and np.allclose(arm[1], ln)
    )
    pipe = FramePipeline(s, extrinsics=T2, arm_model=arm)
    assert np.allclose(pipe.mm.model.offsets, off) and np.allclose(pipe.mm.model.lengths, ln)
    with pytest.raises(ValueError, match="expected 6 finite values"):  # another arm
        load_calibration(f, ["cam0"], 6)
    f.write_text(f.read_text().replace("origin_lengths_mm", "lengths"))
    with pytest.raises(ValueError, match="arm_model: unreadable"):
        load_calibration(f, ["cam0"], 7)


def test_a_misread_plate_is_left_out_of_the_frame():
    """A marker id read on the wrong plate (its corners far from where the other plates put it)
    does not move the estimate, nor reach the refinement; the first time is logged."""
    from visarm_core.camera import PinholeCamera
    from visarm_core.estimation import MarkerModel, project
    from visarm_core.model import RobotModel
    from visarm_core.pipeline import FramePipeline, View
    from visarm_core.robots import deg_to_q, get_robot

    s = validate_scenario({"name": "t", "robot": "iiwa", "duration_s": 1.0})
    spec = get_robot("iiwa")
    mm = MarkerModel(RobotModel(spec), s.markers)
    cam = PinholeCamera.from_scenario(s.cameras[0])
    T = np.linalg.inv(cam.T_world_cam)  # the base at the world origin
    q_home = deg_to_q(spec, s.home_deg)
    ids = [m.id for m in s.markers]

    def view(q, misread=None):
        P, _ = mm.corners_and_jacobian(q, ids)
        uv = project(cam.K, T, P)[0].reshape(len(ids), 4, 2)
        corners = {i: c.copy() for i, c in zip(ids, uv)}
        if misread is not None:
            corners[misread] += [150.0, -60.0]
        return View(cam.K, corners)

    results = {}
    for bad in (None, ids[3]):
        pipe = FramePipeline(s, calibration_frames=2, refine_frames=3, accel_std=3.0)
        for k in range(6):  # 2 home views (the calibration), then a slow move
            q = q_home + np.radians(0.5 * max(k - 1, 0))
            e = pipe.add_frame(k / 30, {"cam0": view(q, bad if k == 3 else None)})
        assert pipe.refined_now or any("refined" in m for _, m in pipe.log)
        # 6 frames in, the first 2 calibrated on: 4 estimates (the diagnostics' counts)
        assert {k: pipe.status()[2][k] for k in ("frames", "estimates")} == {
            "frames": 6,
            "estimates": 4,
        }
        results[bad] = (e.q - q, pipe.outliers, pipe.pop_log(), pipe.mm.T_link_marker[ids[3]])
    err, n_out, log, T_bad = results[ids[3]]
    assert n_out == 1 and sum("left out of the frame" in text for _, text in log) == 1, log
    assert np.degrees(np.abs(err)).max() < 0.05
    assert np.allclose(T_bad, results[None][3], atol=1e-6)  # the refinement never saw it
    assert results[None][1] == 0


def test_the_refinements_spaced_frames_wait_for_the_arm_to_move():
    """After its first ``refine_frames`` (consecutive) the refinement takes frames only once the
    arm has moved ``refine_spacing_deg`` since the last it took, and refines once more over all
    of them when they are in: a still arm adds none."""
    from visarm_core.camera import PinholeCamera
    from visarm_core.estimation import MarkerModel, project
    from visarm_core.model import RobotModel
    from visarm_core.pipeline import FramePipeline, View
    from visarm_core.robots import deg_to_q, get_robot

    s = validate_scenario({"name": "t", "robot": "iiwa", "duration_s": 10.0})
    spec = get_robot("iiwa")
    mm = MarkerModel(RobotModel(spec), s.markers)
    cam = PinholeCamera.from_scenario(s.cameras[0])
    T = np.linalg.inv(cam.T_world_cam)
    q_home, ids = deg_to_q(spec, s.home_deg), [m.id for m in s.markers]

    def view(q):
        P, _ = mm.corners_and_jacobian(q, ids)
        return View(cam.K, dict(zip(ids, project(cam.K, T, P)[0].reshape(len(ids), 4, 2))))

    pipe = FramePipeline(
        s, calibration_frames=2, refine_frames=3, refine_spaced_frames=2, refine_spacing_deg=2.0
    )
    k = 0

    def frames(qs):
        nonlocal k
        refined = []
        for q in qs:
            pipe.add_frame(k / 30, {"cam0": view(q)})
            refined.append(pipe.refined_now)
            k += 1
        return refined

    frames([q_home] * 2)  # the calibration
    assert any(frames([q_home] * 3))  # the first 3 consecutive, the arm still: refined
    assert len(pipe._refine_buf) == 3
    frames([q_home] * 10)  # still: no spaced frame joins
    assert len(pipe._refine_buf) == 3
    step = np.zeros(spec.n)
    step[1] = np.radians(1.0)
    assert not any(frames([q_home + step]))  # 1 deg: not yet
    assert not any(frames([q_home + 2.5 * step]))  # 2.5 deg from the last that joined: joins
    assert len(pipe._refine_buf) == 4
    assert any(frames([q_home + 5 * step]))  # the last spaced frame: refined over all 5
    assert len(pipe._refine_buf) == 5
    frames([q_home + 10 * step])  # full: no more
    assert len(pipe._refine_buf) == 5


@pytest.mark.parametrize("t0", [0.0, 1.8e9])  # a simulated run; a real camera's wall clock
def test_the_home_hold_counts_from_the_first_frame(t0):
    from visarm_core.camera import PinholeCamera
    from visarm_core.estimation import MarkerModel, project
    from visarm_core.model import RobotModel
    from visarm_core.pipeline import FramePipeline, View
    from visarm_core.robots import deg_to_q, get_robot

    s = validate_scenario({"name": "t", "robot": "iiwa", "duration_s": 10.0})
    spec = get_robot("iiwa")
    mm = MarkerModel(RobotModel(spec), s.markers)
    cam = PinholeCamera.from_scenario(s.cameras[0])
    T = np.linalg.inv(cam.T_world_cam)
    ids = [m.id for m in s.markers]
    P, _ = mm.corners_and_jacobian(deg_to_q(spec, s.home_deg), ids)
    uv = project(cam.K, T, P)[0].reshape(len(ids), 4, 2)
    home = View(cam.K, {i: c for i, c in zip(ids, uv)})
    pipe = FramePipeline(s, calibration_frames=10)
    for k in range(3):  # 3 home views before the home hold (0.5 s) ends ...
        assert pipe.add_frame(t0 + k / 30, {"cam0": home}) is None
    assert not pipe.calibrated
    e = pipe.add_frame(t0 + 0.6, {"cam0": home})  # ... then the calibration is from them
    assert pipe.calibrated and e is None
    assert not [text for level, text in pipe.pop_log() if level == "error"]


def test_length_jacobian_and_offsets_match_finite_differences(setup):
    s, _, _, _, _ = setup
    from visarm_core.robots import get_robot

    model = RobotModel(get_robot("iiwa"))
    mm = MarkerModel(model, s.markers)
    rng = np.random.default_rng(11)
    q = rng.uniform(model.spec.lower * 0.5, model.spec.upper * 0.5)
    P, JP = mm.corners_and_jacobian(q, mm.ids)
    JL = mm.length_jacobian(mm.ids)
    h, zero = 1e-6, np.zeros(model.n)
    for j in range(model.n):
        e = np.zeros(model.n)
        e[j] = h
        model.set_correction(zero, e)
        Pl, _ = mm.corners_and_jacobian(q, mm.ids)
        model.set_correction(e, zero)
        Po, _ = mm.corners_and_jacobian(q, mm.ids)
        np.testing.assert_allclose(JL[:, :, j], (Pl - P) / h, atol=1e-7)
        np.testing.assert_allclose(JP[:, :, j], (Po - P) / h, atol=2e-6)  # one-sided
    model.set_correction(zero, zero)


@pytest.mark.parametrize("robot", ["iiwa", "panda"])
def test_a_model_error_urdf_is_the_corrected_model(robot):
    """The simulated arm's URDF with model error (camera_sim, sim_hardware) and the estimator's
    calibrated model agree exactly: what the calibration estimates is what the sim injects."""
    import pinocchio as pin

    from visarm_core.robots import get_robot, model_error_urdf

    spec = get_robot(robot)
    me = model_error_urdf(spec, 0.003, np.radians(1.0), seed=5)
    assert np.allclose(np.abs(me.offsets), np.radians(1.0))
    assert set(np.round(np.abs(me.lengths), 6)) <= {0.0, 0.003} and np.any(me.lengths)
    sim = pin.buildModelFromUrdf(str(me.urdf))
    ds = sim.createData()
    model = RobotModel(spec)
    model.set_correction(me.offsets, me.lengths)
    rng = np.random.default_rng(2)
    for _ in range(3):
        q = rng.uniform(spec.lower, spec.upper)
        pin.forwardKinematics(model.model, model.data, q)
        pin.forwardKinematics(sim, ds, q)
        for i in range(1, sim.njoints):
            assert np.allclose(model.data.oMi[i].homogeneous, ds.oMi[i].homogeneous, atol=1e-12)
    again = model_error_urdf(spec, 0.003, np.radians(1.0), seed=5)  # seeded: the same arm
    assert again.urdf == me.urdf and np.array_equal(again.offsets, me.offsets)


def test_bundle_adjustment_calibrates_joint_offsets_and_link_lengths(setup):
    """The arm is 1 deg off at every joint zero and 3 mm off in every origin's length (the
    issue's model error): the home views and 30 moving frames recover what they can observe to
    <= 0.2 deg and <= 1 mm, and say which they cannot (q1's offset is the camera's yaw about the
    base, with no plate on the base)."""
    s, _, _, cam, T = setup
    from visarm_core.robots import get_robot, model_error_urdf

    spec = get_robot("iiwa")
    me = model_error_urdf(spec, 0.003, np.radians(1.0), seed=3)
    true = RobotModel(spec)
    true.set_correction(me.offsets, me.lengths)
    mm_true, mm = MarkerModel(true, s.markers), MarkerModel(RobotModel(spec), s.markers)
    rng = np.random.default_rng(9)
    q_home = np.radians(s.home_deg)
    home, qs, frames = home_and_moving_views(mm_true, cam, T, q_home, np.radians(20), rng)
    T0, _ = calibrate_extrinsic(mm, q_home, cam.K, home)
    args = ({"cam0": T0}, {"cam0": cam.K}, {"cam0": home}, q_home, frames, spec.lower, spec.upper)
    plain = refine_extrinsics(mm, *args)
    cal = refine_extrinsics(mm, *args, model_std=(np.radians(3.0), 0.01))
    assert plain.model is None and np.all(mm.model.offsets == 0)  # the model is not modified
    err = lambda qq: np.degrees(np.abs(np.array(qq) - np.array(qs)).max())  # noqa: E731
    # measured: 0.08 deg worst with the model calibrated, 1.65 deg without
    assert err(cal.qs) < 0.2 and err(plain.qs) > 1.0, (err(cal.qs), err(plain.qs))
    ok_o, ok_l = cal.model.identified(np.radians(0.1), 0.0005)
    assert not ok_o[0] and ok_o[1:].all(), cal.model.offset_std  # q1: the camera's yaw
    assert not ok_l[0] and ok_l[1:].all(), cal.model.length_std  # q1's: the camera's height
    d_o = np.degrees(np.abs(cal.model.offsets - me.offsets))
    d_l = 1000 * np.abs(cal.model.lengths - me.lengths)
    # measured: offsets within 0.021 deg, lengths within 0.09 mm
    assert d_o[ok_o].max() <= 0.2 and d_l[ok_l].max() <= 1.0, (d_o, d_l)


def test_the_simulated_arm_carries_the_model_error_and_the_pipeline_calibrates_it(setup):
    """environment.model_error: the simulator's arm (PyBullet, what camera_sim renders) is the
    corrected model, sim-only; the estimator's pipeline, fed that arm's corners, calibrates it
    in its refinement, says so, and estimates with it."""
    from visarm_core.pipeline import FramePipeline, View
    from visarm_core.robots import get_robot
    from visarm_core.scenario import sim_only_settings
    from visarm_core.sim_world import World

    s0, _, _, cam, T = setup
    s = validate_scenario(
        {
            "name": "t",
            "robot": "iiwa",
            "duration_s": 10.0,
            "seed": 3,
            "environment": {"model_error": {"link_length_mm": 3.0, "joint_offset_deg": 1.0}},
        }
    )
    assert "environment.model_error" in sim_only_settings(s)
    world = World(s)
    me = world.model_error
    spec = get_robot("iiwa")
    true = RobotModel(spec)
    true.set_correction(me.offsets, me.lengths)
    q = np.radians([10, 30, -20, -70, 15, 40, 5])
    world.set_joint_positions(q)
    for link in spec.link_names:
        assert np.allclose(world.link_pose(link), true.frame_pose(q, link), atol=1e-6), link
    world.close()
    mm_true = MarkerModel(true, s.markers)
    rng = np.random.default_rng(4)
    q_home = np.radians(s.home_deg)
    pipe = FramePipeline(
        s, calibration_frames=2, refine_frames=30, model_std=(np.radians(2.0), 0.005)
    )
    errs = []
    for k in range(40):  # 2 home views, then a motion of every joint
        ph = 2 * np.pi * max(k - 1, 0) / 40 + np.arange(7)
        q = q_home + np.radians(15) * (np.sin(ph) - np.sin(np.arange(7)))
        obs = synth(mm_true, cam, T, q, noise=0.1, rng=rng)
        e = pipe.add_frame(k / 30, {"cam0": View(cam.K, obs.corners)})
        if e is not None and k > 32:
            errs.append(np.degrees(np.abs(e.q - q)).max())
    log = [text for _, text in pipe.pop_log()]
    line = next(t for t in log if t.startswith("arm model calibrated"))
    assert "q2 zero" in line and "not identified" in line and "q1 zero (+-" in line, line
    assert np.allclose(pipe.mm.model.offsets, pipe.model_fit.offsets)  # estimating with it
    assert pipe.status()[2]["arm_model"] == "6/7 zero offsets, 6/7 origin lengths identified"
    assert max(errs) < 0.3, errs  # measured 0.14 deg


def test_marker_poses_are_each_links_pose_times_its_placement(setup):
    """The stacked marker poses equal link pose @ placement plate by plate (seeded poses), for
    any subset and order of ids, after a placement is changed in place (the bundle adjustment
    does) and for a plate on the base."""
    from visarm_core.transforms import make_T

    s, model, _, _, _ = setup
    base_plate = replace(s.markers[0], id=49, link="base")
    mm = MarkerModel(model, list(s.markers) + [base_plate])
    rng = np.random.default_rng(21)
    for k in range(5):
        q = rng.uniform(-1.5, 1.5, model.n)
        ids = list(mm.ids) if k < 3 else list(rng.permutation(mm.ids)[:7])
        if k == 2:  # a refined placement
            mm.T_link_marker[ids[0]] = mm.T_link_marker[ids[0]] @ make_T([0.01, 0, 0], [0, 0, 1])
        got = mm.marker_poses(q, ids)
        mm._update(q, False)
        for i in ids:
            assert np.allclose(got[i], mm.link_pose(i) @ mm.T_link_marker[i], atol=1e-14), i
    assert np.allclose(mm.marker_poses(q, [49])[49], mm.T_link_marker[49])


def test_placement_jacobian_matches_finite_differences(setup):
    """Each plate's placement Jacobian ``G`` (a pose step in the plate's own axes, about its
    centre) against the corners of the plate moved by small such steps, plate by plate, at a
    seeded pose; the memoryless update's corner covariance is ``I + G S G^T / pixel_std^2``."""
    s, model, mm, cam, T = setup
    rng = np.random.default_rng(11)
    q = np.radians(s.home_deg) + rng.normal(0, 0.2, 7)
    obs = synth(mm, cam, T, q)
    ids = list(obs.corners)[:5]
    obs = replace(obs, corners={i: obs.corners[i] for i in ids})
    est = make_estimator("reprojection", mm, model.spec.lower, model.spec.upper, pixel_std=0.7)
    assert est._system([obs], q, blocks=True)[2] is None  # no prior: independent corners
    est.placement_std = (0.01, 0.02)
    _, _, G, got_ids = est._system([obs], q, blocks=True)
    assert got_ids == ids
    P, _ = mm.corners_and_jacobian(q, ids)
    h = 1e-6
    for p in range(len(ids)):
        c = P[4 * p : 4 * p + 4]
        e1 = (c[1] - c[0]) / np.linalg.norm(c[1] - c[0])
        e2 = c[0] - c[3] - np.dot(c[0] - c[3], e1) * e1
        e2 /= np.linalg.norm(e2)
        R = np.column_stack([e1, e2, np.cross(e1, e2)])  # the plate's axes in the base frame
        for k in range(6):
            xi = np.eye(6)[k] * h
            moved = c + R @ xi[:3] + np.cross(R @ xi[3:], c - c.mean(0))
            g = ((project(cam.K, T, moved)[0] - project(cam.K, T, c)[0]) / h).reshape(-1)
            np.testing.assert_allclose(G[p][:, k], g, rtol=1e-4, atol=1e-4 * np.abs(g).max())
    S = np.r_[np.full(3, 0.01**2), np.full(3, 0.02**2)] / 0.7**2
    L = est._placement_factors(G, ids)
    for p in range(len(ids)):
        expect = np.eye(8) + G[p] @ np.diag(S) @ G[p].T
        np.testing.assert_allclose(np.linalg.inv(L[p].T @ L[p]), expect, rtol=1e-8)


def test_consider_update_equals_the_dense_kalman_update():
    """The consider update (Woodbury, plate by plate) against the covariance form written out
    with the full innovation covariance, at seeded random inputs: gain, posterior covariance and
    cross-covariance, with a plate seen in two views (one error) and one not seen (its
    cross-covariance moved only through the state's gain)."""
    from visarm_core.estimation import JointFilter

    rng = np.random.default_rng(5)
    sd = np.r_[np.full(3, 0.005), np.full(3, np.radians(3.0))]
    S = {}  # a covariance per plate, correlated terms too
    for i in range(10, 16):
        A = rng.normal(size=(6, 6)) * 0.3 + np.eye(6)
        S[i] = (A @ A.T) * np.outer(sd, sd)
    f = JointFilter(7, 3.0, np.zeros(7), 0.0)
    f.consider_block(np.zeros((6, 8, 6)), list(S), np.eye(14), np.array(list(S.values())))
    f.C = rng.normal(size=f.C.shape) * 1e-5
    A = rng.normal(size=(14, 14))
    P = A @ A.T * 1e-4 + np.eye(14) * 1e-6
    ids = [12, 10, 14, 12, 11]  # 12 in two views, 13 and 15 unseen
    G = rng.normal(size=(len(ids), 8, 6)) * 100
    F = np.eye(14) + np.diag(np.full(7, 0.03), 7)
    cu = f.consider_block(G, ids, F, np.array([S[i] for i in ids]))
    C = F @ f.C
    H = rng.normal(size=(8 * len(ids), 14)) * 100
    w = rng.uniform(1.0, 4.0, 8 * len(ids))
    Gd = np.zeros((len(H), C.shape[1]))  # every plate's columns, dense
    for p, i in enumerate(ids):
        k = f.plate_col[i]
        Gd[8 * p : 8 * p + 8, 6 * k : 6 * k + 6] = G[p]
    Sd = np.zeros((C.shape[1], C.shape[1]))
    for i, k in f.plate_col.items():
        Sd[6 * k : 6 * k + 6, 6 * k : 6 * k + 6] = S[i]
    PHt = P @ H.T + C @ Gd.T
    M = H @ P @ H.T + H @ C @ Gd.T + Gd @ C.T @ H.T + Gd @ Sd @ Gd.T + np.diag(1 / w)
    K = np.linalg.solve(M, PHt.T).T
    got_K = cu.gain(P, H, w)
    got_P = cu.update(P, H, w)
    assert np.abs(got_K - K).max() < 1e-9 * np.abs(K).max()
    assert np.abs(got_P - (P - K @ PHt.T)).max() < 1e-9 * np.abs(P).max()
    C_post = C - K @ (H @ C + Gd @ Sd)
    assert np.abs(f.C - C_post).max() < 1e-9 * np.abs(C_post).max()


def test_consider_filter_answers_a_step_and_states_its_bias(setup):
    """Plates misplaced on their links (seeded, 4 mm / 2 deg), a third of them seen, corners
    of the true plates with 0.3 px noise: the filter with the placements as consider states
    follows a step of every joint within two frames, is more accurate than the one that trusts
    the placements, and its 1-sigma is honest about the bias they leave (the error within
    3 sigma), where the trusting one's is four times too sure."""
    from visarm_core.transforms import make_T

    s, model, mm, cam, T = setup
    rng = np.random.default_rng(8)
    true_mm = MarkerModel(model, s.markers)
    for i in true_mm.ids:
        d = rng.normal(size=6)
        true_mm.T_link_marker[i] = true_mm.T_link_marker[i] @ make_T(
            0.004 * d[:3] / np.linalg.norm(d[:3]), np.radians(2.0) * d[3:] / np.linalg.norm(d[3:])
        )
    q0 = np.radians(s.home_deg)
    step = q0 + np.radians([6.0, -5.0, 4.0, 6.0, -5.0, 7.0, 8.0])
    lo, hi = model.spec.lower, model.spec.upper
    out = {}
    for name, kw in (("trusted", {}), ("consider", {"placement_std": (0.005, np.radians(3.0))})):
        est = make_estimator("reprojection", mm, lo, hi, accel_std=3.0, **kw)
        q, errs, ratio = q0.copy(), [], []
        for k in range(40):
            q_true = q0 if k < 10 else step
            obs = synth(true_mm, cam, T, q_true, noise=0.3, rng=np.random.default_rng(k))
            obs = replace(obs, corners={i: c for i, c in obs.corners.items() if i % 3 == 0})
            e = est.estimate([obs], q, t=k / 30)
            q = e.q
            errs.append(np.degrees(np.abs(e.q - q_true)).max())
            ratio.append(np.max(np.abs(e.q - q_true) / e.std))
        out[name] = np.array(errs), np.array(ratio)
    errs, ratio = out["consider"]
    assert max(errs[12:]) < 1.5, errs  # the step (frame 10) followed within two frames
    assert np.mean(errs[20:]) < np.mean(out["trusted"][0][20:])
    assert max(ratio[20:]) < 3.0, ratio
    assert np.median(out["trusted"][1][20:]) > 3.0  # sure of a biased answer


def test_placement_uncertainty_never_adds_information(setup):
    """With the plates' placement in the measurement's covariance the estimate is as exact on
    exact corners, and its 1-sigma is never below the independent corners' (seeded pose)."""
    s, model, mm, cam, T = setup
    rng = np.random.default_rng(12)
    q = np.radians(s.home_deg) + rng.normal(0, 0.15, 7)
    obs = synth(mm, cam, T, q)
    lo, hi = model.spec.lower, model.spec.upper
    plain = make_estimator("reprojection", mm, lo, hi).estimate([obs], q + 0.01)
    placed = make_estimator(
        "reprojection", mm, lo, hi, placement_std=(0.005, np.radians(3.0))
    ).estimate([obs], q + 0.01)
    assert np.abs(placed.q - q).max() < 1e-4 and np.abs(plain.q - q).max() < 1e-4
    assert np.all(placed.std >= plain.std - 1e-12) and np.any(placed.std > 1.2 * plain.std)


def test_a_short_loss_of_view_coasts_the_filter_a_long_one_restarts_it(setup):
    """A frame with too few plates keeps the joint filter (velocity and covariance): the next
    frame is predicted through the gap. A gap longer than ``coast_s`` restarts it."""
    from visarm_core.pipeline import FramePipeline, View

    s, model, mm, cam, T = setup
    q_home = np.radians(s.home_deg)

    def view(q, few=False):
        corners = synth(mm, cam, T, q).corners
        if few:
            corners = dict(list(corners.items())[:1])
        return View(cam.K, corners)

    for gap, kept in ((1, True), (30, False)):
        pipe = FramePipeline(s, calibration_frames=2, accel_std=3.0, coast_s=0.5)
        k = 0
        for k in range(8):  # home views, then q1 turning at 10 deg/s
            pipe.add_frame(
                k / 30, {"cam0": view(q_home + np.radians(10.0 * k / 30) * np.eye(7)[0])}
            )
        filt = pipe.est.filter
        for _ in range(gap):
            k += 1
            assert pipe.add_frame(k / 30, {"cam0": view(q_home, few=True)}) is None
        k += 1
        e = pipe.add_frame(
            k / 30, {"cam0": view(q_home + np.radians(10.0 * k / 30) * np.eye(7)[0])}
        )
        assert e is not None
        assert (pipe.est.filter is filt) == kept
        if kept:  # the velocity carried through the gap
            assert abs(e.qd[0] - np.radians(10.0)) < np.radians(2.0)


def test_placement_in_update_is_an_option_of_the_pipeline(setup):
    """On by default (since 2026-12-25, with ``pixel_std`` 0.5: see the README): the estimator's
    update takes the refinement's placement prior, and a refinement's posterior placement
    covariances replace it; off, the placements are trusted in the update."""
    from visarm_core.pipeline import PipelineParams, pipeline_from_params

    s = setup[0]
    assert pipeline_from_params(s, {"placement_in_update": False}).est.placement_std is None
    on = pipeline_from_params(s, PipelineParams()).est
    assert np.allclose(on.placement_std, (0.005, np.radians(3.0)))
    assert on._placement_cov([s.markers[0].id])[0] == pytest.approx(
        np.diag(np.r_[np.full(3, 0.005**2), np.full(3, np.radians(3.0) ** 2)])
    )
    off = {"placement_in_update": True, "marker_std_mm": 0.0}
    assert pipeline_from_params(s, off).est.placement_std is None  # the placements trusted
