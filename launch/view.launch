<launch>
  <!-- The robot in rviz with policy_node's diagnosis on it, beside a running serve or demo launch
       (which load robot_description and run robot_state_publisher through sim.launch):
         roslaunch launch/demo.launch rviz:=true      (everything at once)
         roslaunch launch/view.launch truth:=joint_states_raw robot:=hopper
       diagnosis_markers draws a sphere on every link that carries an observed joint (red while a
       channel of the joint is flagged) and the flagged channels as text over the torso, and feeds a
       second robot_state_publisher the repaired values: the translucent ghost (links repaired/*)
       shows the state the policy acted on. See docs/ros.md#the-robot-in-rviz. -->
  <arg name="robot" default="hopper" doc="a built-in robot (hopper, walker2d, halfcheetah) or the absolute path of a robot spec file (the served model's robot)"/>
  <arg name="truth" default="joint_states" doc="the clean JointStates: joint_states_raw behind a fault injector"/>
  <arg name="rviz" default="true" doc="false: the markers and the ghost without rviz (headless)"/>
  <arg name="rviz_config" default="$(dirname)/../config/rviz/rcfd.rviz" doc="rviz display configuration"/>
  <param name="robot_description_repaired" command="rosrun rcfd_ros rcfd urdf --robot $(arg robot) --prefix repaired/"/>
  <node pkg="robot_state_publisher" type="robot_state_publisher" name="repaired_state_publisher">
    <remap from="robot_description" to="robot_description_repaired"/>
    <remap from="joint_states" to="rcfd/repaired_joint_states"/>
  </node>
  <node pkg="rcfd_ros" type="diagnosis_markers" name="diagnosis_markers" output="screen">
    <param name="robot" value="$(arg robot)"/>
    <remap from="joint_states_truth" to="$(arg truth)"/>
  </node>
  <node if="$(arg rviz)" pkg="rviz" type="rviz" name="rviz" args="-d $(arg rviz_config)"/>
</launch>
