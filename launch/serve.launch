<launch>
  <!-- Serve a model bundle on the MuJoCo robot: sim_node joint_states -> policy_node -> rcfd/command. -->
  <arg name="model" doc="model bundle (.rcfd) from rcfd train"/>
  <arg name="robot" default="hopper" doc="hopper, walker2d or halfcheetah (must match the model's channels)"/>
  <arg name="seed" default="0" doc="reset-noise seed of the first episode"/>
  <arg name="mode" default="lockstep" doc="sim_node mode: lockstep or realtime"/>
  <arg name="input_timeout" default="0.5" doc="s without a valid JointState before policy_node sends the safe command"/>
  <arg name="use_sim_time" default="true" doc="sim_node drives /clock"/>
  <arg name="max_repaired" default="3" doc="RCFD models: more channels flagged at once gives the safe command"/>
  <include file="$(dirname)/sim.launch">
    <arg name="robot" value="$(arg robot)"/>
    <arg name="seed" value="$(arg seed)"/>
    <arg name="mode" value="$(arg mode)"/>
    <arg name="use_sim_time" value="$(arg use_sim_time)"/>
  </include>
  <node pkg="rcfd_ros" type="policy_node" name="policy" output="screen" required="true">
    <param name="model" value="$(arg model)"/>
    <param name="input_timeout" value="$(arg input_timeout)"/>
    <param name="max_repaired" value="$(arg max_repaired)"/>
  </node>
</launch>
