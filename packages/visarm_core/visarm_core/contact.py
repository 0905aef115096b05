"""Contact detection from kinematics only (METHOD.md section 2), ROS-free.

* :class:`KinematicResidual` — ``r = K [ integral (qd_des - qd~) dt - q~ ]``
  (joint or task space; ``r(0) = 0``), i.e. ``rd = -K r + K qd_C``: a
  first-order filter of the velocity the contact "takes away".
* :class:`ThresholdCalibrator` — thresholds from the residual statistics of a
  contact-free window at start-up (per component: ``mean|r| + k * std``),
  not hand-tuned per trajectory; two levels (contact, collision stop).
* :class:`ContactDetector` — combines the residual test with the sheer
  difference ``|q~ - q_des| > q_thresh`` (``same_joint``, the node's default:
  both must fire on one joint — estimation cross-talk at a motion start lifts
  the wrist residuals but not their sheer differences; ``both``: on any
  joints; or one test alone), with
  hysteresis and a refractory time so one push is one detection.
* :class:`ContactMonitor` — the whole per-estimate chain of the
  contact_detector node (expected actuator motion, residual, calibration
  window, detector), shared with ``visarm replay`` so both give the same events.

Units: q [rad], time [s]; task-space variants use [m].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from .params import as_dict, build, param

#: contact rules: both tests on any joints, both on the same joint, one test alone
COMBINE = ("both", "same_joint", "residual", "sheer")
REACQUIRE = ("moved", "changed", "distal", "all")


class KinematicResidual:
    """``r = K (integral_0^t (v_des - v_est) dt - (x_est - x_est(0)))`` (per component).

    Args:
        K: gain [1/s] (bandwidth of the residual).
    """

    def __init__(self, n: int, K: float = 10.0):
        self.K = float(K)
        self.n = n
        self.integral = np.zeros(n)
        self.x0 = None
        self.r = np.zeros(n)
        self.t = None

    def update(self, t: float, x_est: np.ndarray, v_des: np.ndarray) -> np.ndarray:
        """Residual after a new estimate ``x_est`` at time ``t`` with desired velocity ``v_des``.

        ``r = K [ integral (v_des - r) dt - (x - x0) ]`` so ``rd = -K r + K (v_des - xd)``:
        ``r`` tends to the velocity a contact takes away and is 0 for a tracked,
        contact-free motion. Discretised implicitly (stable for any ``K dt``).
        """
        x_est = np.asarray(x_est, float)
        if self.x0 is None:
            self.x0, self.t = x_est.copy(), t
            return self.r.copy()
        dt = max(t - self.t, 0.0)
        self.t = t
        v = np.asarray(v_des, float)
        self.r = self.K * (self.integral + dt * v - (x_est - self.x0)) / (1.0 + self.K * dt)
        self.integral += dt * (v - self.r)
        return self.r.copy()


@dataclass
class Thresholds:
    """Per-component thresholds: ``contact`` and ``stop`` (collision-stop) levels."""

    contact: np.ndarray
    stop: np.ndarray


class ThresholdCalibrator:
    """Collect ``|r|`` over a contact-free window; thresholds = mean + k * std (+ a floor).

    Args:
        k_contact / k_stop: multiples of the observed spread for the two levels.
        floor: minimum threshold per component (units of r).
    """

    def __init__(self, k_contact: float = 6.0, k_stop: float = 12.0, floor: float = 1e-3):
        self.k_contact, self.k_stop, self.floor = k_contact, k_stop, floor
        self.samples: list[np.ndarray] = []

    def add(self, r: np.ndarray) -> None:
        self.samples.append(np.abs(np.asarray(r, float)))

    def thresholds(self) -> Thresholds:
        if len(self.samples) < 5:
            raise ValueError(f"only {len(self.samples)} calibration samples (need 5)")
        a = np.array(self.samples)
        m, s = a.mean(0), a.std(0)
        return Thresholds(
            np.maximum(m + self.k_contact * s, self.floor),
            np.maximum(m + self.k_stop * s, 2 * self.floor),
        )


class ContactDetector:
    """Declares contact events from residual and sheer-difference tests.

    Args:
        thresholds: residual thresholds; q_thresh: sheer-difference threshold (per component).
        combine: ``both`` (default), ``residual`` or ``sheer``.
        release: hysteresis — the contact ends when every residual is below ``release`` x its
        threshold.
        refractory_s: no new event within this time after a contact ended.
        opposed: ``same_joint`` also asks the joint's residual and sheer difference to have
            opposite signs — what a contact does (the velocity it takes away makes the joint lag
            behind its expected motion, or a push moves it and the residual reads that as motion
            taken away); an estimate snapping back to the truth after an error moves the other
            way.
        confirm: a contact starts once its test held on this many successive samples.
        dominance: ``same_joint`` also asks the joint's sheer difference to be this many times
            every other joint's (0: off): a contact moves the joint it blocks or yields;
            estimation errors come in coupled pairs (q5 / q7, q1 / q3), of like size.
    """

    def __init__(
        self,
        thresholds: Thresholds,
        q_thresh: np.ndarray,
        combine: str = "both",
        release: float = 0.5,
        refractory_s: float = 0.5,
        opposed: bool = False,
        confirm: int = 1,
        dominance: float = 0.0,
    ):
        if combine not in COMBINE:
            raise ValueError(f"combine must be {', '.join(COMBINE)}, got '{combine}'")
        self.th, self.q_thresh, self.combine = thresholds, np.asarray(q_thresh, float), combine
        self.release, self.refractory = release, refractory_s
        self.opposed, self.confirm = bool(opposed), max(int(confirm), 1)
        self.dominance = float(dominance)
        self.held = np.zeros(
            len(self.q_thresh), int
        )  # successive samples the test held, per joint
        self.in_contact = False
        self.stop = False
        self.t_end = -np.inf
        self.joints: set[int] = set()  # joints implicated in the ongoing contact
        self.events: list[dict] = []

    def update(
        self,
        t: float,
        r: np.ndarray,
        sheer: np.ndarray,
        margin_r: float | np.ndarray = 0.0,
        margin_sheer: float | np.ndarray = 0.0,
        lost: np.ndarray | None = None,
        mute: np.ndarray | None = None,
    ) -> dict | None:
        """Feed one sample; returns the new event (dict) when a contact starts, else None.

        ``margin_r`` [rad/s] / ``margin_sheer`` [rad] (one for all joints, or one per joint) raise
        the thresholds for this sample (the motion-dependent part of the expected error, see
        :class:`ContactMonitor`). ``lost``: per joint, the evidence of a moving joint that lost
        its motion (see :meth:`ContactMonitor.lost_motion`), which counts as the joint's test.
        While a contact lasts, a joint whose residual newly crosses its threshold is added to it
        and reported as an event with ``"extends": True`` (e.g. a second brake engaging during
        the first one's contact); such events are not new contacts. ``mute``: per joint, tests
        that may not fire now (a re-converging estimate); its values still count as every other
        joint's in the dominance test.
        """
        th_c, th_s = self.th.contact + margin_r, self.th.stop + margin_r
        ar, asd = np.abs(r), np.abs(sheer)
        if mute is not None:  # a muted joint's residual neither fires, extends nor holds a contact
            ar = np.where(mute, 0.0, ar)
        res_hi, sh_hi = ar > th_c, asd > self.q_thresh + margin_sheer
        joint_hi = res_hi & sh_hi
        if self.opposed:
            joint_hi &= np.asarray(r) * np.asarray(sheer) < 0
        if lost is not None:
            joint_hi |= lost
        if self.dominance > 0 and len(asd) > 1:
            first, second = np.argsort(asd)[[-1, -2]]  # every other joint's largest: the
            others = np.where(np.arange(len(asd)) == first, asd[second], asd[first])  # runner-up
            joint_hi &= asd > self.dominance * others
        if mute is not None:
            sh_hi, joint_hi = sh_hi & ~mute, joint_hi & ~mute
        hit = {
            "both": np.full(len(ar), res_hi.any() and sh_hi.any()),
            "same_joint": joint_hi,
            "residual": np.full(len(ar), res_hi.any()),
            "sheer": np.full(len(ar), sh_hi.any()),
        }[self.combine]
        self.held = np.where(hit, self.held + 1, 0)
        fire = bool((self.held >= self.confirm).any())
        if self.in_contact:
            self.stop = self.stop or bool((ar > th_s).any())
            # release on the residual alone: after a push the sheer difference can stay near its
            # threshold (estimation error), the residual decays back to its noise level
            if (ar < self.release * th_c).all():
                self.in_contact, self.stop, self.t_end = False, False, t
                return None
            new = [
                int(j) for j in np.argsort(-(ar / th_c)) if res_hi[j] and int(j) not in self.joints
            ]
            if new:
                self.joints |= set(new)
                ev = {"t": t, "joints": new, "first": new[0], "stop": self.stop, "extends": True}
                self.events.append(ev)
                return ev
            return None
        if fire and t - self.t_end >= self.refractory:
            self.in_contact = True
            self.stop = bool((ar > th_s).any())
            joints = np.argsort(-(ar / th_c))
            # the joints implicated: same_joint, those whose own test fired (the lost-motion test
            # among them); else those over their residual threshold
            own = self.held >= self.confirm if self.combine == "same_joint" else res_hi
            joints = sorted(joints, key=lambda j: not own[j])
            ev = {
                "t": t,
                "joints": [int(j) for j in joints if own[j]],
                "first": int(joints[0]),
                "stop": self.stop,
                "extends": False,
            }
            self.joints = set(ev["joints"])
            self.events.append(ev)
            return ev
        return None


#: what a joint's thresholds rise with beyond the rest window: how far the arm is from the rest
#: pose (the largest joint distance [rad]: the rest thresholds were measured there, other poses
#: see other plates), the joint's own expected speed [rad/s] and acceleration [rad/s^2], and the
#: largest of every joint's (cross-talk: one joint's motion moves the others' estimates)
MOTION_FEATURES = ("away", "own_speed", "own_accel", "any_speed", "any_accel")
THRESHOLDS_FORMAT = "visarm contact thresholds 1"


def motion_features(v: np.ndarray, a: np.ndarray, away: float = 0.0) -> np.ndarray:
    """Per joint, :data:`MOTION_FEATURES` of the expected velocity ``v`` [rad/s], acceleration
    ``a`` [rad/s^2] and distance ``away`` [rad] from the rest pose: an ``(n, 5)`` array."""
    av, aa = np.abs(np.asarray(v, float)), np.abs(np.asarray(a, float))
    n = len(av)
    return np.stack(
        [np.full(n, float(away)), av, aa, np.full(n, av.max()), np.full(n, aa.max())], axis=1
    )


@dataclass
class MotionThresholds:
    """How much each joint's thresholds rise above its rest thresholds while the arm moves: a
    non-negative coefficient per joint and :data:`MOTION_FEATURES` entry, for the residual
    (``residual`` [rad/s per feature unit]) and the sheer difference (``sheer`` [rad per unit]).
    Learnt once per cell from a contact-free calibration motion (:func:`fit_motion_thresholds`),
    kept in a ``thresholds_file`` and reused by every run."""

    residual: np.ndarray
    sheer: np.ndarray
    joint_names: tuple[str, ...] = ()
    meta: dict | None = None

    def rise(
        self, v: np.ndarray, a: np.ndarray, away: float = 0.0
    ) -> tuple[np.ndarray, np.ndarray]:
        """Per-joint rise of the residual [rad/s] and sheer [rad] thresholds at expected velocity
        ``v`` [rad/s] and acceleration ``a`` [rad/s^2], ``away`` [rad] from the rest pose."""
        f = motion_features(v, a, away)
        return (f * self.residual).sum(1), (f * self.sheer).sum(1)

    def as_dict(self) -> dict:
        return {
            "format": THRESHOLDS_FORMAT,
            "features": list(MOTION_FEATURES),
            "joints": list(self.joint_names),
            "residual": [[round(float(x), 6) for x in row] for row in self.residual],
            "sheer": [[round(float(x), 7) for x in row] for row in self.sheer],
            **({"calibration": self.meta} if self.meta else {}),
        }

    @classmethod
    def from_dict(cls, d: Mapping, joint_names: tuple[str, ...] | None = None) -> MotionThresholds:
        """Read :meth:`as_dict`'s form; ValueError (one line) when it is not that, or when it
        was learnt for other joints than ``joint_names``."""
        if not isinstance(d, Mapping) or d.get("format") != THRESHOLDS_FORMAT:
            raise ValueError(f"not a thresholds file (format: '{THRESHOLDS_FORMAT}' expected)")
        if list(d.get("features", [])) != list(MOTION_FEATURES):
            raise ValueError(f"features {d.get('features')} differ from {list(MOTION_FEATURES)}")
        names = tuple(d.get("joints") or ())
        if joint_names is not None and names != tuple(joint_names):
            raise ValueError(f"learnt for joints {list(names)}, this arm has {list(joint_names)}")
        shape = (len(names), len(MOTION_FEATURES))
        try:
            r = np.array(d["residual"], float)
            sh = np.array(d["sheer"], float)
        except (KeyError, TypeError, ValueError) as e:
            raise ValueError(f"residual / sheer coefficients unreadable ({e})") from None
        for name, c in (("residual", r), ("sheer", sh)):
            if c.shape != shape or not np.isfinite(c).all() or (c < 0).any():
                raise ValueError(f"{name}: expected {shape} finite non-negative coefficients")
        return cls(r, sh, names, d.get("calibration"))

    def save(self, path) -> None:
        from pathlib import Path

        import yaml

        Path(path).write_text(yaml.safe_dump(self.as_dict(), sort_keys=False))

    @classmethod
    def load(cls, path, joint_names: tuple[str, ...] | None = None) -> MotionThresholds:
        """The thresholds file at ``path``; ValueError naming the file on any problem."""
        from .files import read_yaml

        try:
            return cls.from_dict(read_yaml(path, "thresholds file"), joint_names)
        except ValueError as e:  # FileError is one
            raise ValueError(f"thresholds_file {path}: {e}") from None


def fit_motion_thresholds(
    features: np.ndarray, excess: np.ndarray, safety: float = 1.5
) -> np.ndarray:
    """The least rise that covers every sample: per joint ``j`` the non-negative ``c_j`` that
    minimises the summed rise ``sum_i features[i, j] . c_j`` subject to
    ``features[i, j] . c_j >= excess[i, j]`` (a linear programme), times ``safety``.

    Args:
        features: ``(m, n, 5)`` :func:`motion_features` of ``m`` contact-free samples.
        excess: ``(m, n)`` how far each sample's ``|r|`` (or ``|sheer|``) exceeded the rest
            threshold (0 where it did not).
    Returns: ``(n, 5)`` coefficients.
    """
    from scipy.optimize import linprog

    F, e = np.asarray(features, float), np.asarray(excess, float)
    m, n, k = F.shape
    out = np.zeros((n, k))
    for j in range(n):
        # a sample at the rest pose and at rest cannot be covered by a rise (the rest thresholds
        # hold there): left out
        rows = (e[:, j] > 0) & (F[:, j].sum(1) > 1e-3)
        if not rows.any():
            continue
        A = F[rows, j]
        res = linprog(
            F[:, j].sum(0) + 1e-9,
            A_ub=-A,
            b_ub=-e[rows, j],
            bounds=[(0, None)] * k,
            method="highs",
        )
        if not res.success:
            raise ValueError(f"joint {j + 1}: the threshold fit failed ({res.message})")
        out[j] = res.x
    return safety * out


def learn_motion_thresholds(
    runs: list[tuple[list, tuple[Thresholds, Thresholds]]],
    safety: float = 1.5,
    joint_names: tuple[str, ...] = (),
    meta: dict | None = None,
) -> MotionThresholds:
    """:class:`MotionThresholds` from contact-free runs: each the :class:`ContactSample` s of a
    monitor with no motion term (``motion_margin`` 0, no ``thresholds_file``) and that run's rest
    thresholds (residual, sheer). Every tested sample's excess over its run's rest threshold, on
    each joint the estimator saw, is covered, times ``safety`` — but for the samples while a
    joint's view changes: the thresholds are the steady estimation error's; a re-converging
    estimate is the dominance test's to refuse (covering it would blunt every joint)."""
    F, ex_r, ex_s = [], [], []
    for samples, (th_r, th_s) in runs:
        use = [s for s in samples if s.tested and not s.reacquiring and s.v_exp is not None]
        if not use:
            continue
        seen = np.array([s.observable for s in use], bool)
        F.append(np.array([motion_features(s.v_exp, s.a_exp, s.away) for s in use]))
        ex_r.append(np.maximum(np.abs([s.r for s in use]) - th_r.contact, 0.0) * seen)
        ex_s.append(np.maximum(np.abs([s.sheer for s in use]) - th_s.contact, 0.0) * seen)
    m = sum(len(f) for f in F)
    if m < 30:
        raise ValueError(
            f"only {m} tested samples in the calibration motion (need 30: is it long enough, "
            "and does the arm move after the rest window?)"
        )
    F = np.concatenate(F)
    return MotionThresholds(
        fit_motion_thresholds(F, np.concatenate(ex_r), safety),
        fit_motion_thresholds(F, np.concatenate(ex_s), safety),
        tuple(joint_names),
        meta,
    )


@dataclass(frozen=True)
class ContactParams:
    """The contact_detector parameters (the node declares these; replay builds the same)."""

    K: float = param(10.0, "residual observer gain", "1/s", low=0.01)
    calibration_s: float = param(1.0, "contact-free window the thresholds come from", "s", low=0.1)
    calibration_delay_s: float = param(
        1.0, "start of that window after the home hold", "s", low=0.0
    )
    k_contact: float = param(6.0, "contact threshold, multiple of the observed spread", low=0.0)
    k_stop: float = param(12.0, "stop threshold, multiple of the observed spread", low=0.0)
    sheer_k: float = param(6.0, "sheer threshold, multiple of the observed spread", low=0.0)
    sheer_floor_deg: float = param(0.2, "least sheer threshold", "deg", low=0.0)
    residual_floor: float = param(0.01, "least residual threshold", "rad/s", low=0.0)
    combine: str = param("same_joint", "how residual and sheer combine", choices=COMBINE)
    refractory_s: float = param(0.5, "no new event this long after a contact ended", "s", low=0)
    actuator_bandwidth: float = param(
        15.0, "first-order lag of the expected motion (the servos')", "1/s", low=0.01
    )
    motion_margin: float = param(
        0.25, "threshold rise per unit of expected joint speed", "s", low=0.0
    )
    reacquire_s: float = param(
        0.3, "no new contact this long after observability changes", "s", low=0.0
    )
    reacquire_joints: str = param(
        "moved",
        "the joints whose tests re-acquiring mutes: those whose observability changed and those "
        "the change moved over their sheer threshold at once (moved), the changed alone "
        "(changed), those and every joint distal of them (distal), or every joint (all)",
        choices=REACQUIRE,
    )
    max_gap_s: float = param(
        0.2, "an estimate gap longer than this (and than gap_intervals) restarts the residual", "s"
    )
    gap_intervals: float = param(
        3.0,
        "an estimate gap is also longer than this many typical estimate intervals (the running "
        "median of the last 30): a slower camera's frame period is not a dropout",
        low=1.0,
    )
    opposed: bool = param(
        True, "same_joint: the joint's residual and sheer difference of opposite signs"
    )
    confirm: int = param(2, "successive samples the test must hold", low=1, high=30)
    jump_speed: float = param(
        0.0,
        "an estimate moving faster than this x the velocity limit is an estimation jump: no new "
        "contact for reacquire_s (0: off; a push that throws the arm moves it that fast too)",
        low=0.0,
    )
    lost_motion: float = param(
        0.6,
        "a joint moving faster than lost_min_speed that lost this fraction of its expected speed "
        "(its residual), alone among the joints, is in contact whatever the thresholds (0: off)",
        low=0.0,
        high=1.0,
    )
    lost_min_speed: float = param(0.1, "least expected speed for the lost-motion test", "rad/s")
    dominance: float = param(
        2.0, "same_joint: the joint's sheer difference at least this x every other's (0: off)",
        low=0.0,
    )  # fmt: skip
    thresholds_file: str = param(
        "", "the cell's motion thresholds (visarm contact calibrate); empty: motion_margin"
    )


@dataclass
class ContactSample:
    """What one estimate gave: residual [rad/s], sheer difference [rad], the new event (or None),
    the thresholds when they were calibrated by this very sample, and the contact state (None
    while calibrating)."""

    t: float
    r: np.ndarray
    sheer: np.ndarray
    event: dict | None = None
    thresholds: tuple[Thresholds, Thresholds] | None = None
    in_contact: bool | None = None
    v_exp: np.ndarray | None = None
    a_exp: np.ndarray | None = None
    observable: np.ndarray | None = None
    probing: bool = False
    tested: bool = False  # the detector tested it (calibrated; not probing, not every joint muted)
    reacquiring: bool = False  # some joint's view changed within reacquire_s (its test muted)
    away: float = 0.0  # [rad] the expected pose's largest joint distance from the rest pose


class ContactMonitor:
    """Estimated joint positions + the controller's reference -> contact residuals and events.

    The expected motion is the reference through a first-order actuator lag (bandwidth
    ``actuator_bandwidth`` [1/s], the position servos'), so accelerating is not a contact.
    Thresholds come from a contact-free window of ``calibration_s`` starting
    ``calibration_delay_s`` after ``home_hold_s`` from the first reference (``k_contact`` /
    ``k_stop`` x the observed spread per joint, floors ``residual_floor`` [rad/s] and
    ``sheer_floor_deg``), plus a motion term: while the arm is expected to move at speed
    ``v = max_j |qd_exp_j|`` every residual threshold rises by ``motion_margin * v`` and every
    sheer threshold by ``motion_margin * v / actuator_bandwidth`` — fast motions excite
    servo-model and estimation errors (estimator lag, cross-talk into other joints) the
    rest-time window cannot show, while a blocked joint loses all of its commanded speed.

    Joints the estimator flags unobservable (held at their last value) take no part in the tests,
    and for ``reacquire_s`` [s] after a joint's observability changes the tests of the joints
    ``reacquire_joints`` names cannot fire (after estimates resume from a gap longer than
    ``max_gap_s`` [s] and ``gap_intervals`` typical intervals, which also restarts the
    residual: every joint's): a joint seen again makes
    the estimate re-converge, which moves it (and the joints coupled with it) like a push would
    (measured: a 1.3 deg step on q7 when q5 came into view, wave_q1). By default
    (``moved``) the muted joints are the changed ones and those the change stepped over their
    sheer threshold in that very estimate; the others stay watched while a joint's view
    flickers (muting every joint, a brake on q3 went unseen for 300 ms while q4-q6 came in and
    out of view), and a contact builds up over estimates rather than stepping with a change.

    Args:
        n: joints; home_hold_s: the scenario's home hold [s]; params: :class:`ContactParams`
        (or a mapping of overrides).
    Event joints are 1-based (``q1`` = 1) as published.
    """

    def __init__(
        self,
        n: int,
        home_hold_s: float,
        params: ContactParams | Mapping | None = None,
        joint_names: tuple[str, ...] | None = None,
        velocity_limit: np.ndarray | None = None,
    ):
        if not isinstance(params, ContactParams):
            params = build(ContactParams, params)
        self.params = params
        self.p = p = as_dict(params, ContactParams)
        self.motion: MotionThresholds | None = None
        if p["thresholds_file"]:
            self.motion = MotionThresholds.load(p["thresholds_file"], joint_names)
            if len(self.motion.residual) != n:
                raise ValueError(
                    f"thresholds_file {p['thresholds_file']}: {len(self.motion.residual)} "
                    f"joints, this arm has {n}"
                )
        self.v_exp: np.ndarray | None = None
        self.v_limit = None if velocity_limit is None else np.asarray(velocity_limit, float)
        self.q_last: np.ndarray | None = None
        self.q_rest: np.ndarray | None = None  # ... and their mean: the rest pose
        self.res = KinematicResidual(n, p["K"])
        self._new_calibrators()  # the rest window's statistics and estimates (cal_q) ...
        # the calibration window counts from the first reference (the task's start: 0 in a
        # simulated run, the controller's start on a real arm's clock)
        self._cal_after = float(home_hold_s) + p["calibration_delay_s"]
        self.t_cal_start: float | None = None
        self.det: ContactDetector | None = None
        self.ref: list[tuple[float, np.ndarray]] = []  # (t, q_des), newest last
        self.q_exp, self.t_exp = None, None
        self.seen: np.ndarray | None = None  # observability of the previous estimate
        self.quiet_until: np.ndarray | None = None  # per joint: re-acquiring until [s]
        self.sheer_last: np.ndarray | None = None  # the previous tested estimate's
        self.intervals: list[float] = []  # [s] between the last estimates

    def _new_calibrators(self) -> None:
        """The rest window's statistics, empty: residuals, sheer differences, poses."""
        p = self.p
        self.cal_r = ThresholdCalibrator(p["k_contact"], p["k_stop"], p["residual_floor"])
        self.cal_s = ThresholdCalibrator(
            p["sheer_k"], 2 * p["sheer_k"], np.radians(p["sheer_floor_deg"])
        )
        self.cal_q: list[np.ndarray] = []

    def _reacquire(self, t: float, changed: np.ndarray) -> None:
        """Mute the tests of the joints ``reacquire_joints`` names for ``reacquire_s`` [s]
        after ``changed`` (per joint: its observability changed, or its estimate jumped)."""
        if not changed.any():
            return
        scope = self.p["reacquire_joints"]
        if scope == "all":
            changed = np.ones_like(changed)
        elif scope == "distal":
            changed = np.arange(len(changed)) >= int(np.argmax(changed))
        self.quiet_until[changed] = t + self.p["reacquire_s"]

    def _gap(self, dt: float) -> bool:
        """Whether ``dt`` [s] since the previous estimate is a gap (a dropout); the first
        interval is not (nothing to tell a camera's period from yet)."""
        typical = float(np.median(self.intervals)) if self.intervals else np.inf
        self.intervals = [*self.intervals[-29:], dt]
        return dt > max(self.p["max_gap_s"], self.p["gap_intervals"] * typical)

    def add_reference(self, t: float, q_des: np.ndarray, probing: bool = False) -> None:
        """The controller's reference at ``t`` [s] (in time order); ``probing``: the constraint
        explorer drives it (its moves seek contact on purpose: residuals go on, no events)."""
        if self.t_cal_start is None:
            self.t_cal_start = float(t) + self._cal_after
        self.ref.append((float(t), np.asarray(q_des, float), bool(probing)))
        del self.ref[:-500]

    def _reference_at(self, t: float):
        for tr, q, probing in reversed(self.ref):
            if tr <= t + 1e-9:
                return q, probing
        return None, False

    def lost_motion(self, v: np.ndarray, r: np.ndarray, sheer: np.ndarray) -> np.ndarray:
        """Per joint: it is expected to move faster than ``lost_min_speed`` [rad/s], its residual
        says it lost at least ``lost_motion`` of that speed, it lags behind its expected motion
        by more than its rest sheer threshold (and the detector's ``dominance`` applies). What a
        brake or an obstacle does to a moving joint, and what estimation errors rarely do: they
        move while the joint moves (a fraction of its speed) or shift the motion onto a coupled
        joint (whose own sheer difference then grows)."""
        p = self.p
        if p["lost_motion"] <= 0 or self.det is None:
            return np.zeros(len(v), bool)
        sg = np.sign(v)
        return (
            (np.abs(v) > p["lost_min_speed"])
            & (r * sg > p["lost_motion"] * np.abs(v))
            & (-sheer * sg > self.det.q_thresh)
        )

    def update(
        self,
        t: float,
        q: np.ndarray,
        observable: np.ndarray | None = None,
        recalibrated: bool = False,
    ) -> ContactSample | None:
        """One estimate ``q`` [rad] at ``t`` [s] (``observable``: the estimator's per-joint flags,
        None = all; ``recalibrated``: the first since the estimator refined its calibration,
        handled as estimates resuming after a gap: its step is not the arm's motion); None while
        no reference at or before ``t`` is known."""
        q_des, probing = self._reference_at(t)
        if q_des is None:
            return None
        q = np.asarray(q, float)
        seen = np.ones(len(q), bool) if observable is None else np.asarray(observable, bool)
        if self.quiet_until is None:
            self.quiet_until = np.full(len(q), -np.inf)
        changed = np.zeros(len(q), bool) if self.seen is None else seen != self.seen
        self._reacquire(t, changed)
        self.seen = seen
        if self.v_limit is not None and self.q_last is not None and self.p["jump_speed"] > 0:
            step = np.abs(q - self.q_last) * seen  # faster than the arm can move:
            self._reacquire(
                t, step > self.p["jump_speed"] * self.v_limit * max(t - self.t_exp, 1e-3)
            )
        self.q_last = q
        opened = self.t_cal_start is not None and t >= self.t_cal_start
        if recalibrated and self.det is None and opened:
            # inside the rest window: its samples so far are of the old calibration, and a
            # closed-loop controller now moves the arm to where the refined estimate puts the
            # reference; the window starts again once that settled, as after the home hold
            self.t_cal_start = t + self.p["calibration_delay_s"]
            self._new_calibrators()
        if self.t_exp is not None and (self._gap(t - self.t_exp) or recalibrated):
            # estimates resume after a gap (camera dropout, markers lost): the arm was held or
            # moved unseen meanwhile; start the residual and the expected motion afresh from here
            self.res = KinematicResidual(len(q), self.p["K"])
            self.q_exp, self.v_exp = None, None
            self.quiet_until[:] = t + self.p["reacquire_s"]
        a = self.p["actuator_bandwidth"]
        if self.q_exp is None:
            self.q_exp, self.t_exp = q.copy(), t
        dt = max(t - self.t_exp, 0.0)
        self.q_exp = (self.q_exp + a * dt * q_des) / (1 + a * dt)
        self.t_exp = t
        v = a * (q_des - self.q_exp)
        acc = (v - self.v_exp) / dt if self.v_exp is not None and dt > 0 else np.zeros_like(v)
        self.v_exp = v
        r = self.res.update(t, q, v)
        out = ContactSample(t, r, q - self.q_exp, v_exp=v, a_exp=acc, observable=seen)
        out.probing = probing
        if self.det is None:
            if t >= self.t_cal_start:
                self.cal_r.add(r)
                self.cal_q.append(q)
                self.cal_s.add(out.sheer)
            if t >= self.t_cal_start + self.p["calibration_s"] and len(self.cal_r.samples) >= 5:
                th, sh = self.cal_r.thresholds(), self.cal_s.thresholds()
                self.det = ContactDetector(
                    th,
                    sh.contact,
                    self.p["combine"],
                    refractory_s=self.p["refractory_s"],
                    opposed=self.p["opposed"],
                    confirm=self.p["confirm"],
                    dominance=self.p["dominance"],
                )
                out.thresholds = (th, sh)
                self.q_rest = np.mean(self.cal_q, axis=0)
            return out
        out.away = float(np.max(np.abs(self.q_exp - self.q_rest)))
        if self.motion is not None:
            m_r, m_s = self.motion.rise(v, acc, out.away)
        else:
            m_r = self.p["motion_margin"] * float(np.max(np.abs(v)))
            m_s = m_r / a
        if changed.any() and self.p["reacquire_joints"] == "moved" and self.sheer_last is not None:
            # the estimate re-solved with other plates: a joint it moved at once by more than
            # its threshold re-converges too (q7 stepped 1.3 deg as q5 went out of view)
            step = np.abs(out.sheer - self.sheer_last) > self.det.q_thresh + m_s
            self._reacquire(t, step & seen)
        self.sheer_last = out.sheer
        mute = t < self.quiet_until  # re-acquiring: those joints' estimates re-converge
        if probing or mute.all():  # exploring: contacts are the point of the moves, not events
            out.in_contact = self.det.in_contact
            return out
        out.tested, out.reacquiring = True, bool(mute.any())
        # an unseen joint's own tests cannot fire (its estimate is held), but its sheer difference
        # (the motion the estimator could not see) competes in the dominance test: the seen
        # joints coupled with it absorb that motion (a 1.1 deg step on q4 while q3 was unseen)
        r, sheer = out.r, out.sheer
        ev = self.det.update(t, r, sheer, m_r, m_s, self.lost_motion(v, r, sheer), mute | ~seen)
        if ev is not None:
            ev = dict(ev, joints=[j + 1 for j in ev["joints"]], first=ev["first"] + 1)
        out.event, out.in_contact = ev, self.det.in_contact
        return out
