// rcfd_ros: episode_monitor, the scoreboard of a serving run.
//
// Subscribes rcfd/episode (returns), rcfd/diagnosis (what policy_node flagged) and rcfd/faults
// (what fault_injector_node did), matched by the stamp of the JointState both describe. Prints one
// line per episode; after ~episodes episodes (0: never) writes ~output (JSON, atomically) and shuts
// down, so a launch file with `required="true"` on it ends there. Detection is scored per
// observation channel (a channel a fault hit vs a channel the diagnosis flagged) and per message
// (any channel hit vs any flagged), like `rcfd eval --obs-noise`. With ~truth_topic (the clean
// JointStates before the injector, e.g. joint_states_raw) it also scores what the policy acted on:
// the RMS error against the truth of the values received and of the values used (repaired), over
// the channels a fault hit and over all channels, in observation units (~robot gives the
// velocity clip).
#pragma once

#include <rcfd_msgs/Diagnosis.h>
#include <rcfd_msgs/EpisodeStats.h>
#include <rcfd_msgs/Fault.h>
#include <ros/ros.h>
#include <sensor_msgs/JointState.h>

#include <cmath>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace rcfd_ros {

struct Confusion {
  uint64_t tp = 0, fp = 0, fn = 0, tn = 0;
  double precision() const { return tp + fp ? double(tp) / double(tp + fp) : 0.0; }
  double recall() const { return tp + fn ? double(tp) / double(tp + fn) : 0.0; }
  double f1() const {
    const double p = precision(), r = recall();
    return p + r > 0 ? 2 * p * r / (p + r) : 0.0;
  }
};

/// Sums of squared errors against the truth (raw units) and their counts.
struct ErrorSums {
  double received = 0, used = 0;
  uint64_t n = 0;
  double rms_received() const { return n ? std::sqrt(received / double(n)) : 0.0; }
  double rms_used() const { return n ? std::sqrt(used / double(n)) : 0.0; }
};

struct MonitorScores {
  std::vector<rcfd_msgs::EpisodeStats> episodes;
  Confusion channel, message;
  uint64_t scored_states = 0, fallbacks = 0, repaired = 0;
  ErrorSums faulted, all;  // with truth: the channels a fault hit; every channel of every state
};

/// Scores diagnoses against faults (both keyed by JointState stamp; the first message per stamp);
/// with `until`, only the diagnoses stamped at or before it (zero: every one).
MonitorScores score(const std::vector<rcfd_msgs::EpisodeStats>& episodes,
                    const std::map<ros::Time, rcfd_msgs::Diagnosis>& diagnoses,
                    const std::map<ros::Time, rcfd_msgs::Fault>& faults,
                    const std::map<ros::Time, sensor_msgs::JointState>& truth = {}, double velocity_clip = 0,
                    ros::Time until = ros::Time());

class EpisodeMonitor {
 public:
  EpisodeMonitor(ros::NodeHandle nh, ros::NodeHandle pnh);
  /// the scores so far, and the JSON written to ~output
  std::string summary_json();

 private:
  nlohmann::json summary();
  void on_episode(const rcfd_msgs::EpisodeStats::ConstPtr& m);
  void finish();

  ros::NodeHandle nh_, pnh_;
  int episodes_ = 0;
  std::string output_, label_;
  ros::Subscriber ep_sub_, dg_sub_, ft_sub_, truth_sub_;
  std::mutex mu_;
  std::vector<rcfd_msgs::EpisodeStats> eps_;
  std::map<ros::Time, rcfd_msgs::Diagnosis> diag_;
  std::map<ros::Time, rcfd_msgs::Fault> faults_;
  std::map<ros::Time, sensor_msgs::JointState> truth_;
  std::string truth_topic_, robot_;
  double velocity_clip_ = 0;  // the robot's, for the truth in observation units
  bool done_ = false;
  // after the last episode: the stamp of its end (later states belong to no scored episode), and
  // the wait that lets the records of its last states, on other topics, arrive before the summary
  ros::Time end_stamp_;
  ros::WallTimer settle_;
};

}  // namespace rcfd_ros
