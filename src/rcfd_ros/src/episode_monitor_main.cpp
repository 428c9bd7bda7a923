// episode_monitor: returns and live detection scores of a serving run (see rcfd_ros/episode_monitor.h).
#include "rcfd_ros/episode_monitor.h"

int main(int argc, char** argv) {
  ros::init(argc, argv, "episode_monitor");
  try {
    rcfd_ros::EpisodeMonitor node(ros::NodeHandle(), ros::NodeHandle("~"));
    ros::spin();
  } catch (const std::exception& e) {
    ROS_FATAL("episode_monitor: %s", e.what());
    return 1;
  }
  return 0;
}
