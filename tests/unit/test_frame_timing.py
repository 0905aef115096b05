"""Rolling shutter and exposure: the rows' times, the sub-frame blend, the arm's recent past,
and the filtered estimator placing each corner at its row's time."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tests.unit.test_estimation import setup  # noqa: F401 (the fixture)
from visarm_core.camera import FrameTiming
from visarm_core.estimation import make_estimator, project
from visarm_core.sim_camera import PoseHistory


def test_row_times_end_at_the_stamp():
    ft = FrameTiming(480, exposure_s=0.008, readout_s=0.02)
    assert ft.span_s == pytest.approx(0.028)
    assert ft.row_dt(479) == pytest.approx(-0.004)  # the last row: read at the stamp
    assert ft.row_dt(0) == pytest.approx(-0.024)
    assert FrameTiming(480).row_dt([0, 479]).tolist() == [0.0, 0.0]


@pytest.mark.parametrize("exposure, readout", [(0.008, 0.0), (0.0, 0.02), (0.008, 0.02)])
def test_blend_weights_average_each_rows_exposure(exposure, readout):
    ft = FrameTiming(480, exposure, readout)
    times, w = ft.blend_weights(0.004)
    assert times[0] == pytest.approx(-ft.span_s) and times[-1] == 0.0
    assert np.diff(times).max() <= 0.004 + 1e-12
    assert w.shape == (480, len(times)) and np.allclose(w.sum(1), 1.0) and (w >= 0).all()
    # the weighted sub-frame time of every row is its mid-exposure time
    assert np.allclose(w @ times, ft.row_dt(np.arange(480)), atol=1e-9)


def test_pose_history_interpolates_and_clamps():
    h = PoseHistory(keep_s=0.05)
    T = np.eye(4)
    for k in range(20):
        h.add(0.01 * k, np.array([0.01 * k, 0.0]), T)
    q, Tb = h(0.185)
    assert q[0] == pytest.approx(0.185) and Tb is T
    assert h(1.0)[0][0] == pytest.approx(0.19)  # after the newest: the newest
    assert h(0.0)[0][0] == pytest.approx(h.t[0])  # older than kept: the oldest kept
    assert h.t[0] >= 0.19 - 0.05 - 0.01 - 1e-9


def _rolling_obs(mm, cam, T_cam_base, q_of_t, t, ft):
    """What a rolling-shutter camera sees: each corner where it was at its row's time."""
    from visarm_core.estimation import Observation

    corners = {}
    for i in mm.ids:
        P, _ = mm.corners_and_jacobian(q_of_t(t), [i])
        uv, _ = project(cam.K, T_cam_base, P)
        for _ in range(2):  # a row's time depends on where the corner is in the image
            uv_t = []
            for c in range(4):
                P, _ = mm.corners_and_jacobian(q_of_t(t + float(ft.row_dt(uv[c, 1]))), [i])
                uv_t.append(project(cam.K, T_cam_base, P[c : c + 1])[0][0])
            uv = np.array(uv_t)
        corners[i] = uv
    return Observation("cam0", cam.K, T_cam_base, corners, {}, {}, ft)


def test_filtered_estimator_undoes_the_rolling_shutter(setup):  # noqa: F811
    """Every joint at 30 deg/s, 20 ms readout + 8 ms exposure: with the camera's timing the
    estimate is that of the stamp; without it, the frame's mean lag (~14 ms) shows."""
    s, model, mm, cam, T = setup
    ft = FrameTiming(cam.height, 0.008, 0.02)
    q0 = np.radians(s.home_deg)
    rate = np.radians(30.0)

    def q_of_t(t):
        return q0 + rate * t

    worst = {}
    for use_timing in (True, False):
        est = make_estimator("reprojection", mm, model.spec.lower, model.spec.upper, accel_std=3.0)
        q_prev, errs = q0, []
        for k in range(30):
            t = k / 30
            obs = _rolling_obs(mm, cam, T, q_of_t, t, ft)
            if not use_timing:
                obs = replace(obs, timing=None)
            e = est.estimate([obs], q_prev, t)
            q_prev = e.q
            if k >= 15:
                errs.append(np.abs(e.q - q_of_t(t))[e.observable])
        worst[use_timing] = np.degrees(np.max(np.concatenate(errs)))
    assert worst[True] < 0.05, worst
    assert worst[False] > 0.2, worst
