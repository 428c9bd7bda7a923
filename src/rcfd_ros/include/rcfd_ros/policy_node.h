// rcfd_ros: policy_node, a model bundle serving actions from JointState messages.
//
// Subscribes joint_states (sensor_msgs/JointState, mapped by joint name, never by index); for each
// message: validates it (every needed joint present, sizes, NaN/Inf, stale or out-of-order stamps),
// builds the observation the model was trained on (JointStateMap), acts and sends the command
// rcfd::serve_command gives (the action clipped to [-1, 1], or the safe command) on rcfd/command
// (std_msgs/Float64MultiArray) and rcfd/diagnosis. A watchdog, armed by the first valid JointState, publishes the safe
// command (zeros) with an ERROR diagnostic when no valid JointState arrived for ~input_timeout; an invalid one gets the
// safe command at once. Never publishes NaN. With an RCFD bundle each message goes through the RCFD runtime:
// per-channel anomaly scores and flags, repair of flagged and missing channels (NaN, or stuck: the same value over
// ~stuck_after messages while the robot moves; with ~latch_offsets also persistent offsets, see
// RcfdRuntime::set_latch_offsets), the causal features; more than ~max_repaired flagged channels at once gives the safe
// command. Baseline bundles pass every channel through and report it as healthy. An rcfd/episode message
// (rcfd_msgs/EpisodeStats, stamped like the episode's last state) resets the runtime's window at the first JointState
// stamped after it, so the diagnoser never compares states across a reset. A JointState with the
// stamp of the last one answered (sim_node's republish of a state whose answer was lost) gets the
// same command again. A state stamped before the last one while the clock itself went back (a
// restarted sim_node's /clock, a log played again) starts a new time base and a new window
// instead of being dropped as out of order, so serving resumes after a restart of the simulator.
// Live parameters (dynamic_reconfigure, cfg/Policy.cfg): ~repair, ~max_repaired, ~stuck_after,
// ~latch_offsets, ~input_timeout take effect at the next JointState; a value the node cannot use
// (repair settings for a bundle that does not repair, more repaired channels than the model has)
// is refused with a reason, logged and shown in /diagnostics with the values in force.
#pragma once

#include <diagnostic_updater/diagnostic_updater.h>
#include <dynamic_reconfigure/server.h>
#include <rcfd_core/rcfd/runtime.h>
#include <rcfd_core/serving/policy.h>
#include <rcfd_msgs/Diagnosis.h>
#include <rcfd_msgs/EpisodeStats.h>
#include <rcfd_msgs/StepReward.h>
#include <rcfd_ros/PolicyConfig.h>
#include <ros/ros.h>
#include <sensor_msgs/JointState.h>
#include <std_msgs/Float64MultiArray.h>

#include <chrono>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "rcfd_ros/joint_state_map.h"
#include "rcfd_ros/outbox.h"

namespace rcfd_ros {

struct PolicyParams {
  std::string model;                     // model bundle (.rcfd), required
  double input_timeout = 0.5;            // s without a valid JointState before the safe command
  double max_stamp_age = 1.0;            // s: older messages are stale and dropped
  int max_repaired = 3;                  // RCFD: more channels flagged at once -> the safe command
  bool repair = true;                    // RCFD: false = diagnose only, act on the received values
  int stuck_after = 3;                   // RCFD: a value repeated bit for bit over this many messages is stuck (0: off)
  bool latch_offsets = false;            // RCFD: latch persistent offsets (biased sensors), see RcfdRuntime
  bool last_action_from_effort = false;  // RCFD: the diagnoser's last action from JointState effort / gear
  int queue_size = 1000;                 // joint_states subscription, rcfd/command and rcfd/diagnosis publishers
  static PolicyParams load(ros::NodeHandle& pnh);
};

class PolicyNode {
 public:
  /// input_queue: where the joint_states and rcfd/episode callbacks run (nullptr: nh's queue). The
  /// plain node and the nodelet pass an InlineCallbackQueue (callbacks in the delivering thread, in
  /// arrival order across both topics: roscpp's network thread, or in a nodelet manager the thread
  /// that published the state).
  PolicyNode(ros::NodeHandle nh, ros::NodeHandle pnh, ros::CallbackQueueInterface* input_queue = nullptr);

 private:
  void on_joint_state(const sensor_msgs::JointState::ConstPtr& msg);
  /// on_joint_state's work, mu_ held; its publications wait in out_
  void handle_joint_state(const sensor_msgs::JointState::ConstPtr& msg);
  void on_episode(const rcfd_msgs::EpisodeStats::ConstPtr& msg);
  /// DT, RDT: the reward of the step that ended in the state with the same stamp
  void on_reward(const rcfd_msgs::StepReward::ConstPtr& msg);
  /// acts on a valid state, first counting the return-to-go down by the reward of the step that
  /// produced it (a return-conditioned policy); without that reward yet, holds the state for it
  void serve_state(const sensor_msgs::JointState::ConstPtr& msg, std::chrono::steady_clock::time_point t0);
  /// the held state served without its reward (a newer state came, or the reward is late)
  void flush_pending();
  /// tells the policy the reward stamped `stamp` (zero: the latest one) if it was received
  bool take_reward(const ros::Time& stamp);
  void reset_policy();
  /// answers_state: the safe command is this accepted state's answer (not a rejection or timeout)
  void publish_safe(const std::string& why, bool answers_state = false);
  void publish_command(const std_msgs::Float64MultiArray& cmd);
  /// an invalid, out-of-order or stale message: ERROR diagnostics until the next valid one
  void flag_bad_input(const std::string& kind, const std::string& why);
  void publish_diagnosis(const sensor_msgs::JointState& msg, double us, bool fallback);
  void on_watchdog(const ros::WallTimerEvent&);
  void on_reconfigure(PolicyConfig& c, uint32_t level);
  /// on_reconfigure's work, mu_ held
  void reconfigure(PolicyConfig& c);
  void diagnose(diagnostic_updater::DiagnosticStatusWrapper& stat);
  /// acts on obs_ through rcfd::serve_command and publishes its command (or the safe one)
  void act_on(const sensor_msgs::JointState& msg, std::chrono::steady_clock::time_point t0);

  ros::NodeHandle nh_, pnh_;
  PolicyParams p_;
  std::unique_ptr<rcfd::LoadedPolicy> policy_;
  std::optional<JointStateMap> map_;       // the model's observation and action layouts
  bool rcfd_ = false;                      // an RCFD bundle: diagnosis and repair
  std::vector<uint64_t> channel_repairs_;  // per observation channel
  ros::Subscriber js_sub_, ep_sub_, rew_sub_;
  // DT, RDT: the rewards received and not yet paired with a state, the state waiting for its own
  bool needs_reward_ = false, acted_since_reset_ = false;
  std::deque<std::pair<ros::Time, double>> rewards_;
  sensor_msgs::JointState::ConstPtr pending_;
  std::chrono::steady_clock::time_point pending_t0_;
  ros::WallTime pending_since_;
  uint64_t rewards_counted_ = 0, rewards_missing_ = 0;
  ros::Publisher cmd_pub_, diag_pub_;
  ros::WallTimer watchdog_;
  diagnostic_updater::Updater diag_;
  std::mutex mu_;
  // every publication goes through out_ and leaves with mu_ released (outbox.h); a forced
  // /diagnostics update (bad input) is made by the watchdog's next tick, outside every delivery
  Outbox out_;
  bool force_diag_ = false;
  rcfd::VecF obs_, act_;
  ros::Time last_stamp_, episode_end_;
  bool reset_pending_ = false;
  uint64_t episode_resets_ = 0, repeats_ = 0, clock_resets_ = 0;
  ros::Time clock_high_;  // the latest ROS time seen at a JointState (the clock going back below it: a restart)
  std_msgs::Float64MultiArray last_cmd_;  // answer to the state with stamp last_stamp_
  bool have_last_cmd_ = false;
  bool bad_input_ = false;
  double last_age_ = 0;
  ros::WallTime last_forced_diag_;
  std::string last_forced_problem_;
  ros::WallTime last_valid_, started_;
  bool timed_out_ = false;
  uint64_t received_ = 0, rejected_ = 0, stale_ = 0, safe_ = 0, acted_ = 0, fallbacks_ = 0;
  double last_compute_us_ = 0, max_compute_us_ = 0;
  std::string last_problem_;
  std::string last_reconfiguration_ = "none";
  // last: destroyed first, so no reconfiguration runs while the members it changes go
  std::unique_ptr<dynamic_reconfigure::Server<PolicyConfig>> reconfigure_;
};

}  // namespace rcfd_ros
