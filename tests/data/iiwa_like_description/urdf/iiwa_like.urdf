<?xml version="1.0" encoding="UTF-8"?>
<!-- A KUKA LBR iiwa 14-like 7-dof arm, written for torchfabrics' tests in the style of ROS robot descriptions
     (MIT, like torchfabrics; no vendor file was copied): the published link offsets (0.1575, 0.2025, 0.2045,
     0.2155, 0.1845, 0.2155, 0.081 m; flange 0.126 m) and joint limits (+-170, 120, 170, 120, 170, 120, 175 deg),
     every joint about its local z, alternate frames turned by +-90 deg about x (as in tests/test_safe_step.py).
     Collision meshes: capsules written by ../make_meshes.py in STL (link_0 in millimetres), OBJ and DAE, named
     by package:// URIs and one relative path; the visual meshes it names are deliberately not shipped. -->
<robot name="iiwa_like">
  <link name="world"/>
  <joint name="world_iiwa_joint" type="fixed"><parent link="world"/><child link="link_0"/>
    <origin xyz="0 0 0" rpy="0 0 0"/></joint>
  <link name="link_0">
    <inertial><origin xyz="0 0 0.07" rpy="0 0 0"/><mass value="4"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="package://iiwa_like_description/meshes/visual/link_0.dae"/></geometry>
      <material name="Grey"><color rgba="0.4 0.4 0.4 1.0"/></material></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="package://iiwa_like_description/meshes/collision/link_0.stl" scale="0.001 0.001 0.001"/></geometry></collision>
  </link>
  <joint name="iiwa_joint_1" type="revolute">
    <parent link="link_0"/>
    <child link="link_1"/>
    <origin xyz="0 0 0.1575" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="300" velocity="10"/>
    <safety_controller soft_lower_limit="-2.917" soft_upper_limit="2.917" k_position="100" k_velocity="2"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="link_1">
    <inertial><origin xyz="0 0 0.07" rpy="0 0 0"/><mass value="4"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="package://iiwa_like_description/meshes/visual/link_1.dae"/></geometry>
      <material name="Grey"><color rgba="0.4 0.4 0.4 1.0"/></material></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="package://iiwa_like_description/meshes/collision/link_1.stl"/></geometry></collision>
  </link>
  <joint name="iiwa_joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0 0 0.2025" rpy="1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.094" upper="2.094" effort="300" velocity="10"/>
    <safety_controller soft_lower_limit="-2.044" soft_upper_limit="2.044" k_position="100" k_velocity="2"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="link_2">
    <inertial><origin xyz="0 0 0.07" rpy="0 0 0"/><mass value="4"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="package://iiwa_like_description/meshes/visual/link_2.dae"/></geometry>
      <material name="Grey"><color rgba="0.4 0.4 0.4 1.0"/></material></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="package://iiwa_like_description/meshes/collision/link_2.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0.2045" rpy="1.5708 0 0"/><geometry><cylinder radius="0.075" length="0.16"/></geometry></collision>
  </link>
  <joint name="iiwa_joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0 0 0.2045" rpy="-1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="300" velocity="10"/>
    <safety_controller soft_lower_limit="-2.917" soft_upper_limit="2.917" k_position="100" k_velocity="2"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="link_3">
    <inertial><origin xyz="0 0 0.07" rpy="0 0 0"/><mass value="4"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="package://iiwa_like_description/meshes/visual/link_3.dae"/></geometry>
      <material name="Grey"><color rgba="0.4 0.4 0.4 1.0"/></material></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="package://iiwa_like_description/meshes/collision/link_3.obj"/></geometry></collision>
  </link>
  <joint name="iiwa_joint_4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0 0 0.2155" rpy="1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.094" upper="2.094" effort="300" velocity="10"/>
    <safety_controller soft_lower_limit="-2.044" soft_upper_limit="2.044" k_position="100" k_velocity="2"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="link_4">
    <inertial><origin xyz="0 0 0.07" rpy="0 0 0"/><mass value="4"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="package://iiwa_like_description/meshes/visual/link_4.dae"/></geometry>
      <material name="Grey"><color rgba="0.4 0.4 0.4 1.0"/></material></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="package://iiwa_like_description/meshes/collision/link_4.obj"/></geometry></collision>
    <collision><origin xyz="0 0 0.1845" rpy="1.5708 0 0"/><geometry><cylinder radius="0.075" length="0.16"/></geometry></collision>
  </link>
  <joint name="iiwa_joint_5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0 0 0.1845" rpy="-1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="300" velocity="10"/>
    <safety_controller soft_lower_limit="-2.917" soft_upper_limit="2.917" k_position="100" k_velocity="2"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="link_5">
    <inertial><origin xyz="0 0 0.07" rpy="0 0 0"/><mass value="4"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="package://iiwa_like_description/meshes/visual/link_5.dae"/></geometry>
      <material name="Grey"><color rgba="0.4 0.4 0.4 1.0"/></material></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="package://iiwa_like_description/meshes/collision/link_5.dae"/></geometry></collision>
  </link>
  <joint name="iiwa_joint_6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0 0 0.2155" rpy="1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.094" upper="2.094" effort="300" velocity="10"/>
    <safety_controller soft_lower_limit="-2.044" soft_upper_limit="2.044" k_position="100" k_velocity="2"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="link_6">
    <inertial><origin xyz="0 0 0.07" rpy="0 0 0"/><mass value="4"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="package://iiwa_like_description/meshes/visual/link_6.dae"/></geometry>
      <material name="Grey"><color rgba="0.4 0.4 0.4 1.0"/></material></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="package://iiwa_like_description/meshes/collision/link_6.dae"/></geometry></collision>
  </link>
  <joint name="iiwa_joint_7" type="revolute">
    <parent link="link_6"/>
    <child link="link_7"/>
    <origin xyz="0 0 0.081" rpy="-1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.054" upper="3.054" effort="300" velocity="10"/>
    <safety_controller soft_lower_limit="-3.004" soft_upper_limit="3.004" k_position="100" k_velocity="2"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="link_7">
    <inertial><origin xyz="0 0 0.07" rpy="0 0 0"/><mass value="4"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="package://iiwa_like_description/meshes/visual/link_7.dae"/></geometry>
      <material name="Grey"><color rgba="0.4 0.4 0.4 1.0"/></material></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="../meshes/collision/link_7.obj"/></geometry></collision>
  </link>
  <link name="tool">
    <collision><geometry><mesh filename="package://iiwa_like_description/meshes/collision/tool.stl"/></geometry></collision>
  </link>
  <joint name="tool_joint" type="fixed"><parent link="link_7"/><child link="tool"/><origin xyz="0 0 0.126"/></joint>
  <link name="camera_link">
    <visual><geometry><mesh filename="package://realsense2_description/meshes/d435.dae"/></geometry></visual>
    <collision><origin xyz="0 0 0.0125"/><geometry><box size="0.09 0.025 0.025"/></geometry></collision>
  </link>
  <joint name="camera_joint" type="fixed"><parent link="link_7"/><child link="camera_link"/>
    <origin xyz="0 -0.06 0.09" rpy="0 0 0"/></joint>
  <transmission name="iiwa_tran_1">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="iiwa_joint_1"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="iiwa_motor_1"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
      <mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="iiwa_tran_2">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="iiwa_joint_2"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="iiwa_motor_2"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
      <mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="iiwa_tran_3">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="iiwa_joint_3"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="iiwa_motor_3"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
      <mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="iiwa_tran_4">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="iiwa_joint_4"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="iiwa_motor_4"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
      <mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="iiwa_tran_5">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="iiwa_joint_5"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="iiwa_motor_5"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
      <mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="iiwa_tran_6">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="iiwa_joint_6"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="iiwa_motor_6"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
      <mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="iiwa_tran_7">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="iiwa_joint_7"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="iiwa_motor_7"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
      <mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <gazebo><plugin name="gazebo_ros_control" filename="libgazebo_ros_control.so"><robotNamespace>/iiwa</robotNamespace></plugin></gazebo>
  <gazebo reference="link_0"><material>Gazebo/Grey</material><mu1>0.2</mu1><mu2>0.2</mu2></gazebo>
  <gazebo reference="link_1"><material>Gazebo/Grey</material><mu1>0.2</mu1><mu2>0.2</mu2></gazebo>
  <gazebo reference="link_2"><material>Gazebo/Grey</material><mu1>0.2</mu1><mu2>0.2</mu2></gazebo>
  <gazebo reference="link_3"><material>Gazebo/Grey</material><mu1>0.2</mu1><mu2>0.2</mu2></gazebo>
  <gazebo reference="link_4"><material>Gazebo/Grey</material><mu1>0.2</mu1><mu2>0.2</mu2></gazebo>
  <gazebo reference="link_5"><material>Gazebo/Grey</material><mu1>0.2</mu1><mu2>0.2</mu2></gazebo>
  <gazebo reference="link_6"><material>Gazebo/Grey</material><mu1>0.2</mu1><mu2>0.2</mu2></gazebo>
  <gazebo reference="link_7"><material>Gazebo/Grey</material><mu1>0.2</mu1><mu2>0.2</mu2></gazebo>
</robot>
