// transition_recorder: raw topics -> a transition bag (see rcfd_ros/transition_recorder.h).
#include "rcfd_ros/node_main.h"
#include "rcfd_ros/transition_recorder.h"

int main(int argc, char** argv) {
  return rcfd_ros::node_main(argc, argv, "transition_recorder", [] {
    rcfd_ros::TransitionRecorder node(ros::NodeHandle(), ros::NodeHandle("~"));
    ros::spin();
    const ros::WallTime t0 = ros::WallTime::now();
    const std::string saved = node.save(true);
    ROS_INFO("transition_recorder: %s, in %.3f s", saved.c_str(), (ros::WallTime::now() - t0).toSec());
  });
}
