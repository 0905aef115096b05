"""The estimation pipeline of one run, ROS-free: camera calibration from the
home views, per-frame estimation over all cameras, loss and recovery.

Used by the state_estimator node, by ``visarm replay`` and by the benchmark,
so the three behave identically.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Mapping

import numpy as np
import yaml

from .camera import FrameTiming
from .estimation import (
    Estimate,
    MarkerModel,
    Observation,
    TooFewMarkers,
    VelocityFilter,
    calibrate_extrinsic,
    make_estimator,
    project,
)
from .files import read_yaml
from .lens import scenario_lens
from .model import RobotModel
from .params import as_dict, build, param
from .robots import deg_to_q, get_robot
from .scenario import MarkerConfig, Scenario


@dataclass
class View:
    """One camera's detections in one frame: intrinsics [px], corners, unambiguous poses, flip
    candidates, the image's ``(width, height)`` [px] (None: not known)."""

    K: np.ndarray
    corners: dict[int, np.ndarray]
    poses: dict[int, np.ndarray] = field(default_factory=dict)
    ambiguous: dict[int, tuple] = field(default_factory=dict)
    size: tuple[int, int] | None = None


@dataclass(frozen=True)
class PipelineParams:
    """The state_estimator parameters that shape the pipeline: the node declares these,
    ``visarm replay`` and the benchmarks build the same object (so one change reaches all)."""

    method: str = param(
        "reprojection", "per-frame estimator", choices=("reprojection", "full", "chained")
    )
    min_markers: int = param(2, "fewest markers seen for an estimate", low=1)
    iterations: int = param(6, "iterated Kalman update iterations per frame", low=1)
    huber_px: float = param(2.0, "Huber threshold of the reprojection residual", "px", low=0.01)
    pixel_std: float = param(
        0.5,
        "corner measurement 1-sigma, the noise fresh in every frame (each plate's placement "
        "error apart, with placement_in_update)",
        "px",
        low=1e-3,
    )
    accel_std: float = param(
        3.0, "constant-velocity model acceleration noise", "rad/s^2", low=1e-3
    )
    view_weighting: bool = param(True, "weight corners by viewing angle and plate size")
    refine_frames: int = param(30, "moving frames of the extrinsics/marker refinement", low=0)
    refine_spaced_frames: int = param(
        30,
        "moving frames added to the refinement after its refine_frames, each refine_spacing_deg "
        "from the last (poses apart, not one second of one motion); 0: none",
        low=0,
    )
    refine_spacing_deg: float = param(
        4.0,
        "how far the arm moves on some joint between two of the refinement's spaced frames",
        "deg",
        low=0.0,
    )
    reinit_px: float = param(
        5.0, "reprojection error that triggers a multi-start search", "px", low=0.0
    )
    outlier_px: float = param(
        25.0,
        "a plate this far (RMS) from where the last estimate puts it, and 4x the others' median, "
        "is left out of the frame: a misread id or a plate hidden in part (0: keep all)",
        "px",
        low=0.0,
    )
    calibration_frames: int = param(10, "home views averaged for each camera's extrinsic", low=1)
    coast_s: float = param(
        0.5,
        "a loss of view (too few markers seen) this short keeps the joint filter, which predicts "
        "through it; a longer one, or an estimate inconsistent with the images, restarts it "
        "(0: every loss restarts it)",
        "s",
        low=0.0,
    )
    marker_std_mm: float = param(
        5.0,
        "marker placement prior, translation: the refinement's (and with placement_in_update "
        "each plate's corner covariance; <= 0: the placements trusted, no refinement)",
        "mm",
    )
    marker_std_deg: float = param(
        3.0,
        "marker placement prior, rotation: the refinement's (and with placement_in_update "
        "each plate's corner covariance; <= 0: the placements trusted, no refinement)",
        "deg",
    )
    placement_in_update: bool = param(
        True,
        "count the marker placement prior in the joint filter's update: each plate's placement "
        "error as a constant bias of its corners (a consider state), so weakly seen joints "
        "follow the motion model, not a biased view, and the 1-sigma is honest about it "
        "(off: the placements trusted in the update)",
    )
    model_offset_std_deg: float = param(
        0.0,
        "the arm model's calibration: prior of each joint's zero offset (<= 0: the URDF is "
        "trusted, no model calibration; 2 suits an arm whose zeros are set by hand)",
        "deg",
    )
    model_length_std_mm: float = param(
        5.0, "the arm model's calibration: prior of each link length's error", "mm", low=1e-3
    )
    estimate_base: str = param(
        "auto",
        "estimate the base's translation (auto: base motion and >= 2 cameras)",
        choices=("auto", "always", "never"),
    )
    base_accel_std: float = param(2.0, "base acceleration noise", "m/s^2", low=1e-3)
    cold_start: str = param(
        "auto",
        "extrinsics from base plates and the joints from one view, the arm anywhere (auto: when"
        " the markers include a plate on the base or the cell; never: the home hold)",
        choices=("auto", "never"),
    )


def marker_std_of(p: PipelineParams) -> tuple[float, float] | None:
    """The marker-placement prior ``(sigma_t [m], sigma_r [rad])`` of state_estimator parameters
    (``marker_std_mm`` / ``marker_std_deg``; either <= 0 turns the placement refinement off)."""
    mm_, deg = p.marker_std_mm, p.marker_std_deg
    return (mm_ / 1000, float(np.radians(deg))) if mm_ > 0 and deg > 0 else None


def model_std_of(p: PipelineParams) -> tuple[float, float] | None:
    """The arm-model calibration's priors ``(sigma_offset [rad], sigma_length [m])`` of
    state_estimator parameters (None: ``model_offset_std_deg`` <= 0, no model calibration)."""
    if p.model_offset_std_deg <= 0:
        return None
    return float(np.radians(p.model_offset_std_deg)), p.model_length_std_mm / 1000


#: what the model calibration's report calls identified: a 1-sigma posterior this narrow
#: (the issue's targets are 0.2 deg and 1 mm) and narrower than half its prior
IDENTIFIED_OFFSET_RAD, IDENTIFIED_LENGTH_M = float(np.radians(0.1)), 0.0005


def pipeline_from_params(
    scenario: Scenario,
    params: PipelineParams | Mapping,
    extrinsics: dict | None = None,
    arm_model: tuple[np.ndarray, np.ndarray] | None = None,
    background_refine: bool = False,
) -> "FramePipeline":
    """The :class:`FramePipeline` of state_estimator parameters (a mapping: other keys ignored,
    missing ones the defaults; ParamError on a bad value), with saved extrinsics and arm model
    calibration (:func:`load_calibration`) if any; ``background_refine``: see there (real
    time)."""
    if not isinstance(params, PipelineParams):
        params = build(PipelineParams, params, strict=False)
    p = as_dict(params, PipelineParams)
    ours = p["method"] == "reprojection"
    kw = {"min_markers": int(p["min_markers"])}
    if ours:
        kw.update(
            iterations=int(p["iterations"]),
            huber_px=float(p["huber_px"]),
            pixel_std=float(p["pixel_std"]),
            accel_std=float(p["accel_std"]),
            view_weighting=bool(p["view_weighting"]),
            # the base's rotation (estimated only with a marker on the base) gets half the
            # translation's acceleration noise, in rad/s^2
            base_accel_std=(float(p["base_accel_std"]), float(p["base_accel_std"]) / 2),
        )
    return FramePipeline(
        scenario,
        p["method"],
        cold_start=p["cold_start"] == "auto",
        calibration_frames=int(p["calibration_frames"]),
        reinit_px=float(p["reinit_px"]),
        outlier_px=float(p["outlier_px"]),
        coast_s=float(p["coast_s"]),
        placement_in_update=bool(p["placement_in_update"]),
        extrinsics=extrinsics,
        arm_model=arm_model,
        background_refine=background_refine,
        refine_frames=int(p["refine_frames"]) if ours else 0,
        refine_spaced_frames=int(p["refine_spaced_frames"]) if ours else 0,
        refine_spacing_deg=float(p["refine_spacing_deg"]),
        marker_std=marker_std_of(params) if ours else None,
        model_std=model_std_of(params) if ours else None,
        estimate_base={"auto": None if ours else False, "always": True, "never": False}[
            p["estimate_base"]
        ],
        **kw,
    )


def model_report(fit, frames: int) -> str:
    """One line on the arm model's calibration (an :class:`estimation.ModelFit`): the errors
    found where the views identified them, and what they could not tell."""
    ok_o, ok_l = fit.identified(IDENTIFIED_OFFSET_RAD, IDENTIFIED_LENGTH_M)
    found = [
        f"q{j + 1} zero {np.degrees(fit.offsets[j]):+.2f} deg" for j in np.flatnonzero(ok_o)
    ] + [f"q{j + 1} origin {1000 * fit.lengths[j]:+.1f} mm" for j in np.flatnonzero(ok_l)]
    weak = [
        f"q{j + 1} zero (+-{np.degrees(fit.offset_std[j]):.2f} deg)"
        for j in np.flatnonzero(~ok_o & ~np.isnan(fit.offset_std))
    ] + [
        f"q{j + 1} origin (+-{1000 * fit.length_std[j]:.1f} mm)"
        for j in np.flatnonzero(~ok_l & ~np.isnan(fit.length_std))
    ]
    text = f"arm model calibrated over the home views and {frames} moving frames: " + (
        ", ".join(found) if found else "nothing identified"
    )
    if weak:
        text += "; not identified in these views (kept near the URDF's): " + ", ".join(weak)
    return text


class FramePipeline:
    """Frames in, estimates out.

    Args:
        scenario: validated scenario (robot, markers, cameras, home, home_hold_s).
        method: ``reprojection`` | ``full`` | ``chained``.
        markers: the estimator's marker model (default: the scenario's).
        calibration_frames: home views averaged per camera for ``cT_0``.
        reinit_px: after a loss, a reprojection error above this triggers a
            multi-start search.
        coast_s: a loss of view (too few markers) at most this long [s] since the last estimate
            keeps the estimator's filter, which predicts through the gap: restarting it at a
            one-frame gap let the next few-plate view alone decide the joints it sees weakly
            (placement 17 of the bench: 2 deg steps on q1 and q3 at each such gap; its figure
            barely moved, the drift between the gaps remains). A longer gap, or a loss from an
            estimate that contradicts the images, restarts it from the last estimate.
        extrinsics: known ``{camera: T_cam_base}`` (skips calibration).
        arm_model: a known calibration of the arm's model, ``(zero offsets [rad], origin
            lengths [m])`` (:meth:`RobotModel.set_correction`), saved with the extrinsics.
        refine_frames: after calibration, bundle-adjust the extrinsics over the
            home views and the first moving frames, after 10, 20, 40, ... and
            finally this many of them (0 = off).
        refine_spaced_frames: after those, this many more, each once the estimate has moved
            ``refine_spacing_deg`` [deg] on some joint since the last that joined, and a
            refinement over them all when they are in: the adjustment then sees the arm in poses
            that differ (the first ``refine_frames`` are a second of one motion). Only the
            spaced frames wait for motion: the first refinements come as early as before.
        marker_std: ``(sigma_t [m], sigma_r [rad])`` prior of the marker-placement
            error: the bundle adjustment also corrects every marker's placement
            on its link (None = trust the marker model).
        placement_in_update: the ``reprojection`` estimator's update also counts
            ``marker_std`` (its ``placement_std``): each plate's placement error is a constant
            bias of its corners, carried by the filter as a consider state
            (:class:`estimation.ConsiderUpdate`): more accurate where a view tells a joint only
            through one or two plates, as quick to answer a step.
        model_std: ``(sigma_offset [rad], sigma_length [m])`` prior of the arm model's
            errors: the bundle adjustment also calibrates every joint's zero offset and
            origin length (:meth:`RobotModel.set_correction`), and the estimates from then on
            use the calibrated model; its report names what the views could not identify
            (None = trust the URDF).
        estimate_base: estimate the base's displacement from its calibrated pose
            (``reprojection`` only; None = when the scenario declares base
            motion, i.e. the arm stands on a moving platform, and has two or more
            cameras: from one view the base translation is too weakly observable
            and the joints came out worse, 0.56 -> 0.61..0.87 deg). Its translation
            always; its rotation only with a marker on the base (without one a
            tilt of the base is indistinguishable from the shoulder joints).
        cold_start: with plates on the base (or the cell) in the marker model, each camera's
            extrinsic comes from them and the first joints from a global search on one view
            (:mod:`visarm_core.cold_start`): the arm need not start at home. Without base plates
            (or False) the home hold calibrates.
        background_refine: run each refinement on a worker thread and apply its result to
            the first frame after it is done, so that estimates go on meanwhile (real time: a
            30-frame refinement took about 1 s of wall in the graph, 30 frames dropped); False
            (lockstep, benchmarks): at once, between two frames, deterministically.
        est_kw: estimator options.
    """

    def __init__(
        self,
        scenario: Scenario,
        method: str = "reprojection",
        markers: list[MarkerConfig] | None = None,
        calibration_frames: int = 10,
        reinit_px: float = 5.0,
        outlier_px: float = 25.0,
        extrinsics: dict[str, np.ndarray] | None = None,
        coast_s: float = 0.5,
        placement_in_update: bool = False,
        refine_frames: int = 0,
        refine_spaced_frames: int = 0,
        refine_spacing_deg: float = 4.0,
        marker_std: tuple[float, float] | None = None,
        estimate_base: bool | None = False,
        cold_start: bool = False,
        model_std: tuple[float, float] | None = None,
        arm_model: tuple[np.ndarray, np.ndarray] | None = None,
        background_refine: bool = False,
        **est_kw,
    ):
        self.s = scenario
        self.spec = get_robot(scenario.robot)
        self._markers = markers if markers is not None else scenario.markers
        self.mm = MarkerModel(RobotModel(self.spec), self._markers)
        self._layout_placements = dict(self.mm.T_link_marker)  # the refinement's prior mean
        if arm_model is not None:
            self.mm.model.set_correction(*arm_model)
        if (
            estimate_base is None
        ):  # one camera sees the base translation too weakly (bench: worse joints)
            estimate_base = (
                scenario.environment.base_motion is not None and len(scenario.cameras) >= 2
            )
        self.base_dofs: tuple[int, ...] = ()
        if estimate_base:
            if method != "reprojection":
                raise ValueError(
                    f"base estimation needs the reprojection estimator, not '{method}'"
                )
            on_base = any(link == "base" for link in self.mm.link.values())
            self.base_dofs = (0, 1, 2, 3, 4, 5) if on_base else (0, 1, 2)
            est_kw["base_dofs"] = self.base_dofs
        if placement_in_update and method == "reprojection" and marker_std is not None:
            est_kw.setdefault("placement_std", marker_std)  # the plates' prior, in the update
        self.est = make_estimator(method, self.mm, self.spec.lower, self.spec.upper, **est_kw)
        self.q_home = deg_to_q(self.spec, scenario.home_deg)
        self.q_last = self.q_home.copy()
        self.cams = [c.name for c in scenario.cameras]
        self.timing = {c.name: FrameTiming.of(c) for c in scenario.cameras}
        lenses = {c.name: scenario_lens(c) for c in scenario.cameras}
        self.lenses = {k: v for k, v in lenses.items() if v is not None and v.distorted}
        self.T = dict(extrinsics or {})
        self.calib_frames, self.reinit_px = int(calibration_frames), float(reinit_px)
        self.outlier_px, self.coast_s = float(outlier_px), float(coast_s)
        # [s] until when a loss of view keeps the filter (the last estimate's time + coast_s;
        # -inf after a loss the images contradict, or before any estimate)
        self._coast_until = -np.inf
        self.outliers = 0  # plate views left out (see _without_outliers)
        self.frames_in = self.estimates_out = 0  # frames given to add_frame, estimates returned
        self._told_outlier: set = set()
        self._buf: dict[str, list] = {n: [] for n in self.cams}
        self.lost = False
        self.last: Estimate | None = None  # the newest estimate
        self.refine_frames = int(refine_frames)
        self.refine_spaced = int(refine_spaced_frames) if self.refine_frames else 0
        self.refine_spacing = np.radians(float(refine_spacing_deg))
        # refine early (the estimates of the frames before a refinement carry the uncorrected
        # model), then again on more frames: after 10, 20, 40, ... up to refine_frames
        self._refine_at = (
            {min(self.refine_frames, 10 * 2**k) for k in range(12)}
            | ({self.refine_frames + self.refine_spaced} if self.refine_spaced else set())
            if self.refine_frames
            else set()
        )
        self.marker_std, self.model_std = marker_std, model_std
        self.model_fit = None  # the arm model's calibration (estimation.ModelFit), once made
        self.refined_now = False  # True right after the extrinsics were refined (for publishing)
        # True when this frame's estimate is the first with a refined calibration (it may step)
        self.recalibrated_now, self._recalibrated = False, False
        self._home_views: dict[str, dict] = {}
        self.t_first: float | None = None  # the first frame's time [s]: the home hold's start
        from .cold_start import base_plate_ids

        self.base_ids = base_plate_ids(self.mm, self.spec.base_link) if cold_start else []
        self.cold = bool(self.base_ids) and not extrinsics  # the joints are not known yet
        self.arm_geometry = None  # the arm's shape for the cold start (ArmGeometry)
        self._cold_reason = ""
        self.log: list[tuple[str, str]] = []  # (level, text) of events since pop_log()
        if self.cold:
            self.refine_frames, self._refine_at = 0, set()  # no home views to anchor it
            from .cold_start import ArmGeometry

            # loaded before the first image: its meshes take 0.1-0.6 s
            self.arm_geometry, why = ArmGeometry.load(self.mm)
            if self.arm_geometry is None:
                self._say(
                    "warn",
                    f"cold start without the arm's geometry ({why}): a view that two poses "
                    "fit stays undecided",
                )
        self._refine_buf: list = []
        self.background_refine = bool(background_refine)
        self._refine_job = None  # the future of the refinement running in background
        self._refine_due = False  # a refinement point passed while another one was running
        self._refine_pool = self._refine_mm = None  # its worker thread and marker model
        self._K: dict[str, np.ndarray] = {}
        self._told: set[str] = set()  # cameras whose calibration failure was reported

    @property
    def calibrated(self) -> bool:
        return all(n in self.T for n in self.cams)

    def status(self) -> tuple[str, str, dict]:
        """``(level ok|warn|error, message, values)`` of the estimation, for the diagnostics:
        error while a camera cannot calibrate (no view of the arm at home), warn while the
        estimate is lost or a joint is not seen, ok while every joint is estimated."""
        e = self.last
        seen = int(np.sum(e.observable)) if e is not None else 0
        values = {
            "calibrated_cameras": ", ".join(sorted(self.T)) or "none",
            "joints_seen": f"{seen}/{self.spec.n}",
            "reprojection_px": f"{e.residual_px:.2f}" if e is not None else "",
            "plates_left_out": self.outliers,
            "frames": self.frames_in,
            "estimates": self.estimates_out,
        }
        if self.model_fit is not None:
            f = self.model_fit
            ok_o, ok_l = f.identified(IDENTIFIED_OFFSET_RAD, IDENTIFIED_LENGTH_M)
            values["arm_model"] = (
                f"{int(ok_o.sum())}/{int((~np.isnan(f.offset_std)).sum())} zero offsets, "
                f"{int(ok_l.sum())}/{int((~np.isnan(f.length_std)).sum())} origin lengths "
                "identified"
            )
        blind = sorted(self._told)
        if blind:
            return "error", f"cannot calibrate {', '.join(blind)} (no view at home)", values
        if not self.calibrated:
            how = "from the base plates" if self.base_ids else "at home"
            return "ok", f"calibrating {how}", values
        if self.cold:
            return "warn", f"cold start: {self._cold_reason or 'searching'} (holding)", values
        if self.lost or e is None:
            return "warn", "estimate lost: holding", values
        if seen < self.spec.n:
            hidden = [f"q{j + 1}" for j in range(self.spec.n) if not e.observable[j]]
            return "warn", f"{', '.join(hidden)} not seen (held)", values
        return "ok", "estimating every joint", values

    def _say(self, level: str, text: str) -> None:
        """Keep an event for :meth:`pop_log` (level error|warn|info)."""
        self.log.append((level, text))

    def pop_log(self) -> list[tuple[str, str]]:
        """``(level, text)`` of the events since the last call (level error|warn|info)."""
        out, self.log = self.log, []
        return out

    def _calibrate(self, cam: str, view: View, t: float) -> None:
        if self.base_ids:
            return self._calibrate_from_base(cam, view)
        hold = self.s.home_hold_s
        buf = self._buf[cam]
        # the home hold counts from the first frame (t = 0 in a simulated run; a real camera
        # stamps its own clock's time)
        at_home = t - self.t_first < hold - 1e-9 or (hold == 0 and not buf)
        if at_home:
            buf.append(view.corners)
        if at_home and len(buf) < self.calib_frames:
            return
        if not buf:
            if cam not in self._told:  # once: the same error on every frame hides everything else
                self._told.add(cam)
                self._say(
                    "error",
                    f"{cam}: no view of the arm at home (within home_hold_s = "
                    f"{hold} s of the first frame); "
                    "cannot calibrate this camera: it gives no estimates this run "
                    "(see "
                    "`visarm markers check` for what it sees)",
                )
            return
        ids = {i for c in buf for i in c}
        mean = {i: np.mean([c[i] for c in buf if i in c], axis=0) for i in ids}
        self._home_views[cam] = mean
        self._K[cam] = view.K
        try:
            T, rms = calibrate_extrinsic(self.mm, self.q_home, view.K, mean)
        except ValueError as e:
            if cam not in self._told:
                self._told.add(cam)
                self._say("warn", f"{cam}: cannot calibrate the extrinsic yet: {e}")
            buf.clear()
            return
        self.T[cam] = T
        self._say(
            "info",
            f"{cam}: extrinsic from {len(buf)} home views, {len(mean)} markers, "
            f"reprojection {rms:.2f} px",
        )
        buf.clear()

    def _calibrate_from_base(self, cam: str, view: View) -> None:
        """A camera's extrinsic from the base plates it sees (the arm anywhere)."""
        from .cold_start import base_extrinsic

        try:
            T, rms, n = base_extrinsic(self.mm, self.spec.base_link, view.K, view.corners)
        except ValueError as e:
            if cam not in self._told:
                self._told.add(cam)
                self._say("warn", f"{cam}: {e}: waiting for a view of it")
            return
        self.T[cam], self._K[cam] = T, view.K
        self._told.discard(cam)
        self._say("info", f"{cam}: extrinsic from {n} base plate(s), reprojection {rms:.2f} px")

    def _cold_start(self, obs: list[Observation], t: float) -> bool:
        """The joints from this frame alone (global search); whether they are known now."""
        from .cold_start import solve_joints

        r = solve_joints(
            self.mm,
            obs,
            self.spec.lower,
            self.spec.upper,
            q_home=self.q_home,
            geometry=self.arm_geometry,
        )
        if not r.converged:
            if r.reason.split(":")[0] != self._cold_reason:
                self._cold_reason = r.reason.split(":")[0]
                self._say("warn", f"cold start at t={t:.3f} s: not converged ({r.reason})")
            return False
        self.q_last, self.cold = r.q, False
        self._say(
            "info",
            f"cold start at t={t:.3f} s: joints found from one view "
            f"({r.residual_px:.2f} px, {r.good_starts} of {r.starts} starts agree"
            + (
                f"; {r.ruled_out} other pose(s) fitting as well ruled out: plates they would "
                "show plainly are not seen"
                if r.ruled_out
                else ""
            )
            + ")",
        )
        return True

    def add_frame(self, t: float, views: dict[str, View]) -> Estimate | None:
        """Estimate at image time ``t`` [s] from the cameras' views; None when there is none."""
        self.refined_now = False
        self.poll_refinement()
        self.recalibrated_now, self._recalibrated = self._recalibrated, False
        self.frames_in += 1
        if self.t_first is None:
            self.t_first = float(t)
        obs = []
        for cam, v in views.items():
            if cam not in self.T:
                self._calibrate(cam, v, t)
                if not (self.base_ids and cam in self.T):  # base plates: this frame is usable
                    continue
            lens = self.lenses.get(cam)
            stretch = {}
            if lens is not None and v.corners:  # one pass over every corner of the view
                ids = list(v.corners)
                per = lens.stretch(np.concatenate([v.corners[i] for i in ids])).reshape(-1, 4)
                stretch = dict(zip(ids, per))
            obs.append(
                Observation(
                    cam,
                    v.K,
                    self.T[cam],
                    v.corners,
                    v.poses,
                    v.ambiguous,
                    self.timing.get(cam),
                    stretch,
                    v.size,
                )
            )
        if not obs:
            return None
        searched = self.cold  # the joints of this frame come from the cold start's search
        if self.cold and not self._cold_start(obs, t):
            return None
        obs = self._without_outliers(obs, t)
        if self.lost and t > self._coast_until:
            self.est.reset()
        try:
            e = self.est.estimate(obs, self.q_last, t)
            if searched and getattr(self.est, "filter", None) is not None:
                # the search's verified fit, not the filter's first update: that update counts
                # the placement prior (5 mm / 3 deg: no refinement before a cold start) and moved
                # off the fit (the twins' layout, pose 30 of the bench: 0.36 -> 1.57 deg)
                e = replace(e, q=self.q_last.copy())
                self.est.filter.x[: len(e.q)] = e.q
            if e.residual_px > self.reinit_px:
                e = self._global_search(obs, e)
        except ValueError as err:
            if not self.lost:
                self._say("warn", f"estimate lost at t={t:.3f} s: {err}")
            if not isinstance(err, TooFewMarkers):  # only too little in view leaves it sound
                self._coast_until = -np.inf
            self.lost = True
            return None
        if not np.all(np.isfinite(e.q)):
            if not self.lost:
                self._say("warn", f"estimate lost at t={t:.3f} s: the solution is not finite")
            self.lost, self._coast_until = True, -np.inf
            return None
        if e.residual_px > self.reinit_px:  # inconsistent with the images: never published (hold)
            if not self.lost:
                self._say(
                    "warn",
                    f"estimate lost at t={t:.3f} s: reprojection "
                    f"{e.residual_px:.1f} px "
                    f"> reinit_px {self.reinit_px} even after a multi-start search",
                )
            self.lost, self._coast_until = True, -np.inf
            return None
        if self.lost:
            self._say(
                "info", f"estimate recovered at t={t:.3f} s (reprojection {e.residual_px:.2f} px)"
            )
        self.lost, self._coast_until = False, float(t) + self.coast_s
        self.q_last, self.last = e.q, e
        # the refinement is anchored by the home views (none with extrinsics given)
        if (
            self.refine_frames
            and self._K
            and len(self._refine_buf) < self.refine_frames + self.refine_spaced
            and self.calibrated
            and (  # the first refine_frames consecutive, the spaced ones poses apart
                len(self._refine_buf) < self.refine_frames
                or np.abs(e.q - self._refine_buf[-1][0]).max() >= self.refine_spacing
            )
        ):
            self._refine_buf.append((e.q, {o.camera: o.corners for o in obs}))  # outliers out
            self._refine_due |= len(self._refine_buf) in self._refine_at
        if self._refine_due and self._refine_job is None:
            self._refine_due = False
            self._refine()
        self.estimates_out += 1
        return e

    def _refine(self) -> None:
        """Bundle-adjust over the home views and the moving frames so far (in background with
        :attr:`background_refine`: the result is applied by :meth:`poll_refinement`)."""
        from .estimation import refine_extrinsics

        # each refinement starts from the layout's placements, where the prior is centred (as
        # the arm model's is): one started from the last one's result would centre the prior
        # there, and the 10, 20, 30 frame refinements' corrections would add up unchecked
        args = (
            dict(self.T),
            dict(self._K),
            dict(self._home_views),
            self.q_home,
            list(self._refine_buf),
            self.spec.lower,
            self.spec.upper,
        )
        kw = {"marker_std": self.marker_std, "base_dofs": self.base_dofs}
        kw["model_std"] = self.model_std
        kw["placement_cov"] = self.est.placement_std is not None  # the update's, when it counts
        if not self.background_refine:
            self.mm.T_link_marker.update(self._layout_placements)
            self._apply_refinement(refine_extrinsics(self.mm, *args, **kw), True)
            return
        from concurrent.futures import ThreadPoolExecutor

        if self._refine_pool is None:  # the worker and its own marker model, made once
            self._refine_pool = ThreadPoolExecutor(1, thread_name_prefix="visarm_refine")
            self._refine_mm = MarkerModel(RobotModel(self.spec), self._markers)
        # Pinocchio data are not shared between threads; one job at a time, so the worker's
        # model is idle here: the estimator's arm-model correction, the layout's placements
        mm = self._refine_mm
        mm.model.set_correction(self.mm.model.offsets.copy(), self.mm.model.lengths.copy())
        mm.T_link_marker.update(self._layout_placements)
        self._refine_job = self._refine_pool.submit(refine_extrinsics, mm, *args, **kw)

    def poll_refinement(self, wait: bool = False) -> None:
        """Apply a background refinement's result if it is done (``wait``: once it is)."""
        if self._refine_job is None or not (wait or self._refine_job.done()):
            return
        job, self._refine_job = self._refine_job, None
        try:
            result = job.result()
        except Exception as e:  # noqa: BLE001 - the estimates go on with the old calibration
            self._say("warn", f"extrinsics refinement failed ({type(e).__name__}: {e})")
            return
        self._apply_refinement(result, False)

    def _apply_refinement(self, result, now: bool) -> None:
        """Use a refinement's extrinsics, placements and arm model from the next frame on
        (``now``: it was made over the frames up to this one, whose refined q it continues
        from; else the estimate goes on from the newest one)."""
        T, qs, D_m, fit, placement_cov = result
        if self.marker_std is not None:
            for i, D in D_m.items():
                self.mm.T_link_marker[i] = self._layout_placements[i] @ D
            self.est.placement_cov = dict(placement_cov)  # what the refinement left unknown
            shift = max(1000 * float(np.linalg.norm(D[:3, 3])) for D in D_m.values())
            self._say("info", f"marker placements refined (largest shift {shift:.1f} mm)")
        if fit is not None:
            self.model_fit = fit
            self.mm.model.set_correction(fit.offsets, fit.lengths)
            self._say("info", model_report(fit, len(qs)))
        moved = {c: float(1000 * np.linalg.norm(T[c][:3, 3] - self.T[c][:3, 3])) for c in T}
        self.T = T
        self.refined_now = self._recalibrated = True
        if now:
            self.q_last = qs[-1]
        self.est.reset()
        self._say(
            "info",
            "extrinsics refined over the home views and "
            f"{len(qs)} moving frames (moved "
            + ", ".join(f"{c} {d:.1f} mm" for c, d in moved.items())
            + ")",
        )

    def _without_outliers(self, obs: list[Observation], t: float) -> list[Observation]:
        """The views without the plates that disagree with the others: a plate whose corners
        are more than ``outlier_px`` (RMS) from where the last estimate puts them, and 4x the
        median of all plates (a fast move displaces them all alike), is a misread marker id or a
        plate hidden in part; a majority of plates is always kept. Not after a loss (no
        estimate to compare with)."""
        if self.outlier_px <= 0 or self.lost:
            return obs
        err = {}
        for o in obs:
            ids = [i for i in o.corners if i in self.mm.link]
            if not ids:
                continue
            T = self.mm.marker_poses(self.q_last, ids)  # positions only: no Jacobians
            P = np.concatenate(
                [self.mm.corners_marker[i] @ T[i][:3, :3].T + T[i][:3, 3] for i in ids]
            )
            uv, _ = project(o.K, o.T_cam_base, P)
            d = (uv - np.concatenate([o.corners[i] for i in ids])).reshape(len(ids), 4, 2)
            err.update(
                {(o.camera, i): float(e) for i, e in zip(ids, np.sqrt((d**2).sum(2).mean(1)))}
            )
        if len(err) < 3:
            return obs
        gate = max(self.outlier_px, 4.0 * float(np.median(list(err.values()))))
        bad = {k for k, e in err.items() if e > gate}
        if not bad or 2 * len(bad) >= len(err):
            return obs
        self.outliers += len(bad)
        for k in sorted(bad - self._told_outlier):
            self._say(
                "info",
                f"{k[0]}: marker {k[1]} {err[k]:.0f} px from where the other plates put it "
                f"at t={t:.3f} s: left out of the frame (a misread id, or a plate hidden in part)",
            )
        self._told_outlier |= bad

        def keep(o: Observation, d: dict) -> dict:
            return {i: v for i, v in d.items() if (o.camera, i) not in bad}

        return [
            replace(
                o,
                corners=keep(o, o.corners),
                poses=keep(o, o.poses),
                ambiguous=keep(o, o.ambiguous),
            )
            for o in obs
        ]

    def _global_search(self, obs, best: Estimate) -> Estimate:
        """Coarse multi-start search (memoryless solves) when the warm start is far off."""
        rng = np.random.default_rng(0)
        starts = [self.q_home] + [
            rng.uniform(self.spec.lower * 0.5, self.spec.upper * 0.5) for _ in range(8)
        ]
        for q0 in starts:
            try:
                e = self.est.estimate(obs, q0)
                for _ in range(3):
                    e = self.est.estimate(obs, e.q)
            except ValueError:
                continue
            if e.residual_px < best.residual_px:
                best = e
        return best


@dataclass
class PublishedEstimate:
    """What the state_estimator publishes for one frame: ``q`` [rad], ``qd`` [rad/s], their
    1-sigma (``q_std`` [rad], 1e3 where unobserved; ``qd_std`` [rad/s]) and the flags."""

    q: np.ndarray
    qd: np.ndarray
    q_std: np.ndarray
    qd_std: np.ndarray
    observable: np.ndarray


class EstimateOutput:
    """The published joint state of the pipeline's estimates: an estimator that tracks velocity
    (its Kalman state) publishes its own; the others get an alpha-beta filter, restarted after
    a loss.

    Args:
        n: joints; alpha, beta: the filter's position and velocity gains.
    """

    def __init__(self, n: int, alpha: float, beta: float):
        self.filter, self.beta = VelocityFilter(n, alpha, beta), beta

    def __call__(self, e: Estimate, t: float, was_lost: bool) -> PublishedEstimate:
        """The output for estimate ``e`` at ``t`` [s] (``was_lost``: the last frame had none)."""
        if was_lost:
            self.filter.reset(e.q, t)
        q, qd = self.filter.update(e.q, t)
        if e.qd is not None:
            q, qd = e.q, e.qd
        std = np.where(np.isfinite(e.std), e.std, 1e3)
        return PublishedEstimate(q, qd, std, std * self.beta * 30, e.observable)


#: the key of an extrinsics file holding the arm model's calibration (not a camera name)
ARM_MODEL_KEY = "arm_model"


def load_extrinsics(path: str | Path, cameras: list[str]) -> dict[str, np.ndarray]:
    """The saved camera extrinsics ``{camera: cT_0 (4x4)}`` of ``cameras`` found in ``path``
    (none when the file does not exist yet); FileError / ValueError when it is unusable."""
    if not path or not Path(path).is_file():
        return {}
    d = read_yaml(path, "extrinsics file") or {}
    if not isinstance(d, dict):
        raise ValueError(f"{path}: expected a mapping of camera name to a 4x4 matrix")
    return {n: np.array(d[n], float).reshape(4, 4) for n in cameras if n in d}


def load_calibration(
    path: str | Path, cameras: list[str], n: int
) -> tuple[dict[str, np.ndarray], tuple[np.ndarray, np.ndarray] | None]:
    """:func:`load_extrinsics`, and the arm model's calibration saved with them: ``(zero
    offsets [rad], origin lengths [m])`` of the ``n`` joints, or None (none saved, or no
    extrinsics); ValueError naming the file when it is unusable."""
    T = load_extrinsics(path, cameras)
    d = read_yaml(path, "extrinsics file") if T else None
    m = d.get(ARM_MODEL_KEY) if isinstance(d, dict) else None
    if not m:
        return T, None
    try:
        out = tuple(
            np.asarray(m[k], float) * scale
            for k, scale in (("joint_zero_offsets_deg", np.pi / 180), ("origin_lengths_mm", 1e-3))
        )
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"{path}: {ARM_MODEL_KEY}: unreadable ({e})") from None
    if any(v.shape != (n,) or not np.all(np.isfinite(v)) for v in out):
        raise ValueError(f"{path}: {ARM_MODEL_KEY}: expected {n} finite values per key")
    return T, out


def save_extrinsics(path: str | Path, T: dict[str, np.ndarray], model=None) -> None:
    """Save ``{camera: cT_0}`` for a later run (``extrinsics_file``), with the arm model's
    calibration (an :class:`estimation.ModelFit`) when there is one."""
    d = {n: M.round(9).tolist() for n, M in T.items()}
    if model is not None:
        d[ARM_MODEL_KEY] = {
            "joint_zero_offsets_deg": np.degrees(model.offsets).round(6).tolist(),
            "origin_lengths_mm": (1000 * model.lengths).round(6).tolist(),
        }
    Path(path).write_text(yaml.safe_dump(d))
