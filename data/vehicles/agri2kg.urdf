<?xml version="1.0"?>
<!--
  A 2 kg agricultural quadrotor in the X configuration (a 600 mm class frame: rotors at
  (±0.212, ±0.212) m, 0.3 m from the centre, 15-inch propellers), from typical figures of
  such builds: Ixx = Iyy = 0.045, Izz = 0.08 kg·m²; F_max = 12 N per motor (thrust-to-weight
  2.45); large, slow propellers: κ 0.02 m and a motor time constant of 0.04 s.
  The rotors are massless links whose <inertial><origin> marks the rotor centre; what URDF cannot
  hold (motor limits, κ, motor lag, drag, spin directions) is in agri2kg.toml beside this file.
-->
<robot name="agri2kg">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.045" ixy="0" ixz="0" iyy="0.045" iyz="0" izz="0.08"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.4" length="0.06"/>
      </geometry>
    </collision>
  </link>

  <!-- Rotor i at its position in the body frame (x forward, y left, z up). -->
  <link name="rotor0_link">
    <inertial>
      <origin xyz="0.2121 0.2121 0" rpy="0 0 0"/>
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
      <origin xyz="-0.2121 0.2121 0" rpy="0 0 0"/>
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
      <origin xyz="-0.2121 -0.2121 0" rpy="0 0 0"/>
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
      <origin xyz="0.2121 -0.2121 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="rotor3_joint" type="fixed">
    <parent link="base_link"/>
    <child link="rotor3_link"/>
  </joint>
</robot>
