<library path="lib/librcfd_policy_nodelet">
  <class name="rcfd_ros/PolicyNodelet" type="rcfd_ros::PolicyNodelet" base_class_type="nodelet::Nodelet">
    <description>policy_node as a nodelet: serves a model bundle (baseline or RCFD) on joint_states -> rcfd/command.</description>
  </class>
</library>
