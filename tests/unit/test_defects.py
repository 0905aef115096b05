"""Imaging defects (ROS-free): each one changes the image as it says, seeded and repeatable."""

from __future__ import annotations

import numpy as np
import pytest

from visarm_core.defects import ImageDefects
from visarm_core.scenario import ImagingConfig, ScenarioError, sim_only_settings, validate_scenario

RGB = np.full((120, 160, 3), 100, np.uint8)
RGB[40:80, 60:100] = 20  # a dark square


def _d(**kw):
    return ImageDefects(ImagingConfig(**kw), seed=3, camera=0)


def test_each_defect_does_what_it_says():
    assert np.array_equal(_d()(RGB, 0.0, 0), RGB)  # none: the ideal image
    hot = _d(hot_pixels=50)(RGB, 0.0, 1)
    assert 40 <= np.sum(np.all(hot == 255, axis=2)) <= 50  # saturated (a few may coincide)
    streaks = _d(streaks=5, streak_px=20)(RGB, 0.0, 1)
    assert np.sum(streaks.max(axis=2) > 200) >= 40
    assert _d(gain=1.5)(RGB, 0.0, 0)[0, 0, 0] == 150
    assert _d(gamma=2.0)(RGB, 0.0, 0)[0, 0, 0] == round(255 * (100 / 255) ** 2)
    bright = _d(illumination=0.3, illumination_period_s=4.0)
    assert bright(RGB, 1.0, 0)[0, 0, 0] == 130 and bright(RGB, 3.0, 0)[0, 0, 0] == 70
    smoky = _d(smoke=2, smoke_radius_px=30, smoke_opacity=0.8)(RGB, 0.0, 0)
    assert np.abs(smoky.astype(int) - RGB).max() > 50
    jpeg = _d(jpeg_quality=30)(RGB, 0.0, 0)
    assert 0 < np.abs(jpeg.astype(int) - RGB).max() < 60


def test_defects_are_seeded_per_frame_and_repeatable():
    a, b = _d(hot_pixels=30), _d(hot_pixels=30)
    assert np.array_equal(a(RGB, 0.0, 7), b(RGB, 0.0, 7))  # the same run: the same image
    assert not np.array_equal(a(RGB, 0.0, 7), a(RGB, 0.0, 8))  # new specks every frame
    drops = [_d(drop_fraction=0.2).dropped(k) for k in range(2000)]
    assert 0.17 < np.mean(drops) < 0.23 and drops == [
        _d(drop_fraction=0.2).dropped(k) for k in range(2000)
    ]


def test_the_imaging_block_is_checked_and_only_for_a_simulation():
    cam = {"name": "c", "position": [1, 1, 1], "look_at": [0, 0, 0]}
    s = validate_scenario(
        {
            "name": "x",
            "robot": "iiwa",
            "duration_s": 1,
            "cameras": [{**cam, "imaging": {"streaks": 3}}],
        }
    )
    assert s.cameras[0].imaging.streaks == 3 and sim_only_settings(s) == ["cameras[0].imaging"]
    with pytest.raises(ScenarioError, match="drop_fraction"):
        validate_scenario(
            {
                "name": "x",
                "robot": "iiwa",
                "duration_s": 1,
                "cameras": [{**cam, "imaging": {"drop_fraction": 1.5}}],
            }
        )


def test_a_sim_camera_takes_and_renders_frames_with_its_defects():
    from visarm_core.sim_camera import SimCamera
    from visarm_core.sim_world import World

    cam = {"name": "c", "position": [1.0, 1.5, 1.1], "look_at": [0.25, 0.0, 0.6], "rate_hz": 30}
    cam["imaging"] = {"hot_pixels": 100, "jpeg_quality": 80, "drop_fraction": 0.3}
    s = validate_scenario({"name": "x", "robot": "iiwa", "duration_s": 1, "cameras": [cam]})
    world = World(s, markers=True)
    try:
        sc = SimCamera(s.cameras[0], 0, s.seed, world.renderer_name)
        taken = [t for t in np.arange(0, 1.0, 0.01).round(3) if sc.takes(t)]
        assert 12 <= len(taken) <= 28  # 30 frames, about 30 % lost
        img = sc.image(world, taken[0])
        assert img.shape == (480, 640, 3) and img.dtype == np.uint8 and sc.frames == 1
    finally:
        world.close()


def test_motion_blur_and_rolling_shutter_come_from_the_arms_past():
    """A still arm looks the same with a long exposure and a rolling shutter; a moving one is
    smeared, and more so the faster it moves; without the arm's past it is a clear error."""
    from visarm_core.sim_camera import SimCamera
    from visarm_core.sim_world import World

    cam = {"name": "c", "position": [1.0, 1.5, 1.1], "look_at": [0.25, 0.0, 0.6], "rate_hz": 30}
    cam.update(width=160, height=120, exposure_s=0.01, readout_s=0.02)
    s = validate_scenario({"name": "x", "robot": "iiwa", "duration_s": 1, "cameras": [cam]})
    world = World(s, markers=True, renderer="tiny")
    q0 = np.radians(s.home_deg)
    try:
        sc = SimCamera(s.cameras[0], 0, s.seed, world.renderer_name)
        assert sc.needs_history and sc.history_s == pytest.approx(0.03)
        with pytest.raises(ValueError, match="the arm's past"):
            sc.image(world, 0.5)
        world.set_joint_positions(q0)
        still = world.render(sc.cam)

        def diff(speed):
            img = sc.image(world, 0.5, lambda t: (q0 + speed * (t - 0.5), None))
            return np.abs(img.astype(int) - still).mean()

        assert diff(0.0) < 0.5
        assert 0.5 < diff(1.0) < diff(4.0)
    finally:
        world.close()
