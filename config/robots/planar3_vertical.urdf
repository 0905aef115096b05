<?xml version="1.0"?>
<!-- Planar 3-DOF arm in a VERTICAL plane: links 1 m, 1 kg (uniform rods); joint 1 is turned
     90 deg about x so every joint axis is world -y and the arm moves in the x-z plane under gravity
     (q = 0: stretched along +x; positive angles lift the arm). Same links as planar3.urdf;
     METHOD.md section 4 wall-slide arm (the wall is a floor under the end effector). -->
<robot name="planar3_vertical">
  <material name="grey"><color rgba="0.6 0.6 0.6 1"/></material>
  <material name="orange"><color rgba="0.95 0.55 0.1 1"/></material>
  <link name="planar_base">
    <inertial><origin xyz="0 0 0.05"/><mass value="5"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
    <visual><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.08" length="0.08"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.08" length="0.08"/></geometry></collision>
  </link>
  <joint name="planar_joint_1" type="revolute">
    <parent link="planar_base"/><child link="planar_link_1"/>
    <origin xyz="0 0 0.1" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.9670597" upper="2.9670597" effort="200" velocity="3"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="planar_link_1">
    <inertial><origin xyz="0.5 0 0"/><mass value="1"/><inertia ixx="0.0006" ixy="0" ixz="0" iyy="0.08363" iyz="0" izz="0.08363"/></inertial>
    <visual><origin xyz="0.5 0 0"/><geometry><box size="0.96 0.05 0.05"/></geometry><material name="orange"/></visual>
    <collision><origin xyz="0.5 0 0"/><geometry><box size="0.9 0.05 0.05"/></geometry></collision>
  </link>
  <joint name="planar_joint_2" type="revolute">
    <parent link="planar_link_1"/><child link="planar_link_2"/>
    <origin xyz="1 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.9670597" upper="2.9670597" effort="200" velocity="3"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="planar_link_2">
    <inertial><origin xyz="0.5 0 0"/><mass value="1"/><inertia ixx="0.0006" ixy="0" ixz="0" iyy="0.08363" iyz="0" izz="0.08363"/></inertial>
    <visual><origin xyz="0.5 0 0"/><geometry><box size="0.96 0.05 0.05"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0.5 0 0"/><geometry><box size="0.9 0.05 0.05"/></geometry></collision>
  </link>
  <joint name="planar_joint_3" type="revolute">
    <parent link="planar_link_2"/><child link="planar_link_3"/>
    <origin xyz="1 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.9670597" upper="2.9670597" effort="200" velocity="3"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="planar_link_3">
    <inertial><origin xyz="0.5 0 0"/><mass value="1"/><inertia ixx="0.0006" ixy="0" ixz="0" iyy="0.08363" iyz="0" izz="0.08363"/></inertial>
    <visual><origin xyz="0.5 0 0"/><geometry><box size="0.96 0.05 0.05"/></geometry><material name="orange"/></visual>
    <collision><origin xyz="0.5 0 0"/><geometry><box size="0.9 0.05 0.05"/></geometry></collision>
  </link>
  <joint name="planar_ee_joint" type="fixed">
    <parent link="planar_link_3"/><child link="planar_ee"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
  </joint>
  <link name="planar_ee">
    <inertial><origin xyz="0 0 0"/><mass value="0.001"/><inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/></inertial>
    <visual><geometry><sphere radius="0.03"/></geometry><material name="grey"/></visual>
    <collision><geometry><sphere radius="0.03"/></geometry></collision>
  </link>
</robot>
