// fault_injector_node: corrupts joint_states live (see rcfd_ros/fault_injector.h).
#include "rcfd_ros/fault_injector.h"

int main(int argc, char** argv) {
  ros::init(argc, argv, "fault_injector_node");
  try {
    rcfd_ros::FaultInjectorNode node(ros::NodeHandle(), ros::NodeHandle("~"));
    ros::spin();
  } catch (const std::exception& e) {
    ROS_FATAL("fault_injector_node: %s", e.what());
    return 1;
  }
  return 0;
}
