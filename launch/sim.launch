<launch>
  <!-- The MuJoCo robot on ROS topics: joint_states, rcfd/transitions, rcfd/episode, /clock; with
       tf (the default) also robot_description (`rcfd urdf` of the robot's model: for a built-in
       robot the same as config/urdf/<robot>.urdf) and /tf: odom -> the root body (torso) from
       sim_node, the links below it from robot_state_publisher. -->
  <arg name="robot" default="hopper" doc="a built-in robot (hopper, walker2d, halfcheetah) or the absolute path of a robot spec file (docs/robot_spec.md)"/>
  <arg name="seed" default="0" doc="seed of the episode reset seeds, drawn as rcfd eval --seed draws them (the same episodes)"/>
  <arg name="mode" default="lockstep" doc="lockstep: step on each command (deterministic); realtime: step at the control rate"/>
  <arg name="real_time_factor" default="1.0" doc="realtime mode: simulated seconds per wall second"/>
  <arg name="use_sim_time" default="true" doc="true: sim_node publishes /clock and all stamps are simulated time"/>
  <arg name="tf" default="true" doc="robot_description and /tf (robot_state_publisher) for rviz"/>
  <arg name="rviz" default="false" doc="true: the robot in rviz (launch/view.launch; implies tf)"/>
  <param name="/use_sim_time" value="$(arg use_sim_time)"/>
  <param if="$(eval tf or rviz)" name="robot_description" command="rosrun rcfd_ros rcfd urdf --robot $(arg robot)"/>
  <node if="$(eval tf or rviz)" pkg="robot_state_publisher" type="robot_state_publisher" name="robot_state_publisher"/>
  <node pkg="rcfd_ros" type="sim_node" name="sim" output="screen" required="true">
    <param name="robot" value="$(arg robot)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="mode" value="$(arg mode)"/>
    <param name="real_time_factor" value="$(arg real_time_factor)"/>
    <param name="publish_tf" value="$(eval tf or rviz)"/>
  </node>
  <include if="$(arg rviz)" file="$(dirname)/view.launch">
    <arg name="robot" value="$(arg robot)"/>
  </include>
</launch>
