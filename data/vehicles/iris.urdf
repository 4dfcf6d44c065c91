<?xml version="1.0"?>
<!--
  The 3DR Iris as PX4's simulation model has it (iris.sdf of PX4-SITL_gazebo): mass 1.5 kg;
  Ixx = Iyy = 0.029125, Izz = 0.055225 kg·m²; rotors at (0.13, −0.22), (−0.13, 0.2),
  (0.13, 0.22), (−0.13, −0.2) m; motor constant 5.84e-6 N·s² and top speed 1100 rad/s,
  F_max = 7.07 N per motor (thrust-to-weight 1.92); moment constant 0.06 m; motor time
  constant 0.0125 s up, 0.025 s down. Drag is in the TOML.
  The rotors are massless links whose <inertial><origin> marks the rotor centre; what URDF cannot
  hold (motor limits, κ, motor lag, drag, spin directions) is in iris.toml beside this file.
-->
<robot name="iris">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.029125" ixy="0" ixz="0" iyy="0.029125" iyz="0" izz="0.055225"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.3" length="0.06"/>
      </geometry>
    </collision>
  </link>

  <!-- Rotor i at its position in the body frame (x forward, y left, z up). -->
  <link name="rotor0_link">
    <inertial>
      <origin xyz="0.13 -0.22 0" rpy="0 0 0"/>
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
      <origin xyz="-0.13 0.2 0" rpy="0 0 0"/>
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
      <origin xyz="0.13 0.22 0" rpy="0 0 0"/>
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
      <origin xyz="-0.13 -0.2 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="rotor3_joint" type="fixed">
    <parent link="base_link"/>
    <child link="rotor3_link"/>
  </joint>
</robot>
