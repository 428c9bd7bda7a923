<?xml version="1.0"?>
<!-- A two-link planar arm on a fixed base, swinging in the x-z plane under gravity: rcfd's
     example of a robot of one's own, described by a URDF that MuJoCo compiles (the spec,
     planar_arm.yaml, adds the motors). Walkthrough: docs/robot_spec.md. -->
<robot name="planar_arm">
  <mujoco>
    <!-- keep the fixed base as a body of its own (the root of tf), and the collision shapes only -->
    <compiler fusestatic="false" discardvisual="true"/>
  </mujoco>
  <link name="base">
    <inertial>
      <mass value="2.0"/>
      <inertia ixx="0.0033" ixy="0" ixz="0" iyy="0.0033" iyz="0" izz="0.0033"/>
    </inertial>
    <collision>
      <geometry><box size="0.1 0.1 0.1"/></geometry>
    </collision>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="upper_arm"/>
    <origin xyz="0 0.08 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.1" upper="3.1" effort="15" velocity="20"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0211" ixy="0" ixz="0" iyy="0.0211" iyz="0" izz="0.00045"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.5"/></geometry>
    </collision>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0 0.06 -0.5" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" effort="8" velocity="20"/>
    <dynamics damping="0.3"/>
  </joint>
  <link name="forearm">
    <inertial>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.0081" ixy="0" ixz="0" iyy="0.0081" iyz="0" izz="0.00019"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <geometry><cylinder radius="0.025" length="0.4"/></geometry>
    </collision>
  </link>
</robot>
