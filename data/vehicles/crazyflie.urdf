<?xml version="1.0"?>
<!--
  The Crazyflie 2.x (Bitcraze) in the X configuration, from its published figures: mass
  0.027 kg; Ixx = Iyy = 1.4e-5, Izz = 2.17e-5 kg·m²; rotors at (±0.028, ±0.028) m, i.e. 39.7 mm
  from the centre; thrust coefficient kf = 3.16e-10 N/rpm², torque coefficient
  km = 7.94e-12 N·m/rpm², thrust-to-weight 2.25 (the figures the open-source
  gym-pybullet-drones model uses). The <properties> element is that simulator's extension,
  which APS reads: arm length, kf and km (κ = km/kf), thrust-to-weight.
-->
<robot name="crazyflie">
  <properties arm="0.0397" kf="3.16e-10" km="7.94e-12" thrust2weight="2.25"/>

  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.027"/>
      <inertia ixx="1.4e-5" ixy="0" ixz="0" iyy="1.4e-5" iyz="0" izz="2.17e-5"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.06" length="0.025"/>
      </geometry>
    </collision>
  </link>

  <link name="prop0_link">
    <inertial>
      <origin xyz="0.028 0.028 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="prop0_joint" type="fixed">
    <parent link="base_link"/>
    <child link="prop0_link"/>
  </joint>

  <link name="prop1_link">
    <inertial>
      <origin xyz="-0.028 0.028 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="prop1_joint" type="fixed">
    <parent link="base_link"/>
    <child link="prop1_link"/>
  </joint>

  <link name="prop2_link">
    <inertial>
      <origin xyz="-0.028 -0.028 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="prop2_joint" type="fixed">
    <parent link="base_link"/>
    <child link="prop2_link"/>
  </joint>

  <link name="prop3_link">
    <inertial>
      <origin xyz="0.028 -0.028 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="prop3_joint" type="fixed">
    <parent link="base_link"/>
    <child link="prop3_link"/>
  </joint>
</robot>
