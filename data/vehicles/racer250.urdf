<?xml version="1.0"?>
<!--
  A 250-class FPV racing quadrotor in the X configuration, from the figures of a typical
  build (250 mm motor-to-motor diagonal; 2206 motors on 5-inch propellers giving about 0.94 kgf,
  9.2 N, each; 0.45 kg take-off mass, thrust-to-weight 8.3). The inertia Ixx = Iyy = 2.0e-3,
  Izz = 3.5e-3 kg·m² is that of such a frame as measured in the literature (1.5e-3 to 3e-3
  about the roll axis); κ, the motor lag and the drag are in racer250.toml.
  The rotors are massless links whose <inertial><origin> marks the rotor centre; what URDF cannot
  hold (motor limits, κ, motor lag, drag, spin directions) is in racer250.toml beside this file.
-->
<robot name="racer250">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.45"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.0035"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.15" length="0.06"/>
      </geometry>
    </collision>
  </link>

  <!-- Rotor i at its position in the body frame (x forward, y left, z up). -->
  <link name="rotor0_link">
    <inertial>
      <origin xyz="0.0884 0.0884 0" rpy="0 0 0"/>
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
      <origin xyz="-0.0884 0.0884 0" rpy="0 0 0"/>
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
      <origin xyz="-0.0884 -0.0884 0" rpy="0 0 0"/>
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
      <origin xyz="0.0884 -0.0884 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="rotor3_joint" type="fixed">
    <parent link="base_link"/>
    <child link="rotor3_link"/>
  </joint>
</robot>
