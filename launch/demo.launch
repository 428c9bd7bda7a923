<launch>
  <!-- The RCFD demo through ROS: sim_node -> fault_injector_node (live faults) -> policy_node
       (RCFD: diagnose, repair, act) -> sim_node, scored by episode_monitor: per-episode returns and
       normalised scores, detection precision/recall against the injector's rcfd/faults. With the
       defaults it starts at once on the shipped pretrained Hopper bundle:
         roslaunch launch/demo.launch                 (repair on)
         roslaunch launch/demo.launch repair:=false   (the same faults, repair off)
         roslaunch launch/demo.launch rviz:=true      (the robot in rviz, in real time)
       It ends after `episodes` episodes. -->
  <arg name="model" default="$(dirname)/../bags/hopper-rcfd.rcfd" doc="RCFD bundle (default: the shipped pretrained Hopper bundle, see bags/README.md)"/>
  <arg name="robot" default="hopper" doc="a built-in robot (hopper, walker2d, halfcheetah) or the absolute path of a robot spec file (must match the model)"/>
  <arg name="episodes" default="10" doc="episodes to run before the summary (0: run until Ctrl-C)"/>
  <arg name="seed" default="42" doc="episode seeds, as rcfd eval --seed draws them"/>
  <arg name="repair" default="true" doc="false: diagnose only and act on the received values"/>
  <arg name="fault" default="random" doc="none, random (the paper's random attack), noise, bias, stuck, dropout, spike, delay"/>
  <arg name="fault_channels" default="[all]" doc="observation channels the fault hits, e.g. [thigh_joint/velocity], or [all]"/>
  <arg name="fault_magnitude" default="1.0" doc="in units of the channel's std (from the model)"/>
  <arg name="fault_rate" default="0.3" doc="random and spike: probability per message"/>
  <arg name="fault_seed" default="0" doc="seed of the injector"/>
  <arg name="fault_start" default="0" doc="s of message time before the fault starts"/>
  <arg name="fault_duration" default="0" doc="s the fault lasts (0 = forever)"/>
  <arg name="stuck_after" default="3" doc="a channel repeating its value bit for bit over this many messages is stuck (0: off)"/>
  <arg name="latch_offsets" default="false" doc="latch persistent offsets (biased sensors; see docs/ros.md)"/>
  <arg name="max_repaired" default="1000" doc="more channels flagged at once gives the safe command (1000 = never, on any robot: the random attack hits every channel, as rcfd eval --obs-noise does; policy_node holds a value above the model's channel count as that count)"/>
  <arg name="rviz" default="false" doc="true: the robot in rviz with its diagnosis markers and repaired ghost (launch/view.launch)"/>
  <arg name="mode" default="$(eval 'realtime' if rviz else 'lockstep')" doc="sim_node mode: lockstep (as fast as the policy answers) or realtime (at the robot's control rate; the default with rviz)"/>
  <arg name="output" default="" doc="JSON summary file written at the end (empty: none)"/>
  <arg name="label" default="$(eval 'repair on' if repair else 'repair off')" doc="label of the monitor's lines"/>
  <include file="$(dirname)/serve.launch">
    <arg name="model" value="$(arg model)"/>
    <arg name="robot" value="$(arg robot)"/>
    <arg name="seed" value="$(arg seed)"/>
    <arg name="mode" value="$(arg mode)"/>
    <arg name="rviz" value="$(arg rviz)"/>
    <arg name="max_repaired" value="$(arg max_repaired)"/>
    <arg name="repair" value="$(arg repair)"/>
    <arg name="fault" value="$(arg fault)"/>
    <arg name="fault_channels" value="$(arg fault_channels)"/>
    <arg name="fault_magnitude" value="$(arg fault_magnitude)"/>
    <arg name="fault_rate" value="$(arg fault_rate)"/>
    <arg name="fault_seed" value="$(arg fault_seed)"/>
    <arg name="fault_start" value="$(arg fault_start)"/>
    <arg name="fault_duration" value="$(arg fault_duration)"/>
    <arg name="stuck_after" value="$(arg stuck_after)"/>
    <arg name="latch_offsets" value="$(arg latch_offsets)"/>
  </include>
  <node pkg="rcfd_ros" type="episode_monitor" name="monitor" output="screen" required="true">
    <param name="episodes" value="$(arg episodes)"/>
    <param name="output" value="$(arg output)"/>
    <param name="label" value="$(arg label)"/>
    <!-- the clean states before the injector: the monitor scores what the policy acted on against them -->
    <param name="truth_topic" value="$(eval 'joint_states_raw' if fault != 'none' else 'joint_states')"/>
    <param name="robot" value="$(arg robot)"/>
  </node>
</launch>
