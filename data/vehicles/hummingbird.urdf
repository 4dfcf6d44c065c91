<?xml version="1.0"?>
<!--
  The AscTec Hummingbird research quadrotor in the plus configuration, from the figures of
  its open-source model (the RotorS simulator's hummingbird): body mass 0.68 kg plus four
  9 g rotors; Ixx = Iyy = 0.007, Izz = 0.012 kg·m²; arm 0.17 m; motor constant 8.54858e-6
  N·s² and top speed 838 rad/s, F_max = 6.0 N per motor (thrust-to-weight 3.4); moment
  constant 0.016 m; motor time constant 0.0125 s up, 0.025 s down. Drag is in the TOML.
  The rotors are massless links whose <inertial><origin> marks the rotor centre; what URDF cannot
  hold (motor limits, κ, motor lag, drag, spin directions) is in hummingbird.toml beside this file.
-->
<robot name="hummingbird">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.716"/>
      <inertia ixx="0.007" ixy="0" ixz="0" iyy="0.007" iyz="0" izz="0.012"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.25" length="0.06"/>
      </geometry>
    </collision>
  </link>

  <!-- Rotor i at its position in the body frame (x forward, y left, z up). -->
  <link name="rotor0_link">
    <inertial>
      <origin xyz="0.17 0 0" rpy="0 0 0"/>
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
      <origin xyz="0 -0.17 0" rpy="0 0 0"/>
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
      <origin xyz="-0.17 0 0" rpy="0 0 0"/>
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
      <origin xyz="0 0.17 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="rotor3_joint" type="fixed">
    <parent link="base_link"/>
    <child link="rotor3_link"/>
  </joint>
</robot>
