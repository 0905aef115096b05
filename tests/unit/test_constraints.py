"""Constraint estimation from exploratory moves: exact, noisy, two constraints, sign test."""

import numpy as np
import pytest

from visarm_core.constraints import (
    blocked_velocity,
    estimate_constraint,
    exploration_directions,
    sign_ok,
    subspace_error_deg,
)

RNG = np.random.default_rng(7)


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


@pytest.mark.parametrize("unilateral", [True, False])
def test_2d_random_tilted_lines_exact(unilateral):
    V = exploration_directions(2, n_azimuth=9)  # 18 moves as published
    for _ in range(10):
        L = _unit(RNG.normal(size=2))[None]
        est = estimate_constraint(V, blocked_velocity(V, L, unilateral))
        assert est.L.shape == (1, 2) and subspace_error_deg(L, est.L) < 1e-6
        assert est.kind == ("unilateral" if unilateral else "bilateral")
        if unilateral:
            assert sign_ok(L, est.L)


def test_3d_plane_with_estimation_noise_keeps_sign():
    V = exploration_directions(3)  # 64 moves
    L = np.array([[0.0, -0.7314, 0.6820]])  # the published 47 deg board
    errs = []
    for _ in range(10):
        obs = blocked_velocity(V, L, True) + RNG.normal(0, 0.1, V.shape)  # noise 10 % of |v|
        est = estimate_constraint(V, obs)
        errs.append(subspace_error_deg(L, est.L))
        assert est.kind == "unilateral" and sign_ok(L, est.L)
    assert np.mean(errs) < 6.0


def test_two_simultaneous_constraints_recovered_as_subspace():
    V = exploration_directions(7)
    L = np.zeros((2, 7))
    L[0, 0], L[1, 1] = 1.0, 1.0  # brakes on q1 and q2 (bilateral locks)
    est = estimate_constraint(V, blocked_velocity(V, L, False))
    assert est.L.shape[0] == 2 and subspace_error_deg(L, est.L) < 1e-6


def test_no_constraint_when_everything_matches():
    V = exploration_directions(3)
    est = estimate_constraint(V, V.copy())
    assert est.kind == "none" and est.L.shape == (0, 3)


def test_shape_mismatch_is_an_error():
    with pytest.raises(ValueError, match="differ"):
        estimate_constraint(np.zeros((3, 2)), np.zeros((3, 3)))


def test_refinement_beats_the_plain_null_space_under_noise_and_keeps_the_sign():
    rng = np.random.default_rng(11)
    V = exploration_directions(2, n_azimuth=9)
    L = np.array([[0.0, 1.0]])
    ours, plain, signs = [], [], []
    for _ in range(60):
        obs = blocked_velocity(V, L, True) + rng.normal(0, 0.3, V.shape)  # sigma 0.3 of |v|
        e, e0 = estimate_constraint(V, obs), estimate_constraint(V, obs, refine=0)
        ours.append(subspace_error_deg(L, e.L) if e.L.shape[0] == 1 else 90.0)
        plain.append(subspace_error_deg(L, e0.L) if e0.L.shape[0] == 1 else 90.0)
        signs.append(e.kind == "unilateral" and sign_ok(L, e.L))
    assert np.mean(ours) < 0.5 * np.mean(plain)  # measured 4.6 vs 17.8 deg at 100 trials
    assert np.mean(signs) >= 0.9


def test_bilateral_is_not_mistaken_for_unilateral_under_noise():
    rng = np.random.default_rng(12)
    V = exploration_directions(3)
    L = np.array([[0.0, 0.0, 1.0]])
    for _ in range(10):
        est = estimate_constraint(V, blocked_velocity(V, L, False) + rng.normal(0, 0.1, V.shape))
        assert est.kind == "bilateral" and subspace_error_deg(L, est.L) < 5.0


def test_project_step_respects_the_constraint_and_never_grows_the_step():
    from visarm_core.constraints import project_step

    rng = np.random.default_rng(5)
    for _ in range(50):
        Lq = rng.normal(size=(2, 7))
        dq = rng.normal(size=7)
        p = project_step(dq, Lq, unilateral=False)
        assert (
            np.allclose(Lq @ p, 0, atol=1e-9) and np.linalg.norm(p) <= np.linalg.norm(dq) + 1e-12
        )
        u = project_step(dq, Lq[:1], unilateral=True)
        if Lq[0] @ dq >= 0:
            assert np.array_equal(u, dq)  # moving away from a unilateral constraint is free
        else:
            assert abs(Lq[0] @ u) < 1e-9


def test_project_step_with_a_gap_reaches_the_surface_then_slides():
    from visarm_core.constraints import project_step

    rng = np.random.default_rng(9)
    for _ in range(50):
        Lq = rng.normal(size=(1, 7))
        dq = rng.normal(size=7)
        gap = abs(rng.normal()) * abs(Lq[0] @ dq)
        u = project_step(dq, Lq, True, gap=[gap])
        if Lq[0] @ dq >= -gap:
            assert np.array_equal(u, dq)  # off the surface: free while it does not cross it
        else:
            assert abs(Lq[0] @ u + gap) < 1e-9  # stops exactly on the surface
            assert np.linalg.norm(u) <= np.linalg.norm(dq) + 1e-12
    # two surfaces (a corner): both respected
    Lq = np.array([[1.0, 0.2, 0, 0], [0.3, 1.0, 0, 0]])
    u = project_step(np.array([-1.0, -1.0, 0.5, 0.0]), Lq, True)
    assert np.all(Lq @ u >= -1e-9)
