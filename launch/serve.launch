<launch>
  <!-- Serve a model bundle on the MuJoCo robot: sim_node joint_states -> policy_node -> rcfd/command. -->
  <arg name="model" doc="model bundle (.rcfd) from rcfd train"/>
  <arg name="robot" default="hopper" doc="a built-in robot (hopper, walker2d, halfcheetah) or the absolute path of a robot spec file (must match the model's channels)"/>
  <arg name="seed" default="0" doc="seed of the episode reset seeds (the episodes of rcfd eval --seed)"/>
  <arg name="mode" default="lockstep" doc="sim_node mode: lockstep or realtime"/>
  <arg name="input_timeout" default="0.5" doc="s without a valid JointState before policy_node sends the safe command"/>
  <arg name="use_sim_time" default="true" doc="sim_node drives /clock"/>
  <arg name="max_repaired" default="3" doc="RCFD models: more channels flagged at once gives the safe command"/>
  <arg name="repair" default="true" doc="RCFD models: false = diagnose only and act on the received values"/>
  <arg name="stuck_after" default="3" doc="RCFD models: a channel repeating its value bit for bit over this many messages is stuck (0: off)"/>
  <arg name="latch_offsets" default="false" doc="RCFD models: latch persistent offsets (biased sensors; see docs/ros.md)"/>
  <arg name="fault" default="none" doc="fault_injector_node between sim and policy: none (no injector), random, noise, bias, stuck, dropout, spike, delay"/>
  <arg name="fault_channels" default="[all]" doc="observation channels the fault hits, e.g. [thigh_joint/velocity], or [all]"/>
  <arg name="fault_magnitude" default="1.0" doc="in units of the channel's std (from the model); delay: messages"/>
  <arg name="fault_rate" default="0.3" doc="random and spike: probability per message"/>
  <arg name="fault_start" default="0" doc="s of message time before the fault starts"/>
  <arg name="fault_duration" default="0" doc="s the fault lasts (0 = forever)"/>
  <arg name="fault_period" default="0" doc="s between fault windows (0 = one window)"/>
  <arg name="fault_seed" default="0" doc="seed of the injector"/>
  <arg name="rviz" default="false" doc="true: the robot in rviz with the diagnosis on it (launch/view.launch)"/>
  <arg name="tf" default="true" doc="robot_description and /tf (robot_state_publisher)"/>
  <group if="$(eval fault != 'none')">
    <remap from="joint_states" to="joint_states_raw"/>
    <include file="$(dirname)/sim.launch">
      <arg name="robot" value="$(arg robot)"/>
      <arg name="seed" value="$(arg seed)"/>
      <arg name="mode" value="$(arg mode)"/>
      <arg name="use_sim_time" value="$(arg use_sim_time)"/>
      <arg name="tf" value="$(eval tf or rviz)"/>
    </include>
  </group>
  <node if="$(eval fault != 'none')" pkg="rcfd_ros" type="fault_injector_node" name="injector" output="screen" required="true">
    <remap from="joint_states_in" to="joint_states_raw"/>
    <param name="kind" value="$(arg fault)"/>
    <rosparam param="channels" subst_value="true">$(arg fault_channels)</rosparam>
    <param name="magnitude" value="$(arg fault_magnitude)"/>
    <param name="rate" value="$(arg fault_rate)"/>
    <param name="start" value="$(arg fault_start)"/>
    <param name="duration" value="$(arg fault_duration)"/>
    <param name="period" value="$(arg fault_period)"/>
    <param name="seed" value="$(arg fault_seed)"/>
    <param name="model" value="$(arg model)"/>
  </node>
  <include unless="$(eval fault != 'none')" file="$(dirname)/sim.launch">
    <arg name="robot" value="$(arg robot)"/>
    <arg name="seed" value="$(arg seed)"/>
    <arg name="mode" value="$(arg mode)"/>
    <arg name="use_sim_time" value="$(arg use_sim_time)"/>
    <arg name="tf" value="$(eval tf or rviz)"/>
  </include>
  <node pkg="rcfd_ros" type="policy_node" name="policy" output="screen" required="true">
    <param name="model" value="$(arg model)"/>
    <param name="input_timeout" value="$(arg input_timeout)"/>
    <param name="max_repaired" value="$(arg max_repaired)"/>
    <param name="repair" value="$(arg repair)"/>
    <param name="stuck_after" value="$(arg stuck_after)"/>
    <param name="latch_offsets" value="$(arg latch_offsets)"/>
  </node>
  <include if="$(arg rviz)" file="$(dirname)/view.launch">
    <arg name="robot" value="$(arg robot)"/>
    <arg name="truth" value="$(eval 'joint_states_raw' if fault != 'none' else 'joint_states')"/>
  </include>
</launch>
