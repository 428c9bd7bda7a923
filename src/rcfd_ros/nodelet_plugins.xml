<library path="lib/librcfd_nodelets">
  <class name="rcfd_ros/PolicyNodelet" type="rcfd_ros::PolicyNodelet" base_class_type="nodelet::Nodelet">
    <description>policy_node as a nodelet: serves a model bundle (baseline or RCFD) on joint_states -> rcfd/command.</description>
  </class>
  <class name="rcfd_ros/SimNodelet" type="rcfd_ros::SimNodelet" base_class_type="nodelet::Nodelet">
    <description>sim_node as a nodelet: the MuJoCo robot on joint_states / rcfd/command, lockstep or realtime.</description>
  </class>
</library>
