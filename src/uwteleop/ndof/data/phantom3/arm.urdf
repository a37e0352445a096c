<?xml version="1.0"?>
<!--
PHANToM-like 3-DOF haptic master (yaw, shoulder pitch, elbow pitch), a serial stand-in for the
PHANToM Premium 1.5's parallel linkage.  Link lengths 0.2096 m and 0.1695 m, per-joint damping
5e-4 N m s/rad and Coulomb friction 0.01 N m: the parameter set of Cavusoglu & Feygin (2001), as quoted
in MODEL.md ("verify before citing": we could not check it against the paper here).
Ours: the masses (0.2, 0.1, 0.08 kg) and rod inertias.  No counterbalance: gravity is part of the
coupled dynamics the DOB must cancel.
-->
<robot name="phantom3">
  <link name="base_link"/>
  <joint name="yaw" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14" upper="3.14" effort="10000" velocity="10"/>
    <dynamics damping="0.0005" friction="0.01"/>
  </joint>
    <!-- turret (ours) -->
  <link name="link1">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0004" iyz="0" izz="0.0004"/>
    </inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14" upper="3.14" effort="10000" velocity="10"/>
    <dynamics damping="0.0005" friction="0.01"/>
  </joint>
    <!-- upper link (ours: 0.1 kg rod) -->
  <link name="link2">
    <inertial>
      <origin xyz="0.1048 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="1.8e-06" ixy="0" ixz="0" iyy="0.000367001" iyz="0" izz="0.000367001"/>
    </inertial>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.2096 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14" upper="3.14" effort="10000" velocity="10"/>
    <dynamics damping="0.0005" friction="0.01"/>
  </joint>
    <!-- lower link (ours: 0.08 kg rod) -->
  <link name="link3">
    <inertial>
      <origin xyz="0.08475 0 0" rpy="0 0 0"/>
      <mass value="0.08"/>
      <inertia ixx="1e-06" ixy="0" ixz="0" iyy="0.000192035" iyz="0" izz="0.000192035"/>
    </inertial>
  </link>
  <joint name="handle_joint" type="fixed">
    <parent link="link3"/>
    <child link="handle"/>
    <origin xyz="0.1695 0 0" rpy="0 0 0"/>
  </joint>
  <link name="handle"/>
</robot>
