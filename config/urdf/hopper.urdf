<?xml version="1.0"?>
<!-- generated from the MuJoCo model by `rcfd urdf`: do not edit (docs/ros.md#the-robot-in-rviz) -->
<robot name="hopper">
  <material name="rgba_808080ff"><color rgba="0.5 0.5 0.5 1"/></material>
  <link name="torso">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="3.53429174"/>
      <inertia ixx="0.0618501054" ixy="0" ixz="0" iyy="0.0618501054" iyz="0" izz="0.00441786467"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.4"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.4"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
  </link>
  <link name="thigh">
    <inertial>
      <origin xyz="0 0 -0.225" rpy="0 0 0"/>
      <mass value="3.92699082"/>
      <inertia ixx="0.0842666779" ixy="0" ixz="0" iyy="0.0842666779" iyz="0" izz="0.00490873852"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.225" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.45"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.225" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.45"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 -0.45" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.45" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
  </link>
  <link name="leg">
    <inertial>
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <mass value="2.71433605"/>
      <inertia ixx="0.0670441005" ixy="0" ixz="0" iyy="0.0670441005" iyz="0" izz="0.00217146884"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.5"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.5"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 -0.5" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.5" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
    </collision>
  </link>
  <link name="foot">
    <inertial>
      <origin xyz="0.065 0 0" rpy="0 -1.570796327 0"/>
      <mass value="5.0893801"/>
      <inertia ixx="0.0904637313" ixy="0" ixz="0" iyy="0.0904637313" iyz="0" izz="0.00916088418"/>
    </inertial>
    <visual>
      <origin xyz="0.065 0 0" rpy="0 -1.570796327 0"/>
      <geometry><cylinder radius="0.06" length="0.39"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="0.065 0 0" rpy="0 -1.570796327 0"/>
      <geometry><cylinder radius="0.06" length="0.39"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.26 0 0" rpy="0 -1.570796327 0"/>
      <geometry><sphere radius="0.06"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="0.26 0 0" rpy="0 -1.570796327 0"/>
      <geometry><sphere radius="0.06"/></geometry>
    </collision>
    <visual>
      <origin xyz="-0.13 0 0" rpy="0 -1.570796327 0"/>
      <geometry><sphere radius="0.06"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="-0.13 0 0" rpy="0 -1.570796327 0"/>
      <geometry><sphere radius="0.06"/></geometry>
    </collision>
  </link>
  <joint name="thigh_joint" type="revolute">
    <parent link="torso"/>
    <child link="thigh"/>
    <origin xyz="0 0 -0.2" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.61799" upper="0" effort="200" velocity="10"/>
    <dynamics damping="1"/>
  </joint>
  <joint name="leg_joint" type="revolute">
    <parent link="thigh"/>
    <child link="leg"/>
    <origin xyz="0 0 -0.45" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.61799" upper="0" effort="200" velocity="10"/>
    <dynamics damping="1"/>
  </joint>
  <joint name="foot_joint" type="revolute">
    <parent link="leg"/>
    <child link="foot"/>
    <origin xyz="0 0 -0.5" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.785398" upper="0.785398" effort="200" velocity="10"/>
    <dynamics damping="1"/>
  </joint>
</robot>
