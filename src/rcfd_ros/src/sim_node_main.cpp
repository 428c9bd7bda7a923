// sim_node: MuJoCo robot on ROS topics (see rcfd_ros/sim_node.h).
#include "rcfd_ros/sim_node.h"

int main(int argc, char** argv) {
  ros::init(argc, argv, "sim_node");
  try {
    rcfd_ros::SimNode node(ros::NodeHandle(), ros::NodeHandle("~"));
    node.start();
    ros::spin();
  } catch (const std::exception& e) {
    ROS_FATAL("sim_node: %s", e.what());
    return 1;
  }
  return 0;
}
