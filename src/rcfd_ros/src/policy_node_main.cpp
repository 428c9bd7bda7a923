// policy_node: serves a model bundle on joint_states -> rcfd/command (see rcfd_ros/policy_node.h).
#include "rcfd_ros/policy_node.h"

int main(int argc, char** argv) {
  ros::init(argc, argv, "policy_node");
  try {
    rcfd_ros::PolicyNode node(ros::NodeHandle(), ros::NodeHandle("~"));
    ros::spin();
  } catch (const std::exception& e) {
    ROS_FATAL("policy_node: %s", e.what());
    return 1;
  }
  return 0;
}
