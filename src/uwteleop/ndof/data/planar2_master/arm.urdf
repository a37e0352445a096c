<?xml version="1.0"?>
<!--
2-DOF planar haptic master in the vertical x-z plane (joint axes along y): the two pitch links of
the PHANToM-like master (phantom3): lengths 0.2096 m and 0.1695 m, damping 5e-4 N m s/rad, Coulomb
0.01 N m (Cavusoglu & Feygin 2001 as quoted in MODEL.md).  Ours: masses 0.1 and 0.08 kg, rod inertias.
-->
<robot name="planar2_master">
  <link name="base_link"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14" upper="3.14" effort="10000" velocity="10"/>
    <dynamics damping="0.0005" friction="0.01"/>
  </joint>
    <!-- upper link (ours) -->
  <link name="link1">
    <inertial>
      <origin xyz="0.1048 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="1.8e-06" ixy="0" ixz="0" iyy="0.000367001" iyz="0" izz="0.000367001"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.2096 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14" upper="3.14" effort="10000" velocity="10"/>
    <dynamics damping="0.0005" friction="0.01"/>
  </joint>
    <!-- lower link (ours) -->
  <link name="link2">
    <inertial>
      <origin xyz="0.08475 0 0" rpy="0 0 0"/>
      <mass value="0.08"/>
      <inertia ixx="1e-06" ixy="0" ixz="0" iyy="0.000192035" iyz="0" izz="0.000192035"/>
    </inertial>
  </link>
  <joint name="handle_joint" type="fixed">
    <parent link="link2"/>
    <child link="handle"/>
    <origin xyz="0.1695 0 0" rpy="0 0 0"/>
  </joint>
  <link name="handle"/>
</robot>
