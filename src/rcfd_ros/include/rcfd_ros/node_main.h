// rcfd_ros: the main() of a plain node.
#pragma once

#include <ros/ros.h>
#include <signal.h>

#include <exception>

namespace rcfd_ros {

/// SIGTERM (from `kill`, systemd, docker, roslaunch's escalation) shuts the node down as roscpp's
/// own SIGINT handler does: spin() returns and the node saves what it holds (a recorder's bag)
inline void shutdown_on_sigterm() {
  struct sigaction sa = {};
  sa.sa_handler = [](int) { ros::requestShutdown(); };
  sigemptyset(&sa.sa_mask);
  sigaction(SIGTERM, &sa, nullptr);
}

/// ros::init as `name`, SIGTERM handled like SIGINT, then run() (which builds the node and
/// spins); an exception from it is fatal: logged as "<name>: <what>", exit status 1.
template <typename Run>
int node_main(int argc, char** argv, const char* name, Run&& run) {
  ros::init(argc, argv, name);
  shutdown_on_sigterm();
  try {
    run();
  } catch (const std::exception& e) {
    ROS_FATAL("%s: %s", name, e.what());
    return 1;
  }
  return 0;
}

}  // namespace rcfd_ros
