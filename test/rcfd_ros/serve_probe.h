// Shared fixture of the serving rostests: records rcfd/transitions, rcfd/command and
// rcfd/diagnosis, publishes joint_states, waits for a condition, pauses the simulator.
#pragma once

#include <rcfd_msgs/Diagnosis.h>
#include <rcfd_msgs/Transition.h>
#include <ros/ros.h>
#include <sensor_msgs/JointState.h>
#include <std_msgs/Float64MultiArray.h>
#include <std_srvs/SetBool.h>

#include <cmath>
#include <functional>
#include <mutex>
#include <vector>

namespace rcfd_test {

/// Runs done() under the lock every 5 ms until it is true (returns true) or `seconds` pass.
inline bool wait_for(std::mutex& mu, const std::function<bool()>& done, double seconds) {
  const ros::WallTime end = ros::WallTime::now() + ros::WallDuration(seconds);
  while (ros::WallTime::now() < end) {
    {
      std::lock_guard<std::mutex> l(mu);
      if (done()) return true;
    }
    ros::WallDuration(0.005).sleep();
  }
  return false;
}

struct ServeProbe {
  std::mutex mu;
  std::vector<rcfd_msgs::Transition> transitions;
  std::vector<std_msgs::Float64MultiArray> commands;
  std::vector<rcfd_msgs::Diagnosis> diagnoses;
  ros::NodeHandle nh;
  ros::Subscriber tr, cmd, dg;
  ros::Publisher js;
  ServeProbe() {
    tr = nh.subscribe<rcfd_msgs::Transition>("rcfd/transitions", 5000, [this](const auto& m) { std::lock_guard<std::mutex> l(mu); transitions.push_back(*m); });
    cmd = nh.subscribe<std_msgs::Float64MultiArray>("rcfd/command", 5000, [this](const auto& m) { std::lock_guard<std::mutex> l(mu); commands.push_back(*m); });
    dg = nh.subscribe<rcfd_msgs::Diagnosis>("rcfd/diagnosis", 5000, [this](const auto& m) { std::lock_guard<std::mutex> l(mu); diagnoses.push_back(*m); });
    js = nh.advertise<sensor_msgs::JointState>("joint_states", 10);
  }
  bool wait(const std::function<bool()>& done, double seconds = 20.0) { return wait_for(mu, done, seconds); }
};

/// A Hopper JointState, stamped half a second ahead, whose rooty velocity is NaN.
inline sensor_msgs::JointState hopper_state_with_nan_velocity() {
  sensor_msgs::JointState js;
  js.header.stamp = ros::Time::now() + ros::Duration(0.5);
  js.name = {"rootx", "rootz", "rooty", "thigh_joint", "leg_joint", "foot_joint"};
  js.position = {0, 1.25, 0, 0, 0, 0};
  js.velocity = {0, 0, std::nan(""), 0, 0, 0};
  js.effort = {0, 0, 0, 0, 0, 0};
  return js;
}

inline bool pause_sim(bool on) {
  std_srvs::SetBool s;
  s.request.data = on;
  return ros::service::call("/sim/pause", s) && s.response.success;
}

}  // namespace rcfd_test
