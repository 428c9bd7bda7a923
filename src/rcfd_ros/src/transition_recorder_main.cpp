// transition_recorder: raw topics -> a transition bag (see rcfd_ros/transition_recorder.h).
#include "rcfd_ros/node_main.h"
#include "rcfd_ros/transition_recorder.h"

int main(int argc, char** argv) {
  return rcfd_ros::node_main(argc, argv, "transition_recorder", [] {
    rcfd_ros::TransitionRecorder node(ros::NodeHandle(), ros::NodeHandle("~"));
    ros::spin();
    ROS_INFO("transition_recorder: %s", node.save(true).c_str());
  });
}
