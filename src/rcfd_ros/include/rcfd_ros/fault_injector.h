// rcfd_ros: fault_injector_node, between sim_node and policy_node: corrupts joint_states live,
// seeded and reproducible, and publishes the ground truth on rcfd/faults.
//
// Subscribes `joint_states_in` (remap it to the sim's joint_states), publishes `joint_states`
// and rcfd_msgs/Fault on `rcfd/faults` for every message (empty channels and kind "none" while no
// fault is active), and its state on /diagnostics. Parameters (private; invalid values at start
// are fatal; ~kind, ~channels, ~magnitude and ~rate can also be changed live through
// dynamic_reconfigure, cfg/FaultInjector.cfg, from the next message on, and an invalid change is
// refused with a reason):
//   ~kind        none | random | noise | bias | stuck | dropout | spike | delay
//   ~channels    observation channels ("<joint>/position", "<joint>/velocity"), or ["all"]; a
//                list or one comma-separated string
//   ~magnitude   random: epsilon of U[-eps, eps] (the paper's random corruption); noise: Gaussian
//                std; bias: offset; spike: size; all in units of the channel's std (from ~model's
//                normalisation, else 1); delay: messages of delay (an integer)
//   ~rate        random and spike: probability that an active message is corrupted [1]
//   ~start, ~duration, ~period   schedule in seconds of message time since the first message:
//                active when t >= start and ((t - start) mod period) < duration (period 0: one
//                window; duration 0: forever) [0, 0, 0]
//   ~schedule    time: t in seconds of message time (stamps); messages: t counts the messages
//                since the first (a republish with the same stamp is not counted), so a schedule
//                hits the same states of a lockstep run whatever the machine's load [time]
//   ~seed        [0]
//   ~model       optional bundle whose obs_std scales the magnitude
// Faults act on the values as received: a random/noise/bias/spike fault adds to them, stuck holds
// the value at the fault's onset, dropout writes NaN, delay replays the value of `magnitude`
// messages before.
#pragma once

#include <diagnostic_updater/diagnostic_updater.h>
#include <dynamic_reconfigure/server.h>
#include <rcfd_core/autodiff/tensor.h>
#include <rcfd_msgs/Fault.h>
#include <rcfd_ros/FaultInjectorConfig.h>
#include <ros/ros.h>
#include <sensor_msgs/JointState.h>

#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "rcfd_ros/joint_state_map.h"

namespace rcfd_ros {

struct FaultParams {
  std::string kind = "none";
  std::vector<std::string> channels = {"all"};
  double magnitude = 1.0, rate = 1.0, start = 0.0, duration = 0.0, period = 0.0;
  std::string schedule = "time";
  int seed = 0;
  std::string model;
  static FaultParams load(ros::NodeHandle& pnh);
  /// "" or what is wrong with these values (the first problem found)
  std::string problem() const;
};

/// "a,b" -> {"a", "b"} (blanks around names dropped); and back
std::vector<std::string> split_channels(const std::string& s);
std::string join_channels(const std::vector<std::string>& v);

/// The fault logic, free of ROS transport (unit-testable): apply() corrupts one message in place
/// and returns the ground truth for it.
class FaultInjector {
 public:
  explicit FaultInjector(const FaultParams& p);
  rcfd_msgs::Fault apply(sensor_msgs::JointState& js);
  /// a live change of kind, channels, magnitude and rate (the schedule and the random stream go
  /// on): "" when applied from the next message on, else the reason it was refused (nothing
  /// changed). Channels must name joints of the messages seen so far.
  std::string reconfigure(const std::string& kind, const std::vector<std::string>& channels, double magnitude,
                          double rate);
  const FaultParams& params() const { return p_; }
  uint64_t corrupted_messages() const { return corrupted_messages_; }

 private:
  struct Target {
    JointChannel channel;
    std::string name;
    double std = 1.0;
  };
  bool active(double t) const;
  FaultParams p_;
  rcfd::Rng rng_;
  std::vector<Target> targets_;  // resolved on the first message when channels = all
  bool resolved_ = false;
  bool have_t0_ = false, was_active_ = false;
  double t0_ = 0;
  uint64_t messages_ = 0;  // messages since the first (distinct stamps)
  uint64_t corrupted_messages_ = 0;
  std::vector<std::string> joints_;  // the joint names of the message the targets were resolved on
  ros::Time last_stamp_;
  std::vector<double> held_;
  std::deque<sensor_msgs::JointState> history_;
  std::vector<std::string> std_names_;
  std::vector<float> std_values_;
  void resolve(const sensor_msgs::JointState& js);
};

class FaultInjectorNode {
 public:
  FaultInjectorNode(ros::NodeHandle nh, ros::NodeHandle pnh);

 private:
  void on_joint_state(const sensor_msgs::JointState::ConstPtr& msg);
  void on_reconfigure(FaultInjectorConfig& c, uint32_t level);
  void diagnose(diagnostic_updater::DiagnosticStatusWrapper& stat);
  ros::NodeHandle nh_, pnh_;
  std::mutex mu_;
  FaultInjector inj_;
  ros::Subscriber sub_;
  ros::Publisher js_pub_, fault_pub_;
  diagnostic_updater::Updater diag_;
  ros::WallTimer diag_timer_;
  uint64_t messages_ = 0, errors_ = 0;
  std::string last_reconfiguration_ = "none", last_error_;
  // last: destroyed first, so no reconfiguration runs while the members it changes go
  std::unique_ptr<dynamic_reconfigure::Server<FaultInjectorConfig>> reconfigure_;
};

}  // namespace rcfd_ros
