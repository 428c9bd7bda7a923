// rcfd_ros: transition_recorder, live or replayed raw topics -> a transition bag for `rcfd train`.
//
// Subscribes joint_states (sensor_msgs/JointState) and rcfd/reward (rcfd_msgs/StepReward) and
// assembles transitions by header stamp (TransitionAssembler: the applied action is the effort of
// s', republished states are dropped, steps that cannot be proved complete are skipped and
// counted). Writes ~output (a transition bag with its DatasetInfo, atomically: temporary file, then
// rename) when the ~save service (std_srvs/Trigger) is called and at shutdown. So
// `rosbag play --clock raw.bag` of a robot's log plus this node yields training data, as does
// recording a live sim. Parameters: ~robot (a built-in robot or a robot spec file), ~output (required),
// ~compression (none, lz4, bz2; default lz4). Diagnostics: states, republished states,
// transitions, skipped steps.
#pragma once

#include <diagnostic_updater/diagnostic_updater.h>
#include <ros/ros.h>
#include <std_srvs/Trigger.h>

#include <mutex>
#include <string>

#include "rcfd_ros/transition_assembler.h"

namespace rcfd_ros {

class TransitionRecorder {
 public:
  TransitionRecorder(ros::NodeHandle nh, ros::NodeHandle pnh);
  /// writes the bag (assembling what is still pending); returns the message for the log
  std::string save(bool final);

 private:
  void on_state(const sensor_msgs::JointState::ConstPtr& m);
  void on_reward(const rcfd_msgs::StepReward::ConstPtr& m);
  bool on_save(std_srvs::Trigger::Request& req, std_srvs::Trigger::Response& res);
  void diagnose(diagnostic_updater::DiagnosticStatusWrapper& stat);

  ros::NodeHandle nh_, pnh_;
  std::string robot_ = "hopper", output_, compression_ = "lz4";
  std::unique_ptr<TransitionAssembler> as_;
  ros::Subscriber js_sub_, rew_sub_;
  ros::ServiceServer save_srv_;
  ros::WallTimer diag_timer_;
  diagnostic_updater::Updater diag_;
  std::mutex mu_;
  uint64_t saved_ = 0;
};

}  // namespace rcfd_ros
