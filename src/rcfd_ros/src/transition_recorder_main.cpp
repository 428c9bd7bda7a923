// transition_recorder: raw topics -> a transition bag (see rcfd_ros/transition_recorder.h).
#include "rcfd_ros/transition_recorder.h"

int main(int argc, char** argv) {
  ros::init(argc, argv, "transition_recorder");
  try {
    rcfd_ros::TransitionRecorder node(ros::NodeHandle(), ros::NodeHandle("~"));
    ros::spin();
    ROS_INFO("transition_recorder: %s", node.save(true).c_str());
  } catch (const std::exception& e) {
    ROS_FATAL("transition_recorder: %s", e.what());
    return 1;
  }
  return 0;
}
