<?xml version='1.0' encoding='utf-8'?>
<!-- mobile_like.urdf with a head and a gripper (written for torchfabrics' tests, MIT, like mobile_like.urdf): a
     pan / tilt head on the torso with a camera, two fingers on prismatic joints (the right one mimics the left) on
     the gripper; all off the arm's chain, so a fit sweeps them unless they are held (load_urdf(hold=...)). -->
<robot name="mobile_head_like">
  <link name="odom"/>
  <joint name="odom_joint" type="floating"><parent link="odom"/><child link="base_link"/></joint>
  <link name="base_link">
    <collision><origin xyz="0 0 0.18" rpy="0 0 0"/><geometry><cylinder radius="0.28" length="0.3"/></geometry></collision>
  </link>
  <link name="l_wheel_link">
    <collision><origin xyz="0 0 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.06" length="0.04"/></geometry></collision>
  </link>
  <joint name="l_wheel_joint" type="continuous"><parent link="base_link"/><child link="l_wheel_link"/>
    <origin xyz="0 0.19 0.06"/><axis xyz="0 1 0"/><limit effort="8.85" velocity="17.4"/></joint>
  <link name="r_wheel_link">
    <collision><origin xyz="0 0 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.06" length="0.04"/></geometry></collision>
  </link>
  <joint name="r_wheel_joint" type="continuous"><parent link="base_link"/><child link="r_wheel_link"/>
    <origin xyz="0 -0.19 0.06"/><axis xyz="0 1 0"/><limit effort="8.85" velocity="17.4"/></joint>
  <link name="torso_lift_link">
    <collision><origin xyz="0 0 0.3"/><geometry><box size="0.2 0.25 0.6"/></geometry></collision>
  </link>
  <joint name="torso_lift_joint" type="prismatic"><parent link="base_link"/><child link="torso_lift_link"/>
    <origin xyz="-0.09 0 0.38" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="0" upper="0.4" effort="450" velocity="0.1"/></joint>
  <link name="shoulder_pan_link">
    <collision><origin xyz="0.06 0 0"/><geometry><capsule radius="0.06" length="0.12"/></geometry></collision>
  </link>
  <joint name="shoulder_pan_joint" type="continuous"><parent link="torso_lift_link"/><child link="shoulder_pan_link"/>
    <origin xyz="0.12 0 0.6"/><axis xyz="0 0 1"/></joint>
  <link name="upper_arm_link">
    <collision><origin xyz="0.18 0 0" rpy="0 1.5708 0"/><geometry><capsule radius="0.055" length="0.3"/></geometry></collision>
  </link>
  <joint name="shoulder_lift_joint" type="revolute"><parent link="shoulder_pan_link"/><child link="upper_arm_link"/>
    <origin xyz="0.12 0 0"/><axis xyz="0 1 0"/><limit lower="-1.22" upper="1.52" effort="33.8" velocity="1.26"/></joint>
  <link name="forearm_link">
    <collision><origin xyz="0.15 0 0" rpy="0 1.5708 0"/><geometry><capsule radius="0.05" length="0.25"/></geometry></collision>
  </link>
  <joint name="elbow_roll_joint" type="revolute"><parent link="upper_arm_link"/><child link="forearm_link"/>
    <origin xyz="0.36 0 0"/><limit lower="-2.0" upper="2.0" effort="10" velocity="1.5"/></joint>
  <link name="wrist_link">
    <collision><origin xyz="0.05 0 0"/><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <joint name="wrist_flex_joint" type="revolute"><parent link="forearm_link"/><child link="wrist_link"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 1 0"/><limit lower="-2.16" upper="2.16" effort="5" velocity="2"/></joint>
  <link name="gripper_link"/>
  <joint name="gripper_axis" type="fixed"><parent link="wrist_link"/><child link="gripper_link"/>
    <origin xyz="0.15 0 0"/></joint>
  <link name="head_pan_link">
    <collision><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.08" length="0.08"/></geometry></collision>
  </link>
  <joint name="head_pan_joint" type="revolute"><parent link="torso_lift_link"/><child link="head_pan_link"/>
    <origin xyz="0.05 0 0.65"/><axis xyz="0 0 1"/><limit lower="-1.57" upper="1.57" effort="0.32" velocity="1.57"/></joint>
  <link name="head_tilt_link">
    <collision><origin xyz="0.03 0 0"/><geometry><box size="0.14 0.24 0.1"/></geometry></collision>
  </link>
  <joint name="head_tilt_joint" type="revolute"><parent link="head_pan_link"/><child link="head_tilt_link"/>
    <origin xyz="0.14 0 0.1"/><axis xyz="0 1 0"/><limit lower="-0.76" upper="1.45" effort="0.68" velocity="1.57"/></joint>
  <link name="head_camera_link">
    <visual><geometry><box size="0.03 0.12 0.03"/></geometry></visual>
  </link>
  <joint name="head_camera_joint" type="fixed"><parent link="head_tilt_link"/><child link="head_camera_link"/>
    <origin xyz="0.1 0 0.02"/></joint>
  <link name="l_finger_link">
    <collision><origin xyz="0.03 0 0"/><geometry><box size="0.06 0.015 0.03"/></geometry></collision>
  </link>
  <joint name="l_finger_joint" type="prismatic"><parent link="gripper_link"/><child link="l_finger_link"/>
    <origin xyz="-0.04 0.01 0"/><axis xyz="0 1 0"/><limit lower="0" upper="0.05" effort="60" velocity="0.05"/></joint>
  <link name="r_finger_link">
    <collision><origin xyz="0.03 0 0"/><geometry><box size="0.06 0.015 0.03"/></geometry></collision>
  </link>
  <joint name="r_finger_joint" type="prismatic"><parent link="gripper_link"/><child link="r_finger_link"/>
    <origin xyz="-0.04 -0.01 0"/><axis xyz="0 -1 0"/><limit lower="0" upper="0.05" effort="60" velocity="0.05"/>
    <mimic joint="l_finger_joint" multiplier="1" offset="0"/></joint>
  <gazebo reference="l_wheel_link"><mu1>1.0</mu1></gazebo>
</robot>
