<?xml version="1.0"?>
<!-- Mitsubishi PA10-7CE with the HuMAnS (INRIA 2005) parameter set, for comparison (docs/model.md §2.3).
  Kinematics as pa10_7ce. Masses, CoMs and diagonal tensors verbatim from HuMAnS DynamicData.maple, the tensors
  read as inertia about the CoM (the only physically valid reading; HuMAnS itself uses them about the frame origin). -->
<robot name="pa10_7ce_humans">
  <link name="base_link">
    <inertial><origin xyz="0 0 0.075" rpy="0 0 0"/><mass value="3.04"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <link name="link1">
    <inertial><origin xyz="0 0 -0.01" rpy="0 0 0"/><mass value="9.22"/><inertia ixx="0.122706" ixy="0" ixz="0" iyy="0.122706" iyz="0" izz="0.0530564"/></inertial>
  </link>
  <joint name="S1" type="revolute">
    <parent link="base_link"/><child link="link1"/>
    <origin xyz="0 0 0.317" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="0.995" effort="158"/>
  </joint>
  <link name="link2">
    <inertial><origin xyz="0 0.2 0" rpy="0 0 0"/><mass value="4.51"/><inertia ixx="0.055035" ixy="0" ixz="0" iyy="0.055035" iyz="0" izz="0.018144"/></inertial>
  </link>
  <joint name="S2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.6929693744344996" upper="1.6929693744344996" velocity="0.995" effort="158"/>
  </joint>
  <link name="link3">
    <inertial><origin xyz="0 0 -0.035" rpy="0 0 0"/><mass value="5.64"/><inertia ixx="0.008124" ixy="0" ixz="0" iyy="0.008124" iyz="0" izz="0.00572413"/></inertial>
  </link>
  <joint name="S3" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0 0.45 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="1.99" effort="68"/>
  </joint>
  <link name="link4">
    <inertial><origin xyz="0 0.115 0" rpy="0 0 0"/><mass value="2.04"/><inertia ixx="0.008124" ixy="0" ixz="0" iyy="0.008124" iyz="0" izz="0.00572413"/></inertial>
  </link>
  <joint name="E1" type="revolute">
    <parent link="link3"/><child link="link4"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.4958208303518914" upper="2.4958208303518914" velocity="1.99" effort="68"/>
  </joint>
  <link name="link5">
    <inertial><origin xyz="0 0 -0.084" rpy="0 0 0"/><mass value="2.61"/><inertia ixx="0.002546007" ixy="0" ixz="0" iyy="0.002546007" iyz="0" izz="0.002747347"/></inertial>
  </link>
  <joint name="E2" type="revolute">
    <parent link="link4"/><child link="link5"/>
    <origin xyz="0 0.48 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.71238898038469" upper="4.71238898038469" velocity="6.2832" effort="17"/>
  </joint>
  <link name="link6">
    <inertial><origin xyz="0 0.042 0" rpy="0 0 0"/><mass value="2.07"/><inertia ixx="0.002977" ixy="0" ixz="0" iyy="0.002977" iyz="0" izz="0.001141"/></inertial>
  </link>
  <joint name="W1" type="revolute">
    <parent link="link5"/><child link="link6"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="6.2832" effort="17"/>
  </joint>
  <link name="link7">
    <inertial><origin xyz="0 0 -0.048" rpy="0 0 0"/><mass value="1.05"/><inertia ixx="0.0005294" ixy="0" ixz="0" iyy="0.0005294" iyz="0" izz="0.0004"/></inertial>
  </link>
  <joint name="W2" type="revolute">
    <parent link="link6"/><child link="link7"/>
    <origin xyz="0 0.07 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.71238898038469" upper="4.71238898038469" velocity="6.2832" effort="17"/>
  </joint>
  <link name="flange"/>
  <joint name="flange_fixed" type="fixed">
    <parent link="link7"/><child link="flange"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
</robot>
