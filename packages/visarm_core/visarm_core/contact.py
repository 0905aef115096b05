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
    """

    def __init__(
        self,
        thresholds: Thresholds,
        q_thresh: np.ndarray,
        combine: str = "both",
        release: float = 0.5,
        refractory_s: float = 0.5,
    ):
        if combine not in COMBINE:
            raise ValueError(f"combine must be {', '.join(COMBINE)}, got '{combine}'")
        self.th, self.q_thresh, self.combine = thresholds, np.asarray(q_thresh, float), combine
        self.release, self.refractory = release, refractory_s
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
        margin_r: float = 0.0,
        margin_sheer: float = 0.0,
    ) -> dict | None:
        """Feed one sample; returns the new event (dict) when a contact starts, else None.

        ``margin_r`` [rad/s] / ``margin_sheer`` [rad] raise every threshold for this sample (the
        motion-dependent part of the expected error, see :class:`ContactMonitor`).
        While a contact lasts, a joint whose residual newly crosses its threshold is added to it
        and reported as an event with ``"extends": True`` (e.g. a second brake engaging during
        the first one's contact); such events are not new contacts.
        """
        th_c, th_s = self.th.contact + margin_r, self.th.stop + margin_r
        ar, asd = np.abs(r), np.abs(sheer)
        res_hi, sh_hi = ar > th_c, asd > self.q_thresh + margin_sheer
        fire = {
            "both": res_hi.any() and sh_hi.any(),
            "same_joint": (res_hi & sh_hi).any(),
            "residual": res_hi.any(),
            "sheer": sh_hi.any(),
        }[self.combine]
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
            ev = {
                "t": t,
                "joints": [int(j) for j in joints if res_hi[j]],
                "first": int(joints[0]),
                "stop": self.stop,
                "extends": False,
            }
            self.joints = set(ev["joints"])
            self.events.append(ev)
            return ev
        return None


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
    max_gap_s: float = param(0.2, "an estimate gap longer than this restarts the residual", "s")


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
    and for ``reacquire_s`` [s] after any joint's observability changes, or after estimates resume
    from a gap longer than ``max_gap_s`` [s] (which also restarts the residual), no new contact
    is declared: a joint seen again makes the estimate re-converge, which moves it (and the
    joints coupled with it) like a push would (measured: a 1.3 deg step on q7 when q5 came into
    view, wave_q1).

    Args:
        n: joints; home_hold_s: the scenario's home hold [s]; params: :class:`ContactParams`
        (or a mapping of overrides).
    Event joints are 1-based (``q1`` = 1) as published.
    """

    def __init__(self, n: int, home_hold_s: float, params: ContactParams | Mapping | None = None):
        if not isinstance(params, ContactParams):
            params = build(ContactParams, params)
        self.params = params
        self.p = p = as_dict(params, ContactParams)
        self.res = KinematicResidual(n, p["K"])
        self.cal_r = ThresholdCalibrator(p["k_contact"], p["k_stop"], p["residual_floor"])
        self.cal_s = ThresholdCalibrator(
            p["sheer_k"], 2 * p["sheer_k"], np.radians(p["sheer_floor_deg"])
        )
        # the calibration window counts from the first reference (the task's start: 0 in a
        # simulated run, the controller's start on a real arm's clock)
        self._cal_after = float(home_hold_s) + p["calibration_delay_s"]
        self.t_cal_start: float | None = None
        self.det: ContactDetector | None = None
        self.ref: list[tuple[float, np.ndarray]] = []  # (t, q_des), newest last
        self.q_exp, self.t_exp = None, None
        self.seen: np.ndarray | None = None  # observability of the previous estimate
        self.quiet_until = -np.inf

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

    def update(
        self, t: float, q: np.ndarray, observable: np.ndarray | None = None
    ) -> ContactSample | None:
        """One estimate ``q`` [rad] at ``t`` [s] (``observable``: the estimator's per-joint flags,
        None = all); None while no reference at or before ``t`` is known."""
        q_des, probing = self._reference_at(t)
        if q_des is None:
            return None
        q = np.asarray(q, float)
        seen = np.ones(len(q), bool) if observable is None else np.asarray(observable, bool)
        if self.seen is not None and (seen != self.seen).any():
            self.quiet_until = t + self.p["reacquire_s"]
        self.seen = seen
        if self.t_exp is not None and t - self.t_exp > self.p["max_gap_s"]:
            # estimates resume after a gap (camera dropout, markers lost): the arm was held or
            # moved unseen meanwhile; start the residual and the expected motion afresh from here
            self.res = KinematicResidual(len(q), self.p["K"])
            self.q_exp = None
            self.quiet_until = t + self.p["reacquire_s"]
        a = self.p["actuator_bandwidth"]
        if self.q_exp is None:
            self.q_exp, self.t_exp = q.copy(), t
        dt = max(t - self.t_exp, 0.0)
        self.q_exp = (self.q_exp + a * dt * q_des) / (1 + a * dt)
        self.t_exp = t
        r = self.res.update(t, q, a * (q_des - self.q_exp))
        out = ContactSample(t, r, q - self.q_exp)
        if self.det is None:
            if t >= self.t_cal_start:
                self.cal_r.add(r)
                self.cal_s.add(out.sheer)
            if t >= self.t_cal_start + self.p["calibration_s"] and len(self.cal_r.samples) >= 5:
                th, sh = self.cal_r.thresholds(), self.cal_s.thresholds()
                self.det = ContactDetector(
                    th, sh.contact, self.p["combine"], refractory_s=self.p["refractory_s"]
                )
                out.thresholds = (th, sh)
            return out
        if (
            probing or t < self.quiet_until
        ):  # exploring: contacts are the point of the moves, not events;
            out.in_contact = self.det.in_contact  # re-acquiring: the estimate is re-converging
            return out
        v = float(np.max(np.abs(a * (q_des - self.q_exp))))
        m = self.p["motion_margin"] * v
        ev = self.det.update(t, np.where(seen, r, 0.0), np.where(seen, out.sheer, 0.0), m, m / a)
        if ev is not None:
            ev = dict(ev, joints=[j + 1 for j in ev["joints"]], first=ev["first"] + 1)
        out.event, out.in_contact = ev, self.det.in_contact
        return out
