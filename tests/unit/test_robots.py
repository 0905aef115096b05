"""Robot description files: the loader's errors, a prismatic joint, URDFs with package://
meshes."""

import textwrap

import numpy as np
import pytest

from visarm_core.model import RobotModel
from visarm_core.robots import RobotError, deg_to_q, get_robot, robot_names
from visarm_core.scenario import ScenarioError, validate_scenario
from visarm_core.sim_world import World

BOOM_URDF = """<?xml version="1.0"?>
<robot name="boom">
  <link name="base"><visual><geometry><box size="0.3 0.3 0.2"/></geometry></visual>
    <collision><geometry><box size="0.3 0.3 0.2"/></geometry></collision></link>
  <link name="slew"><inertial><mass value="5"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0"
      ixz="0" iyz="0"/>
    </inertial><collision><geometry><cylinder radius="0.08" length="0.4"/></geometry></collision>
    <visual><geometry><cylinder radius="0.08" length="0.4"/></geometry></visual></link>
  <link name="arm"><inertial><mass value="3"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0"
      ixz="0" iyz="0"/>
    </inertial><collision><origin xyz="0.4 0 0" rpy="0 1.5708 0"/><geometry><cylinder
      radius="0.06" length="0.8"/>
    </geometry></collision></link>
  <link name="tele"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01"
      ixy="0" ixz="0" iyz="0"/>
    </inertial><collision><origin xyz="0.3 0 0" rpy="0 1.5708 0"/><geometry><cylinder
      radius="0.04" length="0.6"/>
    </geometry></collision></link>
  <link name="tip"/>
  <link name="claw"/>
  <joint name="slew_joint" type="continuous"><parent link="base"/><child link="slew"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 0 1"/><limit effort="100" velocity="1"/></joint>
  <joint name="lift_joint" type="revolute"><parent link="slew"/><child link="arm"/>
    <origin xyz="0 0 0.2"/><axis xyz="0 1 0"/><limit lower="-1.2" upper="1.2" effort="100"
      velocity="1"/></joint>
  <joint name="tele_joint" type="prismatic"><parent link="arm"/><child link="tele"/>
    <origin xyz="0.5 0 0"/><axis xyz="1 0 0"/><limit lower="0" upper="0.5" effort="200"
      velocity="0.2"/></joint>
  <joint name="tip_joint" type="fixed"><parent link="tele"/><child link="tip"/><origin
      xyz="0.6 0 0"/></joint>
  <joint name="claw_joint" type="prismatic"><parent link="tip"/><child link="claw"/>
    <axis xyz="0 1 0"/><limit lower="0.01" upper="0.05" effort="10" velocity="0.1"/></joint>
</robot>
"""

ROBOT = """name: boom
urdf: boom.urdf
ee_link: tip
home_deg: [10.0, -20.0, 150.0]
"""


def _write(tmp_path, robot=ROBOT, urdf=BOOM_URDF):
    (tmp_path / "boom.urdf").write_text(urdf)
    p = tmp_path / "boom.yaml"
    p.write_text(textwrap.dedent(robot))
    return p


def test_every_shipped_robot_loads():
    names = robot_names()
    assert {"iiwa", "iiwa_wiper", "planar3", "planar3_vertical", "panda", "xarm6"} <= set(names)
    for n in names:
        spec = get_robot(n)
        assert RobotModel(spec).n == spec.n == len(spec.lower) == len(spec.torque_limit)


def test_prismatic_boom_from_a_robot_file(tmp_path):
    p = _write(tmp_path)
    spec = get_robot(p)
    assert spec.joint_names == ("slew_joint", "lift_joint", "tele_joint")
    assert spec.joint_types == ("revolute", "revolute", "prismatic")
    assert (
        "claw" in spec.links
    )  # the off-chain prismatic joint is frozen, its link usable for markers
    np.testing.assert_allclose(spec.lower, [-2 * np.pi, -1.2, 0.0])
    np.testing.assert_allclose(
        deg_to_q(spec, spec.home_deg), [np.radians(10), np.radians(-20), 0.15]
    )
    m = RobotModel(spec)
    rng = np.random.default_rng(3)
    w = World(validate_scenario({"name": "b", "robot": str(p), "duration_s": 1.0, "markers": []}))
    try:
        for _ in range(4):
            q = rng.uniform(spec.lower * 0.5, spec.upper * 0.9)
            J = m.frame_jacobian(q, "tip")[:3]
            h = 1e-6
            Jfd = np.stack(
                [
                    (m.ee_position(q + h * e) - m.ee_position(q - h * e)) / (2 * h)
                    for e in np.eye(3)
                ],
                1,
            )
            np.testing.assert_allclose(J, Jfd, atol=1e-6)
            w.set_joint_positions(q)
            for link in ("arm", "tele", "tip", "claw"):
                np.testing.assert_allclose(w.link_pose(link), m.frame_pose(q, link), atol=1e-6)
        # the frozen claw sits at its rest position (0 clipped into [0.01, 0.05])
        np.testing.assert_allclose(
            np.linalg.inv(m.frame_pose(q, "tip")) @ m.frame_pose(q, "claw"),
            np.array([[1, 0, 0, 0], [0, 1, 0, 0.01], [0, 0, 1, 0], [0, 0, 0, 1.0]]),
            atol=1e-9,
        )
    finally:
        w.close()


@pytest.mark.parametrize(
    "robot, urdf, pattern",
    [
        (
            "name: x\nurdf: missing.urdf\nee_link: tip\nhome_deg: [0, 0, 0]\n",
            None,
            r"missing.urdf: "
            r"URDF file not found",
        ),
        (
            ROBOT.replace("ee_link: tip", "ee_link: nowhere"),
            None,
            r"ee_link: the URDF .* has no link "
            r"'nowhere'",
        ),
        (
            ROBOT.replace("ee_link: tip", "ee_link: slew\nbase_link: tele"),
            None,
            r"base_link 'tele' must be the URDF root",
        ),
        (
            ROBOT.replace("ee_link: tip", "ee_link: base"),
            None,
            r"no movable joint between 'base' and "
            r"'base'",
        ),
        (
            ROBOT + "velocity_limit_rad_s: [1, 2]\n",
            None,
            r"velocity_limit_rad_s: expected a list of "
            r"3 numbers",
        ),
        (ROBOT + "torque: 3\n", None, r"unknown key\(s\) \['torque'\]"),
        (
            ROBOT.replace("[10.0, -20.0, 150.0]", "[10.0, -90.0, 150.0]"),
            None,
            r"joint 'lift_joint' "
            r"at home is outside",
        ),
        (ROBOT + "joints: [lift_joint]\n", None, r"joints: .* is not the actuated chain"),
        (
            ROBOT,
            BOOM_URDF.replace(
                '<joint name="tele_joint" type="prismatic">',
                '<joint name="tele_joint" type="prismatic"><mimic joint="lift_joint"/>',
            ),
            r"'tele_joint'\] .*mimic joints are not supported",
        ),
        (
            ROBOT,
            BOOM_URDF.replace(
                '<joint name="tip_joint" type="fixed"><parent link="tele"/>',
                '<joint name="loop" type="fixed"><parent link="base"/><child '
                'link="tip"/></joint>'
                '<joint name="tip_joint" type="fixed"><parent link="tele"/>',
            ),
            r"link 'tip' is the child of two joints .*closed chains",
        ),
        (
            ROBOT,
            BOOM_URDF.replace(
                '<box size="0.3 0.3 0.2"/></geometry></visual>',
                '<mesh filename="package://nopkg/base.stl"/></geometry></visual>',
            ),
            r"link 'base': unresolved mesh URI 'package://nopkg/base.stl'",
        ),
        (
            ROBOT,
            BOOM_URDF.replace('type="continuous"', 'type="floating"'),
            r"type 'floating' is not "
            r"supported",
        ),
        (ROBOT, "<robot", r"not a readable URDF"),
    ],
)
def test_loader_errors_name_file_and_element(tmp_path, robot, urdf, pattern):
    p = _write(tmp_path, robot, BOOM_URDF if urdf is None else urdf)
    with pytest.raises(RobotError, match=pattern) as e:
        get_robot(p)
    assert str(p) in str(e.value)


def test_scenario_takes_a_robot_file_relative_to_itself(tmp_path):
    _write(tmp_path)
    (tmp_path / "layout.yaml").write_text(
        "markers:\n- {id: 0, link: tele, size_m: 0.05}\n- {id: 1, link: arm, size_m: 0.05}\n"
    )
    scen = tmp_path / "s.yaml"
    scen.write_text(
        "name: s\nrobot: boom.yaml\nduration_s: 1\nmarkers: layout.yaml\n"
        "cameras: [{name: cam0, position: [2, 2, 1], look_at: [0, 0, 0.5]}]\n"
    )
    from visarm_core.scenario import load_scenario

    s = load_scenario(scen)
    assert s.robot == str((tmp_path / "boom.yaml").resolve())
    assert [m.link for m in s.markers] == ["tele", "arm"]
    with pytest.raises(
        ScenarioError,
        match=r"robot 'boom' has no default marker layout.*visarm "
        r"markers suggest",
    ):
        validate_scenario({"name": "s", "robot": "boom.yaml", "duration_s": 1}, base_dir=tmp_path)


def test_xarm6_package_uris_render_from_the_robot_file_alone():
    spec = get_robot("xarm6")
    assert "package://" not in spec.urdf.read_text()
    s = validate_scenario(
        {
            "name": "x",
            "robot": "xarm6",
            "duration_s": 1.0,
            "markers": [{"id": 0, "link": "link3", "size_m": 0.06, "xyz": [0.1, 0, 0.1]}],
        }
    )
    from visarm_core.camera import PinholeCamera

    w = World(s, markers=True, renderer="tiny")
    try:
        img = w.render(PinholeCamera.from_scenario(s.cameras[0]))
        assert img.std() > 5  # the arm's meshes are drawn, not an empty frame
        m = RobotModel(spec)
        q = deg_to_q(spec, spec.home_deg)
        for link in spec.link_names:
            np.testing.assert_allclose(w.link_pose(link), m.frame_pose(q, link), atol=1e-6)
    finally:
        w.close()
