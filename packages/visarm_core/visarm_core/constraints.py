"""Constraint estimation by exploration (METHOD.md section 3), ROS-free.

Command exploratory velocities ``v_cmd`` (rows), observe ``v_obs``. Moves
whose observed velocity differs from the command were blocked: stack their
*observed* velocities into ``B``; the right singular vectors of ``B`` with
near-zero singular values span the constrained directions ``L^T`` (their
number, the number of constraints, comes from the singular-value gap). The
moves that matched decide unilateral vs bilateral and the sign, by a
weighted vote over all of them (robust to estimation noise), not by any
single move.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class ConstraintEstimate:
    """Estimated constraint ``L v = 0`` (bilateral) or ``L v >= 0`` (unilateral).

    Attributes:
        L: k x d, orthonormal rows (constrained directions); k = 0 means none found.
        kind: ``bilateral`` | ``unilateral`` | ``none``.
        confidence: 0..1 (singular-value gap and sign-vote agreement).
        singular_values: of the blocked moves' observed velocities (normalised).
        matched: per move, True if it was executed as commanded.
    """

    L: np.ndarray
    kind: str
    confidence: float
    singular_values: np.ndarray
    matched: np.ndarray


def exploration_directions(d: int, n_azimuth: int = 8, n_elevation: int = 8) -> np.ndarray:
    """Unit exploratory directions: a circle (d = 2), a sphere grid (d = 3), or +-axes and
    diagonals (d > 3)."""
    if d == 2:
        a = np.linspace(0, 2 * np.pi, n_azimuth * 2, endpoint=False)
        return np.stack([np.cos(a), np.sin(a)], 1)
    if d == 3:
        az = np.linspace(0, 2 * np.pi, n_azimuth, endpoint=False)
        el = np.linspace(-np.pi / 2, np.pi / 2, n_elevation + 2)[1:-1]
        return np.array(
            [[np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)] for e in el for a in az]
        )
    eye = np.eye(d)
    dirs = [s * eye[i] for i in range(d) for s in (1, -1)]
    dirs += [
        s * (eye[i] + eye[j]) / np.sqrt(2)
        for i in range(d)
        for j in range(i + 1, d)
        for s in (1, -1)
    ]
    return np.array(dirs)


def estimate_constraint(
    v_cmd: np.ndarray,
    v_obs: np.ndarray,
    mismatch: float = 0.3,
    sv_ratio: float = 0.25,
    unilateral_margin: float = 0.5,
    refine: int = 5,
    refine_margin: float = 0.2,
    moment: str = "deficit",
) -> ConstraintEstimate:
    """Constraint from exploratory moves.

    1. Moves with ``|v_obs - v_cmd| > mismatch |v_cmd|`` are blocked; the SVD of their observed
       velocities gives ``L`` (directions below ``sv_ratio`` x the largest singular value; their
       number from that gap), the matched moves the kind and the sign (weighted vote).
    2. ``refine`` iterations make it robust to estimation noise: re-classify every move by the
       physics of the current estimate (blocked iff it pushes into the constraint,
       ``L v_cmd < -refine_margin |v_cmd|``, or for a bilateral one ``|L v_cmd| > refine_margin
       |v_cmd|``) instead of by a noisy mismatch threshold, and take ``L`` as the ``k``
       eigenvectors of ``sum(v_obs v_obs^T - d d^T)`` over the blocked moves with the lowest
       eigenvalues, ``d = v_cmd - v_obs`` the removed part (in ``span(L^T)``): the noise terms
       ``sigma^2 I`` of the two sums cancel, so the estimate is unbiased where the plain null
       space of noisy ``v_obs`` is not. This assumes ``d`` lies along ``L`` — true in joint space
       (a brake removes its own joint's motion) but not for Cartesian moves of a joint-servoed arm,
       whose blocked deficit is ``J K^-1 J^T L^T lambda`` (the servo's joint-space metric: measured
       27 deg off the table normal on circle_table). ``moment="observed"`` uses ``sum v_obs
       v_obs^T`` alone there (the blocked moves slide *in* the surface; isotropic noise leaves
       its eigenvectors unchanged).
    3. Several unilateral rows (joint space): each row from the moves that push into it, as the
       direction in which they kept least of their commanded motion (:func:`_lost_motion_rows`).

    Args:
        v_cmd, v_obs: m x d commanded and observed velocities (or displacements).
        unilateral_margin: matched moves with ``|L v_cmd| > margin |v_cmd|`` make it unilateral
            (must exceed ``mismatch``: under a bilateral constraint a matched move has
            ``|L v_cmd| <= mismatch |v_cmd|``).
    """
    if moment not in ("deficit", "observed"):
        raise ValueError(f"moment must be deficit or observed, got {moment!r}")
    v_cmd, v_obs = np.atleast_2d(v_cmd).astype(float), np.atleast_2d(v_obs).astype(float)
    if v_cmd.shape != v_obs.shape:
        raise ValueError(f"v_cmd {v_cmd.shape} and v_obs {v_obs.shape} differ")
    m, d = v_cmd.shape
    norm = np.linalg.norm(v_cmd, axis=1)
    matched = np.linalg.norm(v_obs - v_cmd, axis=1) <= mismatch * np.maximum(norm, 1e-12)
    B = v_obs[~matched]
    if len(B) == 0:
        return ConstraintEstimate(np.zeros((0, d)), "none", 1.0, np.ones(d), matched)
    _, s, Vt = np.linalg.svd(B, full_matrices=True)
    s_full = np.zeros(d)
    s_full[: len(s)] = s
    s_n = s_full / max(s_full[0], 1e-12)
    null = s_n < sv_ratio
    if not null.any():  # blocked moves span everything: pick the weakest direction
        null[-1] = True
    k_first = int(np.argmax(null))
    null[k_first:] = True
    L = Vt[null]
    gap = float(1.0 - (s_n[null].max() / max(s_n[~null].min(), 1e-12))) if (~null).any() else 0.0
    # unilateral vs bilateral, and the sign, from the matched moves (weighted vote)
    kind, vote_conf = "bilateral", 1.0
    if matched.any():
        proj = v_cmd[matched] @ L.T / np.maximum(norm[matched], 1e-12)[:, None]  # (m_matched, k)
        strong = np.abs(proj) > unilateral_margin
        if strong.any():
            kind = "unilateral"
            for j in range(L.shape[0]):
                w = proj[:, j][strong[:, j]]
                if len(w):
                    if w.sum() < 0:
                        L[j] = -L[j]
                    vote_conf = min(vote_conf, float(abs(w.sum()) / np.abs(w).sum()))
    for _ in range(refine):
        kind, L, vote_conf = _kind_and_sign(v_cmd, v_obs, norm, L, refine_margin, kind, vote_conf)
        k = L.shape[0]
        a = v_cmd @ L.T / np.maximum(norm, 1e-12)[:, None]
        blocked = (
            (a < -refine_margin).any(1)
            if kind == "unilateral"
            else (np.abs(a) > refine_margin).any(1)
        )
        if blocked.sum() < k + 1:
            break
        Vb, Db = v_obs[blocked], (v_cmd - v_obs)[blocked]
        _, U = np.linalg.eigh(Vb.T @ Vb - (Db.T @ Db if moment == "deficit" else 0.0))
        L_new = U[:, :k].T
        if k == 1 and L_new[0] @ L[0] < 0:  # keep the orientation of the previous estimate
            L_new = -L_new
        if k > 1:  # a rotated basis of the same subspace: express it closest to the previous rows
            u, _, vt = np.linalg.svd(L @ L_new.T)
            L_new = (u @ vt) @ L_new
        matched = ~blocked
        converged = np.allclose(L, L_new, atol=1e-9)
        L = L_new
        if converged:
            break
    if refine:
        kind, L, vote_conf = _kind_and_sign(v_cmd, v_obs, norm, L, refine_margin, kind, vote_conf)
    if refine and moment == "deficit" and kind == "unilateral" and L.shape[0] >= 2:
        for _ in range(3):
            L = _lost_motion_rows(v_cmd, v_obs, L)
    return ConstraintEstimate(L, kind, float(np.clip(gap, 0, 1) * vote_conf), s_n, matched)


def _lost_motion_rows(v_cmd, v_obs, L) -> np.ndarray:
    """Several unilateral constraints: each row re-estimated from the moves that push into it.

    A move stopped by one brake still moves along the other's row, so the blocked moves do not
    share one null space; but every move pushing into row ``j`` (``L_j v_cmd < 0``, however
    little: with a margin, 7 moves of 42 were too few to pin a row in 7D) slides along that row's
    surface. Row ``j`` is the direction in which those moves kept the
    least of their commanded motion: the generalized eigenvector with the smallest eigenvalue of
    ``sum (u.v_obs)^2 / sum (u.v_cmd)^2`` over them. Motion the other joints lose to servo sag
    while a brake holds (measured 0.3-0.5 deg on q3 with brakes on q1 and q2) enters the numerator
    only quadratically, so it does not tilt the row — it did tilt the span of the deficits
    ``v_cmd - v_obs`` (4.3 deg on the benchmark, 0.4 with this). Each row keeps its sign."""
    a = v_cmd @ L.T
    d = L.shape[1]
    rows = []
    for j in range(L.shape[0]):
        B = a[:, j] < 0
        if B.sum() < d:  # too few moves to pin a direction in d dimensions: keep the row
            rows.append(L[j])
            continue
        Vo, Vc = v_obs[B], v_cmd[B]
        C = Vc.T @ Vc
        C += 1e-9 * np.trace(C) * np.eye(d)
        from scipy.linalg import eigh  # here: importing scipy.linalg costs each node 0.2 s

        u = eigh(Vo.T @ Vo, C)[1][:, 0]
        u /= np.linalg.norm(u)
        rows.append(u if u @ L[j] >= 0 else -u)
    return np.array(rows)


def _kind_and_sign(v_cmd, v_obs, norm, L, margin, kind, conf):
    """Unilateral vs bilateral and the sign of each row, from how much of the commanded motion
    along ``L_j`` survives on each side: ``s+ = sum L v_obs / sum L v_cmd`` over the moves with
    ``L v_cmd > margin |v_cmd|`` and ``s-`` over those below ``-margin``: a unilateral constraint
    passes one side (s ~ 1) and blocks the other (s ~ 0), a bilateral one blocks both, and a row
    that passes both sides (``min(s+, s-) > 0.5``) is no constraint and is dropped (the most
    blocked row is always kept: exploration follows a contact). Sums over all such moves, so one
    noisy move cannot flip the decision."""
    stats = []
    for j in range(L.shape[0]):
        a, b = v_cmd @ L[j], v_obs @ L[j]
        pos, neg = a > margin * norm, a < -margin * norm
        if not pos.any() or not neg.any():
            return kind, L, conf
        stats.append((b[pos].sum() / a[pos].sum(), b[neg].sum() / a[neg].sum()))
    keep = [j for j, (sp, sn) in enumerate(stats) if min(sp, sn) <= 0.5]
    if not keep:
        keep = [int(np.argmin([min(x) for x in stats]))]
    rows, kinds, confs = [], [], []
    for j in keep:
        sp, sn = stats[j]
        row = L[j].copy()
        if abs(sp - sn) > 0.5:
            kinds.append("unilateral")
            if sn > sp:
                row = -row
        else:
            kinds.append("bilateral")
        rows.append(row)
        confs.append(
            float(
                np.clip(
                    abs(sp - sn) if kinds[-1] == "unilateral" else 1 - max(abs(sp), abs(sn)), 0, 1
                )
            )
        )
    return ("unilateral" if "unilateral" in kinds else "bilateral"), np.array(rows), min(confs)


def subspace_error_deg(L_true: np.ndarray, L_est: np.ndarray) -> float:
    """Largest principal angle [deg] between the row spaces of two constraint matrices."""
    A, B = np.atleast_2d(L_true).T, np.atleast_2d(L_est).T
    if A.shape[1] != B.shape[1]:
        return 90.0
    from scipy.linalg import subspace_angles

    return float(np.degrees(np.max(subspace_angles(A, B))))


def sign_ok(L_true: np.ndarray, L_est: np.ndarray) -> bool:
    """For unilateral constraints: every estimated row points to the allowed side of the true
    one."""
    return bool(np.all(np.sum(np.atleast_2d(L_true) * np.atleast_2d(L_est), axis=1) > 0))


def blocked_velocity(v_cmd: np.ndarray, L: np.ndarray, unilateral: bool) -> np.ndarray:
    """What a constraint does to commanded velocities (for simulation/tests): the projection onto
    ``L v = 0`` (bilateral), or only when ``L v < 0`` (unilateral)."""
    L = np.atleast_2d(L)
    P = np.eye(L.shape[1]) - np.linalg.pinv(L) @ L
    out = []
    for v in np.atleast_2d(v_cmd):
        out.append(P @ v if (not unilateral or np.any(L @ v < 0)) else v)
    return np.array(out)


def project_step(
    dq: np.ndarray, Lq: np.ndarray, unilateral: bool, gap=None, eps: float = 1e-12
) -> np.ndarray:
    """A joint step [rad] made to respect the constraint ``Lq dq = 0`` (``>= -gap`` if unilateral):
    ``dq - Lq^+ (Lq dq + gap)`` on the rows it would violate, else ``dq`` unchanged (a step away
    from a unilateral surface is free). ``Lq``: k x n (joint space ``L``; Cartesian ``L J``).

    ``gap`` (k, unilateral only; default 0): how far the current command is from the surface along
    each row ([rad] or [m], ``L (x - x_surface)``): a step may approach the surface by that much
    and then slides along it, so the projection applies only on the surface — off it (the arm has
    moved away from a unilateral surface) commands are free until they would cross it again.
    """
    dq = np.asarray(dq, float)
    Lq = np.atleast_2d(Lq)
    if Lq.size == 0:
        return dq
    if not unilateral:
        return dq - np.linalg.pinv(Lq) @ (Lq @ dq)
    g = np.zeros(len(Lq)) if gap is None else np.asarray(gap, float).reshape(len(Lq))
    active = np.zeros(len(Lq), bool)
    out = dq
    for _ in range(len(Lq)):  # active set: rows it would violate slide along their surface
        bad = (Lq @ out < -g - 1e-9 - eps) & ~active
        if not np.any(bad):
            break
        active |= bad
        A = Lq[active]
        out = dq - np.linalg.pinv(A) @ (A @ dq + g[active])
    return out
