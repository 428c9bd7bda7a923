<launch>
  <!-- Training data from a robot's raw topics: transition_recorder turns joint_states +
       rcfd/reward (aligned by stamp) into a transition bag for `rcfd train`, written at shutdown
       and on `rosservice call /recorder/save`.
         roslaunch launch/record.launch raw_bag:=robot.bag output:=data.bag    (replay a raw log)
         roslaunch launch/record.launch model:=policy.rcfd output:=data.bag   (record the live sim) -->
  <arg name="output" doc="transition bag to write"/>
  <arg name="robot" default="hopper" doc="a built-in robot (hopper, walker2d, halfcheetah) or the absolute path of a robot spec file"/>
  <arg name="raw_bag" default="" doc="raw log to replay with rosbag play --clock (joint_states + rcfd/reward); empty: record the live sim"/>
  <arg name="rate" default="1.0" doc="rosbag play rate"/>
  <arg name="model" default="" doc="live: the policy bundle that drives the sim"/>
  <arg name="seed" default="0" doc="live: seed of the sim's episodes"/>
  <arg name="mode" default="lockstep" doc="live: sim_node mode, lockstep or realtime"/>
  <arg name="compression" default="lz4" doc="output compression: none, lz4, bz2"/>
  <arg name="rviz" default="false" doc="live: the robot in rviz (launch/view.launch)"/>
  <group if="$(eval raw_bag != '')">
    <param name="/use_sim_time" value="true"/>
    <!-- the recording ends when the replay does (required) -->
    <node pkg="rosbag" type="play" name="play" args="--clock -q -d 1 -r $(arg rate) $(arg raw_bag)" required="true"/>
  </group>
  <include if="$(eval raw_bag == '')" file="$(dirname)/serve.launch">
    <arg name="model" value="$(arg model)"/>
    <arg name="robot" value="$(arg robot)"/>
    <arg name="seed" value="$(arg seed)"/>
    <arg name="mode" value="$(arg mode)"/>
    <arg name="rviz" value="$(arg rviz)"/>
  </include>
  <node pkg="rcfd_ros" type="transition_recorder" name="recorder" output="screen" required="true">
    <param name="robot" value="$(arg robot)"/>
    <param name="output" value="$(arg output)"/>
    <param name="compression" value="$(arg compression)"/>
  </node>
</launch>
