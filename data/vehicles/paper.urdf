<?xml version="1.0"?>
<!--
  The paper's quadrotor (Rice et al. 2022, after Lai et al. 2006) in the plus configuration.
  Mass 0.56 kg; Ix = Iy = 0.0142, Iz = 0.0071 kg·m² about the centre of mass. The arm length
  l = 0.2 m is not stated in the paper: it is APS's documented assumption. The rotors are
  massless links whose <inertial><origin> marks the rotor centre; what URDF cannot hold (motor
  limits, κ, motor lag, drag, spin directions) is in paper.toml beside this file.
-->
<robot name="paper">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.56"/>
      <inertia ixx="0.0142" ixy="0" ixz="0" iyy="0.0142" iyz="0" izz="0.0071"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.25" length="0.05"/>
      </geometry>
    </collision>
  </link>

  <!-- Rotor i at its position in the body frame (x forward, y left, z up). -->
  <link name="rotor0_link">
    <inertial>
      <origin xyz="0.2 0 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="rotor0_joint" type="fixed">
    <parent link="base_link"/>
    <child link="rotor0_link"/>
  </joint>

  <link name="rotor1_link">
    <inertial>
      <origin xyz="0 -0.2 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="rotor1_joint" type="fixed">
    <parent link="base_link"/>
    <child link="rotor1_link"/>
  </joint>

  <link name="rotor2_link">
    <inertial>
      <origin xyz="-0.2 0 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="rotor2_joint" type="fixed">
    <parent link="base_link"/>
    <child link="rotor2_link"/>
  </joint>

  <link name="rotor3_link">
    <inertial>
      <origin xyz="0 0.2 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="rotor3_joint" type="fixed">
    <parent link="base_link"/>
    <child link="rotor3_link"/>
  </joint>
</robot>
