<?xml version="1.0"?>
<!-- Mitsubishi PA10-7CE, toolkit default model (docs/model.md §5).
  Kinematics: the chapter's standard-DH lengths d1=0.317, d3=0.450, d5=0.480, d7=0.070 m, twists +,-,+,-,+,-,0.
  Masses and centres of mass: MHI set (PA10-7C data reused on 7CE lengths, assumption A1); link 1 from OpenHRP3.
  Inertia tensors about the CoM: HuMAnS radii of gyration scaled to the MHI masses, Iyy/Izz swapped on links
  2, 4, 6 (approximation, assumption A3). Rotor inertias (armature) are in the sidecar robot.yaml. -->
<robot name="pa10_7ce">
  <link name="base_link">
    <inertial><origin xyz="0 0 0.075" rpy="0 0 0"/><mass value="3.04"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <link name="link1">
    <inertial><origin xyz="0 0 -0.16682" rpy="0 0 0"/><mass value="9.78"/><inertia ixx="0.13015885900216917" ixy="0" ixz="0" iyy="0.13015885900216917" iyz="0" izz="0.05627891453362255"/></inertial>
  </link>
  <joint name="S1" type="revolute">
    <parent link="base_link"/><child link="link1"/>
    <origin xyz="0 0 0.317" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="0.995" effort="158"/>
  </joint>
  <link name="link2">
    <inertial><origin xyz="0 0.06325 0" rpy="0 0 0"/><mass value="8.41"/><inertia ixx="0.10262624168514414" ixy="0" ixz="0" iyy="0.033833933481152996" iyz="0" izz="0.10262624168514414"/></inertial>
  </link>
  <joint name="S2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.6929693744344996" upper="1.6929693744344996" velocity="0.995" effort="158"/>
  </joint>
  <link name="link3">
    <inertial><origin xyz="0 0 -0.08944" rpy="0 0 0"/><mass value="3.51"/><inertia ixx="0.005055893617021277" ixy="0" ixz="0" iyy="0.005055893617021277" iyz="0" izz="0.0035623575"/></inertial>
  </link>
  <joint name="S3" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0 0.45 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="1.99" effort="68"/>
  </joint>
  <link name="link4">
    <inertial><origin xyz="0 0.04609 0" rpy="0 0 0"/><mass value="4.31"/><inertia ixx="0.017163941176470583" ixy="0" ixz="0" iyy="0.012093627598039213" iyz="0" izz="0.017163941176470583"/></inertial>
  </link>
  <joint name="E1" type="revolute">
    <parent link="link3"/><child link="link4"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.4958208303518914" upper="2.4958208303518914" velocity="1.99" effort="68"/>
  </joint>
  <link name="link5">
    <inertial><origin xyz="0 0 -0.1647" rpy="0 0 0"/><mass value="3.45"/><inertia ixx="0.0033654115517241377" ixy="0" ixz="0" iyy="0.0033654115517241377" iyz="0" izz="0.003631550632183908"/></inertial>
  </link>
  <joint name="E2" type="revolute">
    <parent link="link4"/><child link="link5"/>
    <origin xyz="0 0.48 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.71238898038469" upper="4.71238898038469" velocity="6.2832" effort="17"/>
  </joint>
  <link name="link6">
    <inertial><origin xyz="0 -0.03 0" rpy="0 0 0"/><mass value="1.46"/><inertia ixx="0.002099719806763285" ixy="0" ixz="0" iyy="0.0008047632850241547" iyz="0" izz="0.002099719806763285"/></inertial>
  </link>
  <joint name="W1" type="revolute">
    <parent link="link5"/><child link="link6"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="6.2832" effort="17"/>
  </joint>
  <link name="link7">
    <inertial><origin xyz="0 0 -0.029" rpy="0 0 0"/><mass value="0.24"/><inertia ixx="0.00012100571428571427" ixy="0" ixz="0" iyy="0.00012100571428571427" iyz="0" izz="9.142857142857143e-05"/></inertial>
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
