"""The live view's scene, ROS-free: marker plates on the estimated arm, contacts at their
joints, constraint planes through the end effector with their normal, plot-ready joints."""

from __future__ import annotations

import numpy as np
import pytest

from visarm_core import live_view as lv
from visarm_core.paths import config_dir
from visarm_core.scenario import load_scenario


def test_every_plate_sits_on_its_link_at_its_size():
    s = load_scenario(config_dir() / "scenarios" / "default.yaml")
    ents = lv.plate_entities(s.markers, "estimate/", 5)
    assert len(ents) == len(s.markers)
    for e, m in zip(ents, s.markers):
        assert e.frame == "estimate/" + m.link and e.id == f"plate/{m.id}" and e.stamp_ns == 5
        ((T, size, _),) = e.cubes
        assert size[:2] == (m.size_m, m.size_m) and np.allclose(T[:3, 3], m.xyz)
        assert e.texts[0][1] == str(m.id)
    assert lv.scene_update(ents) is not None  # Foxglove takes every one of them


def test_a_contact_is_drawn_at_each_joint_in_it_for_a_while():
    links = ["l1", "l2", "l3"]
    ents = lv.contact_entities({"t": 1.5, "joints": [2, 3, 9]}, links, "estimate/", 1_500_000_000)
    assert [e.frame for e in ents] == ["estimate/l2", "estimate/l3"]  # 9: no such joint
    assert ents[0].id == "contact/q2" and ents[0].texts[0][1] == "contact q2"
    assert ents[0].lifetime_s == lv.CONTACT_LIFETIME_S and len(ents[0].spheres) == 1
    assert lv.scene_update(ents) is not None


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_cartesian_constraint_is_a_plane_through_the_end_effector(seed):
    rng = np.random.default_rng(seed)
    n = rng.normal(size=3)
    T_ee = np.eye(4)
    T_ee[:3, 3] = rng.normal(size=3)
    (e,) = lv.constraint_entities("cartesian", "unilateral", n[None, :], T_ee, "estimate/b", 0)
    ((T, size, _),) = e.cubes
    assert np.allclose(T[:3, 3], T_ee[:3, 3]) and e.frame == "estimate/b"
    R = T[:3, :3]
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-9) and np.linalg.det(R) == pytest.approx(1)
    assert np.allclose(R[:, 2], n / np.linalg.norm(n))  # the plate's thin axis is the normal
    assert size[2] == lv.PLATE_THICKNESS_M
    assert lv.scene_update([e]) is not None
    (j,) = lv.constraint_entities("joint", "bilateral", np.array([[0, 1.0, 0]]), T_ee, "b", 0)
    assert j.texts[0][1] == "joint constraint (bilateral): +0.00 +1.00 +0.00"
    (gone,) = lv.constraint_entities("cartesian", "none", np.zeros((0, 3)), T_ee, "b", 0)
    assert gone.id == "constraint/cartesian" and not gone.cubes  # replaces what was shown


def test_joints_are_plot_ready_with_their_bands():
    q, std = np.radians([10.0, -20.0]), np.array([np.radians(0.5), np.inf])
    d = lv.joint_bands(q, std, 2.5)
    assert d["t"] == 2.5
    assert d["joints"]["q1"]["lower"] == pytest.approx(9.5)
    assert d["joints"]["q1"]["upper"] == pytest.approx(10.5)
    assert d["joints"]["q2"] == {"deg": pytest.approx(-20.0)}  # not observed: no band
