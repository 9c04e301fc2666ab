<?xml version="1.0"?>
<!-- miro3: joints 1-3 of a MIRO-like medical arm (flexjoint SPEC.md section 7).
     A stand-in for the paper's robot, whose model is not public. Zero configuration: arm straight up.
     Rigid links only; the elasticity (J, K) and friction live in miro3.toml. -->
<robot name="miro3">
  <link name="base"/>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 0.10" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.010" ixy="0" ixz="0" iyy="0.010" iyz="0" izz="0.006"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0 0 0.20" rpy="0 0 0"/>
      <mass value="2.5"/>
      <inertia ixx="0.0375" ixy="0" ixz="0" iyy="0.0375" iyz="0" izz="0.004"/>
    </inertial>
  </link>
  <link name="link3">
    <inertial>
      <origin xyz="0 0 0.35" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.100" ixy="0" ixz="0" iyy="0.100" iyz="0" izz="0.006"/>
    </inertial>
  </link>
  <joint name="joint1" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="link1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="200" velocity="2.0"/>
  </joint>
  <joint name="joint2" type="revolute">
    <origin xyz="0 0 0.20" rpy="0 0 0"/>
    <parent link="link1"/>
    <child link="link2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.094" upper="2.094" effort="200" velocity="2.0"/>
  </joint>
  <joint name="joint3" type="revolute">
    <origin xyz="0 0 0.40" rpy="0 0 0"/>
    <parent link="link2"/>
    <child link="link3"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.356" upper="2.356" effort="200" velocity="2.0"/>
  </joint>
</robot>
