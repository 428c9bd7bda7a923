<launch>
  <!-- The MuJoCo robot on ROS topics: joint_states, rcfd/transitions, rcfd/episode, /clock. -->
  <arg name="robot" default="hopper" doc="hopper, walker2d or halfcheetah"/>
  <arg name="seed" default="0" doc="seed of the episode reset seeds, drawn as rcfd eval --seed draws them (the same episodes)"/>
  <arg name="mode" default="lockstep" doc="lockstep: step on each command (deterministic); realtime: step at the control rate"/>
  <arg name="real_time_factor" default="1.0" doc="realtime mode: simulated seconds per wall second"/>
  <arg name="use_sim_time" default="true" doc="true: sim_node publishes /clock and all stamps are simulated time"/>
  <param name="/use_sim_time" value="$(arg use_sim_time)"/>
  <node pkg="rcfd_ros" type="sim_node" name="sim" output="screen" required="true">
    <param name="robot" value="$(arg robot)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="mode" value="$(arg mode)"/>
    <param name="real_time_factor" value="$(arg real_time_factor)"/>
  </node>
</launch>
