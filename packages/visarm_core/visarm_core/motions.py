"""Seeded random joint motions, ROS-free: the contact benchmark's motion library and the contact
detector's calibration motion.

A motion is a list of waypoints for the ``waypoints`` trajectory (cubic segments, at rest at
every waypoint): each segment moves a random subset of the joints (one joint to all of them) to
random targets within ``span_deg`` of home, at a random fraction of ``speed_frac`` of each
joint's velocity limit, so a motion mixes single- and multi-joint moves, slow and fast ones,
starts, stops and reversals; some segments dwell. Every waypoint and the straight joint-space
path to it keep each link's origin at least ``min_height_m`` above the base plane (the floor).

Units: angles [deg] in the waypoints (the scenario's), [rad] inside; time [s].
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .model import RobotModel
from .robots import RobotSpec

#: a cubic segment's peak speed is 1.5 x its mean speed
CUBIC_PEAK = 1.5


@dataclass(frozen=True)
class RandomMotion:
    """What a random motion is drawn from.

    Attributes:
        duration_s: at least this long [s] (the last segment ends after it).
        speed_frac: the fastest segment's peak speed, fraction of the velocity limits.
        span_deg: targets within this of home per joint [deg] (and within the limits).
        min_speed_frac: the slowest segment's peak speed, fraction of ``speed_frac``.
        move_p: chance that a joint moves in a segment (at least one always does).
        dwell_p: chance that a segment holds still instead, ``dwell_s`` long [s].
        min_segment_s: no segment is shorter [s].
        min_height_m: least height of every link origin above the base plane [m].
        home_every: after this many moves, back home and a ``home_rest_s`` [s] rest, so the
            motion starts from rest at home again (0: never) — a calibration motion's starts.
    """

    duration_s: float = 30.0
    speed_frac: float = 0.6
    span_deg: float = 45.0
    min_speed_frac: float = 0.2
    move_p: float = 0.5
    dwell_p: float = 0.15
    dwell_s: tuple[float, float] = (0.2, 1.0)
    min_segment_s: float = 0.4
    min_height_m: float = 0.15
    home_every: int = 0
    home_rest_s: float = 1.0


def _clear(model: RobotModel, links: tuple[str, ...], q: np.ndarray, h: float) -> bool:
    return all(model.frame_pose(q, link)[2, 3] >= h for link in links)


def random_waypoints(
    spec: RobotSpec,
    q_home: np.ndarray,
    seed: int,
    m: RandomMotion = RandomMotion(),
    model: RobotModel | None = None,
) -> tuple[list[float], list[list[float]]]:
    """A seeded random motion from ``q_home`` [rad]: ``(times_s, joints_deg)`` for a
    ``waypoints`` trajectory, starting at home at time 0 (same seed, same motion)."""
    if not 0.0 < m.speed_frac <= 1.0:
        raise ValueError(f"speed_frac must be in (0, 1], got {m.speed_frac}")
    model = model or RobotModel(spec)
    rng = np.random.default_rng(seed)
    n = spec.n
    q_home = np.asarray(q_home, float)
    span = np.radians(m.span_deg)
    margin = np.radians(5.0)
    lo = np.maximum(spec.lower + margin, q_home - span)
    hi = np.minimum(spec.upper - margin, q_home + span)
    vmax = np.asarray(spec.velocity_limit, float) * m.speed_frac
    # the first two links' origins sit on the base whatever the joints do
    links = tuple(spec.link_names[2:])
    times, joints = [0.0], [q_home.copy()]
    q, t, moves = q_home.copy(), 0.0, 0
    while t < m.duration_s:
        if m.home_every and moves and moves % m.home_every == 0 and not np.allclose(q, q_home):
            speed = vmax * rng.uniform(m.min_speed_frac, 1.0)
            t += max(m.min_segment_s, float(np.max(CUBIC_PEAK * np.abs(q_home - q) / speed)))
            q = q_home.copy()
            times += [t, t + m.home_rest_s]
            joints += [q.copy(), q.copy()]
            t += m.home_rest_s
            continue
        if rng.random() < m.dwell_p:
            t += float(rng.uniform(*m.dwell_s))
            times.append(t)
            joints.append(q.copy())
            continue
        for _ in range(50):
            moving = rng.random(n) < m.move_p
            if not moving.any():
                moving[rng.integers(n)] = True
            target = np.where(moving, rng.uniform(lo, hi), q)
            path = [q + s * (target - q) for s in (0.25, 0.5, 0.75, 1.0)]
            if all(_clear(model, links, p, m.min_height_m) for p in path):
                break
        else:  # no clear target from here this time: hold, and draw again
            target = q
        speed = vmax * rng.uniform(m.min_speed_frac, 1.0)
        h = max(m.min_segment_s, float(np.max(CUBIC_PEAK * np.abs(target - q) / speed)))
        t += h
        q = target
        moves += 1
        times.append(t)
        joints.append(q.copy())
    return [round(float(x), 4) for x in times], [
        [round(float(x), 4) for x in np.degrees(j)] for j in joints
    ]


def peak_speed_frac(spec: RobotSpec, times_s, joints_deg) -> float:
    """The largest peak joint speed of a waypoint motion, as a fraction of the velocity limits."""
    t = np.asarray(times_s, float)
    q = np.radians(np.asarray(joints_deg, float))
    dq = np.abs(np.diff(q, axis=0))
    v = CUBIC_PEAK * dq / np.diff(t)[:, None]
    return float(np.max(v / np.asarray(spec.velocity_limit, float)))


#: the contact detector's rest window (its default calibration_delay_s + calibration_s) plus a
#: margin [s]: a random motion starts after it
REST_S = 2.5


def random_motion_scenario(
    d: dict, seed: int, duration_s: float, m: RandomMotion | None = None, rest_s: float = REST_S
) -> dict:
    """The scenario mapping ``d`` (a cell: robot, home, cameras, markers, parameters) with its
    reference replaced by: home for ``rest_s`` [s] (the contact detector's rest window), then a
    seeded random motion of ``duration_s`` [s]; its contacts (pushes, brakes) removed and its
    controller open loop. What a contact-free calibration motion and the contact benchmark's
    motion library run."""
    from .robots import deg_to_q, get_robot

    spec = get_robot(d["robot"])
    q_home = deg_to_q(spec, d.get("home_deg") or spec.home_deg)
    m = m or RandomMotion()
    times, joints = random_waypoints(spec, q_home, seed, replace(m, duration_s=duration_s))
    env = {k: v for k, v in (d.get("environment") or {}).items() if k not in ("pushes", "brakes")}
    hold = float(d.get("home_hold_s", 0.5))
    out = {
        **{k: v for k, v in d.items() if k not in ("environment", "trajectory", "exploration")},
        "duration_s": round(hold + rest_s + times[-1] + 0.5, 3),
        "seed": int(seed),
        "trajectory": {
            "type": "waypoints",
            "times_s": [0.0] + [round(rest_s + t, 4) for t in times],
            "joints_deg": [joints[0]] + joints,
        },
        "controller": {"mode": "open_loop"},
    }
    if env:
        out["environment"] = env
    return out
