"""Cold start, ROS-free: the camera extrinsics and the joints from one view, the arm anywhere.

An arm without encoders cannot promise to be at its home pose when the system starts. A plate
fixed to the base (``link: base``, the robot's base link, or ``world`` for a fixed base) gives
each camera's extrinsic from its PnP pose alone (:func:`base_extrinsic`); then the joints come
from that single view by a global search (:func:`solve_joints`): Gauss-Newton on the corner
reprojection errors from many starts spread over the joint limits (a scrambled Halton set,
home first), the best kept and refined. It reports *converged* only when the answer can be
trusted: the corners fit within ``accept_px``, every joint is observable in this view, and no
other start reached an equally good fit at a different pose (a view that cannot decide:
:data:`AMBIGUOUS_RATIO`). A
wrong answer reported as converged would move a heavy arm on a false belief; "not converged"
makes the caller wait for a better view (or fall back to the home hold).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .estimation import MarkerModel, Observation, ReprojectionEstimator, calibrate_extrinsic

#: another pose fitting within this factor of the best fit's corner RMS (plus
#: :data:`AMBIGUOUS_PX`) fits as well: the view cannot decide. The best fit's RMS is the corner
#: noise; a worse fit by more is a different pose the corners rule out (tens of corners)
AMBIGUOUS_RATIO, AMBIGUOUS_PX = 1.25, 0.05

#: links a plate fixed to the robot's base (or a fixed cell) may name
BASE_LINKS = ("base", "world")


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
    its ``residual_px``, ``reason`` (why not converged, or "converged"), the starts tried and
    how many reached a fit within ``accept_px``."""

    q: np.ndarray
    converged: bool
    residual_px: float
    reason: str
    starts: int
    good_starts: int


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
    starts: int = 48,
    accept_px: float = 2.0,
    distinct_rad: float = np.radians(3.0),
    seed: int = 0,
) -> ColdStartResult:
    """The joints from one frame's observations with no prior (see the module docstring).

    ``starts``: starting poses tried (home first when given, then a Halton set over the
    limits); ``accept_px``: the corner RMS [px] a converged fit stays within;
    ``distinct_rad``: two fits this far apart on some joint are different poses.
    """
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    coarse = ReprojectionEstimator(mm, lower, upper, iterations=10, prior_std=10.0, huber_px=4.0)
    fine = ReprojectionEstimator(mm, lower, upper, iterations=30, prior_std=10.0)
    pts = lower + halton(starts, mm.n, seed) * (upper - lower)
    if q_home is not None:
        pts = np.vstack([q_home, pts[:-1]])
    try:
        fits = [coarse.estimate(obs, q0) for q0 in pts]
    except ValueError as err:  # too few plates: no start will do better
        return ColdStartResult(np.asarray(pts[0]), False, np.inf, str(err), 0, 0)
    fits.sort(key=lambda e: e.residual_px)
    best = fine.estimate(obs, fits[0].q)
    # the kinematic twins of the best fit: a flip of a roll-pitch-roll triple moves the links
    # between, not the ones after; unseen links between, the view cannot tell them apart
    twins = [fine.estimate(obs, q) for q in flips(best.q, lower, upper)]
    for e in twins:
        if e.residual_px < best.residual_px - 1e-6 and np.abs(e.q - best.q).max() > distinct_rad:
            best = e  # a better minimum the starts missed
    good = [(e, False) for e in fits if e.residual_px <= accept_px]
    good += [(e, True) for e in twins if e.residual_px <= accept_px]

    def result(ok: bool, reason: str) -> ColdStartResult:
        return ColdStartResult(best.q, ok, best.residual_px, reason, len(pts), len(good))

    if best.residual_px > accept_px:
        return result(False, f"no fit within {accept_px} px (best {best.residual_px:.1f} px)")
    if not best.observable.all():
        hidden = [f"q{j + 1}" for j in np.flatnonzero(~best.observable)]
        return result(False, f"{', '.join(hidden)} not observable in this view")
    for e, refined in good:  # another equally good fit elsewhere: the view cannot decide
        if np.abs(e.q - best.q).max() <= distinct_rad:
            continue
        other = e if refined else fine.estimate(obs, e.q)
        if (
            other.residual_px <= AMBIGUOUS_RATIO * best.residual_px + AMBIGUOUS_PX
            and np.abs(other.q - best.q).max() > distinct_rad
        ):
            j = int(np.argmax(np.abs(other.q - best.q)))
            return result(
                False,
                f"ambiguous: two poses fit ({best.residual_px:.2f} and {other.residual_px:.2f} "
                f"px, q{j + 1} {np.degrees(best.q[j]):.1f} vs {np.degrees(other.q[j]):.1f} deg)",
            )
    return result(True, "converged")


def _wrap_into(x: float, lo: float, hi: float) -> float | None:
    """``x`` [rad] moved by a multiple of 2 pi into ``[lo, hi]``, or None."""
    for k in (0, -1, 1):
        y = x + 2 * np.pi * k
        if lo <= y <= hi:
            return y
    return None


def flips(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> list[np.ndarray]:
    """The poses a roll-pitch-roll flip of ``q`` reaches within the limits: for joints
    ``(i, i+1, i+2)``, ``(q_i + pi, -q_{i+1}, q_{i+2} + pi)`` (the links from ``i + 2`` on stay
    where they were when the axes of ``i`` and ``i + 2`` meet on that of ``i + 1``, as on the
    iiwa, the Panda, most 6- and 7-axis arms), singly and in pairs. For arms without that
    structure the twins simply fit worse."""
    n = len(q)
    singles = []
    for i in range(n - 2):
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
