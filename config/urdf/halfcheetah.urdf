<?xml version="1.0"?>
<!-- generated from the MuJoCo model by `rcfd urdf`: do not edit (docs/ros.md#the-robot-in-rviz) -->
<robot name="halfcheetah">
  <material name="rgba_808080ff"><color rgba="0.5 0.5 0.5 1"/></material>
  <link name="torso">
    <inertial>
      <origin xyz="0.149137931 0 0.0248563218" rpy="1.479475803 0 1.570796327"/>
      <mass value="6.36031332"/>
      <inertia ixx="0.894453607" ixy="0" ixz="0" iyy="0.883565022" iyz="0" izz="0.0176177962"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 -1.570796327 0"/>
      <geometry><cylinder radius="0.046" length="1"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 -1.570796327 0"/>
      <geometry><cylinder radius="0.046" length="1"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 -1.570796327 0"/>
      <geometry><sphere radius="0.046"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="0.5 0 0" rpy="0 -1.570796327 0"/>
      <geometry><sphere radius="0.046"/></geometry>
    </collision>
    <visual>
      <origin xyz="-0.5 0 0" rpy="0 -1.570796327 0"/>
      <geometry><sphere radius="0.046"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="-0.5 0 0" rpy="0 -1.570796327 0"/>
      <geometry><sphere radius="0.046"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.6 0 0.1" rpy="0 0.87 0"/>
      <geometry><cylinder radius="0.046" length="0.3"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="0.6 0 0.1" rpy="0 0.87 0"/>
      <geometry><cylinder radius="0.046" length="0.3"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.4853506594 0 0.003276017914" rpy="0 0.87 0"/>
      <geometry><sphere radius="0.046"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="0.4853506594 0 0.003276017914" rpy="0 0.87 0"/>
      <geometry><sphere radius="0.046"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.7146493406 0 0.1967239821" rpy="0 0.87 0"/>
      <geometry><sphere radius="0.046"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="0.7146493406 0 0.1967239821" rpy="0 0.87 0"/>
      <geometry><sphere radius="0.046"/></geometry>
    </collision>
  </link>
  <link name="bthigh">
    <inertial>
      <origin xyz="0.1 0 -0.13" rpy="-3.141592654 0.6584074012 -3.141592654"/>
      <mass value="1.53524804"/>
      <inertia ixx="0.0152557598" ixy="0" ixz="0" iyy="0.0152557598" iyz="0" izz="0.00162429243"/>
    </inertial>
    <visual>
      <origin xyz="0.1 0 -0.13" rpy="3.141592654 0.6584073464 3.141592654"/>
      <geometry><cylinder radius="0.046" length="0.29"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="0.1 0 -0.13" rpy="3.141592654 0.6584073464 3.141592654"/>
      <geometry><cylinder radius="0.046" length="0.29"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.01128060581 0 -0.01530968177" rpy="3.141592654 0.6584073464 3.141592654"/>
      <geometry><sphere radius="0.046"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="0.01128060581 0 -0.01530968177" rpy="3.141592654 0.6584073464 3.141592654"/>
      <geometry><sphere radius="0.046"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.1887193942 0 -0.2446903182" rpy="3.141592654 0.6584073464 3.141592654"/>
      <geometry><sphere radius="0.046"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="0.1887193942 0 -0.2446903182" rpy="3.141592654 0.6584073464 3.141592654"/>
      <geometry><sphere radius="0.046"/></geometry>
    </collision>
  </link>
  <link name="bshin">
    <inertial>
      <origin xyz="-0.14 0 -0.07" rpy="3.141592654 -1.111592549 3.141592654"/>
      <mass value="1.58093995"/>
      <inertia ixx="0.0166083011" ixy="0" ixz="0" iyy="0.0166083011" iyz="0" izz="0.00167263446"/>
    </inertial>
    <visual>
      <origin xyz="-0.14 0 -0.07" rpy="3.141592654 -1.111592654 3.141592654"/>
      <geometry><cylinder radius="0.046" length="0.3"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="-0.14 0 -0.07" rpy="3.141592654 -1.111592654 3.141592654"/>
      <geometry><cylinder radius="0.046" length="0.3"/></geometry>
    </collision>
    <visual>
      <origin xyz="-0.005539138827 0 -0.00351483765" rpy="3.141592654 -1.111592654 3.141592654"/>
      <geometry><sphere radius="0.046"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="-0.005539138827 0 -0.00351483765" rpy="3.141592654 -1.111592654 3.141592654"/>
      <geometry><sphere radius="0.046"/></geometry>
    </collision>
    <visual>
      <origin xyz="-0.2744608612 0 -0.1364851623" rpy="3.141592654 -1.111592654 3.141592654"/>
      <geometry><sphere radius="0.046"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="-0.2744608612 0 -0.1364851623" rpy="3.141592654 -1.111592654 3.141592654"/>
      <geometry><sphere radius="0.046"/></geometry>
    </collision>
  </link>
  <link name="bfoot">
    <inertial>
      <origin xyz="0.03 0 -0.097" rpy="0 -0.2699999866 0"/>
      <mass value="1.0691906"/>
      <inertia ixx="0.00544431854" ixy="0" ixz="0" iyy="0.00544431854" iyz="0" izz="0.00113120366"/>
    </inertial>
    <visual>
      <origin xyz="0.03 0 -0.097" rpy="0 -0.27 0"/>
      <geometry><cylinder radius="0.046" length="0.188"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="0.03 0 -0.097" rpy="0 -0.27 0"/>
      <geometry><cylinder radius="0.046" length="0.188"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.05507275505 0 -0.1875944643" rpy="0 -0.27 0"/>
      <geometry><sphere radius="0.046"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="0.05507275505 0 -0.1875944643" rpy="0 -0.27 0"/>
      <geometry><sphere radius="0.046"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.004927244951 0 -0.006405535742" rpy="0 -0.27 0"/>
      <geometry><sphere radius="0.046"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="0.004927244951 0 -0.006405535742" rpy="0 -0.27 0"/>
      <geometry><sphere radius="0.046"/></geometry>
    </collision>
  </link>
  <link name="fthigh">
    <inertial>
      <origin xyz="-0.07 0 -0.12" rpy="0 0.5200000817 0"/>
      <mass value="1.42558747"/>
      <inertia ixx="0.0123185013" ixy="0" ixz="0" iyy="0.0123185013" iyz="0" izz="0.00150827154"/>
    </inertial>
    <visual>
      <origin xyz="-0.07 0 -0.12" rpy="0 0.52 0"/>
      <geometry><cylinder radius="0.046" length="0.266"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="-0.07 0 -0.12" rpy="0 0.52 0"/>
      <geometry><cylinder radius="0.046" length="0.266"/></geometry>
    </collision>
    <visual>
      <origin xyz="-0.1360850583 0 -0.2354199509" rpy="0 0.52 0"/>
      <geometry><sphere radius="0.046"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="-0.1360850583 0 -0.2354199509" rpy="0 0.52 0"/>
      <geometry><sphere radius="0.046"/></geometry>
    </collision>
    <visual>
      <origin xyz="-0.003914941667 0 -0.004580049103" rpy="0 0.52 0"/>
      <geometry><sphere radius="0.046"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="-0.003914941667 0 -0.004580049103" rpy="0 0.52 0"/>
      <geometry><sphere radius="0.046"/></geometry>
    </collision>
  </link>
  <link name="fshin">
    <inertial>
      <origin xyz="0.065 0 -0.09" rpy="0 -0.5999999808 0"/>
      <mass value="1.17885117"/>
      <inertia ixx="0.00716269974" ixy="0" ixz="0" iyy="0.00716269974" iyz="0" izz="0.00124722454"/>
    </inertial>
    <visual>
      <origin xyz="0.065 0 -0.09" rpy="0 -0.6 0"/>
      <geometry><cylinder radius="0.046" length="0.212"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="0.065 0 -0.09" rpy="0 -0.6 0"/>
      <geometry><cylinder radius="0.046" length="0.212"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.1248521022 0 -0.1774855752" rpy="0 -0.6 0"/>
      <geometry><sphere radius="0.046"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="0.1248521022 0 -0.1774855752" rpy="0 -0.6 0"/>
      <geometry><sphere radius="0.046"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.00514789782 0 -0.00251442482" rpy="0 -0.6 0"/>
      <geometry><sphere radius="0.046"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="0.00514789782 0 -0.00251442482" rpy="0 -0.6 0"/>
      <geometry><sphere radius="0.046"/></geometry>
    </collision>
  </link>
  <link name="ffoot">
    <inertial>
      <origin xyz="0.045 0 -0.07" rpy="0 -0.5999999808 0"/>
      <mass value="0.84986945"/>
      <inertia ixx="0.00289975457" ixy="0" ixz="0" iyy="0.00289975457" iyz="0" izz="0.00089916188"/>
    </inertial>
    <visual>
      <origin xyz="0.045 0 -0.07" rpy="0 -0.6 0"/>
      <geometry><cylinder radius="0.046" length="0.14"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="0.045 0 -0.07" rpy="0 -0.6 0"/>
      <geometry><cylinder radius="0.046" length="0.14"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.08452497314 0 -0.127773493" rpy="0 -0.6 0"/>
      <geometry><sphere radius="0.046"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="0.08452497314 0 -0.127773493" rpy="0 -0.6 0"/>
      <geometry><sphere radius="0.046"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.005475026862 0 -0.01222650696" rpy="0 -0.6 0"/>
      <geometry><sphere radius="0.046"/></geometry>
      <material name="rgba_808080ff"/>
    </visual>
    <collision>
      <origin xyz="0.005475026862 0 -0.01222650696" rpy="0 -0.6 0"/>
      <geometry><sphere radius="0.046"/></geometry>
    </collision>
  </link>
  <joint name="bthigh" type="revolute">
    <parent link="torso"/>
    <child link="bthigh"/>
    <origin xyz="-0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.52" upper="1.05" effort="120" velocity="0"/>
    <dynamics damping="6"/>
  </joint>
  <joint name="bshin" type="revolute">
    <parent link="bthigh"/>
    <child link="bshin"/>
    <origin xyz="0.16 0 -0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.785" upper="0.785" effort="90" velocity="0"/>
    <dynamics damping="4.5"/>
  </joint>
  <joint name="bfoot" type="revolute">
    <parent link="bshin"/>
    <child link="bfoot"/>
    <origin xyz="-0.28 0 -0.14" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.4" upper="0.785" effort="60" velocity="0"/>
    <dynamics damping="3"/>
  </joint>
  <joint name="fthigh" type="revolute">
    <parent link="torso"/>
    <child link="fthigh"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1" upper="0.7" effort="120" velocity="0"/>
    <dynamics damping="4.5"/>
  </joint>
  <joint name="fshin" type="revolute">
    <parent link="fthigh"/>
    <child link="fshin"/>
    <origin xyz="-0.14 0 -0.24" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.2" upper="0.87" effort="60" velocity="0"/>
    <dynamics damping="3"/>
  </joint>
  <joint name="ffoot" type="revolute">
    <parent link="fshin"/>
    <child link="ffoot"/>
    <origin xyz="0.13 0 -0.18" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="0.5" effort="30" velocity="0"/>
    <dynamics damping="1.5"/>
  </joint>
</robot>
