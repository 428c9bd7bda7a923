// rcfd_ros: the main() of a plain node.
#pragma once

#include <ros/ros.h>

#include <exception>

namespace rcfd_ros {

/// ros::init as `name`, then run() (which builds the node and spins); an exception from it is
/// fatal: logged as "<name>: <what>", exit status 1.
template <typename Run>
int node_main(int argc, char** argv, const char* name, Run&& run) {
  ros::init(argc, argv, name);
  try {
    run();
  } catch (const std::exception& e) {
    ROS_FATAL("%s: %s", name, e.what());
    return 1;
  }
  return 0;
}

}  // namespace rcfd_ros
