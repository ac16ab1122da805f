<?xml version="1.0"?>
<!-- A Cartesian (gantry) test arm: three prismatic joints along x, y, z. Its joint-space inertia is diagonal and
     constant, M = diag(m1 + m2 + m3, m2 + m3, m3) = diag(9, 4, 1) kg, and gravity acts on z alone with a constant
     force, so dg/dq = 0: the frozen-configuration certificate must reduce to the per-axis check on it. -->
<robot name="cartesian_3p">
  <link name="base"/>
  <link name="carriage_x">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="5.0"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
  </link>
  <link name="carriage_y">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="3.0"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/></inertial>
  </link>
  <link name="carriage_z">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <link name="tip"/>
  <joint name="x" type="prismatic">
    <parent link="base"/><child link="carriage_x"/><origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-1.0" upper="1.0" velocity="1.0" effort="200"/>
  </joint>
  <joint name="y" type="prismatic">
    <parent link="carriage_x"/><child link="carriage_y"/><origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.0" upper="1.0" velocity="1.0" effort="200"/>
  </joint>
  <joint name="z" type="prismatic">
    <parent link="carriage_y"/><child link="carriage_z"/><origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.0" upper="1.0" velocity="1.0" effort="200"/>
  </joint>
  <joint name="tip_fixed" type="fixed">
    <parent link="carriage_z"/><child link="tip"/><origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
</robot>
