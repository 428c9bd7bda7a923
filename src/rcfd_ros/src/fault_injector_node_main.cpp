// fault_injector_node: corrupts joint_states live (see rcfd_ros/fault_injector.h).
#include "rcfd_ros/fault_injector.h"
#include "rcfd_ros/node_main.h"

int main(int argc, char** argv) {
  return rcfd_ros::node_main(argc, argv, "fault_injector_node", [] {
    rcfd_ros::FaultInjectorNode node(ros::NodeHandle(), ros::NodeHandle("~"));
    ros::spin();
  });
}
