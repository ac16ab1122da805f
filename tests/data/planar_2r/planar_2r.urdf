<?xml version="1.0"?>
<!-- Planar 2R arm in the vertical x-z plane (joint axes along y), for tests with closed-form dynamics:
     l1 = 1.0 m, m1 = 1.0 kg at lc1 = 0.5 m, I1 = 0.1 kg m^2; l2 = 0.8 m, m2 = 0.8 kg at lc2 = 0.4 m, I2 = 0.05 kg m^2. -->
<robot name="planar_2r">
  <link name="base"/>
  <link name="link1">
    <inertial><origin xyz="0.5 0 0" rpy="0 0 0"/><mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
  </link>
  <link name="link2">
    <inertial><origin xyz="0.4 0 0" rpy="0 0 0"/><mass value="0.8"/>
      <inertia ixx="0.005" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/></inertial>
  </link>
  <link name="tip"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="link1"/><origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="3.0" effort="40"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="link1"/><child link="link2"/><origin xyz="1.0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="0.3" upper="2.8" velocity="3.0" effort="20"/>
  </joint>
  <joint name="tip_fixed" type="fixed">
    <parent link="link2"/><child link="tip"/><origin xyz="0.8 0 0" rpy="0 0 0"/>
  </joint>
</robot>
