// episode_monitor: returns and live detection scores of a serving run (see rcfd_ros/episode_monitor.h).
#include "rcfd_ros/episode_monitor.h"
#include "rcfd_ros/node_main.h"

int main(int argc, char** argv) {
  return rcfd_ros::node_main(argc, argv, "episode_monitor", [] {
    rcfd_ros::EpisodeMonitor node(ros::NodeHandle(), ros::NodeHandle("~"));
    ros::spin();
  });
}
