// rcfd_ros: the one mapping between sensor_msgs/JointState and observation and action vectors,
// used by every node (policy_node, sim_node, episode_monitor, fault_injector_node) and by the
// transition assembly of logs and recordings.
//
// An observation channel is "<joint>/position" or "<joint>/velocity": the joint is found in the
// message by name (never by index), its value at that index of the position or velocity array.
// Where the robot's observation clips joint velocities (its spec's velocity_clip; gym v2 hopper and
// walker2d: 10), a velocity is clipped to +-velocity_clip. The applied action of an actuated
// joint is its effort divided by the actuator's gear, clipped to [-1, 1] (sim_node publishes
// effort = gear * action).
#pragma once

#include <rcfd_core/env/env.h>
#include <sensor_msgs/JointState.h>

#include <string>
#include <vector>

namespace rcfd_ros {

/// index of `joint` in js.name (its first occurrence), -1 when it is not there
long joint_index(const sensor_msgs::JointState& js, const std::string& joint);

/// One observation channel: the position or the velocity of a joint.
struct JointChannel {
  std::string joint;
  bool position = true;  // false: velocity

  /// "<joint>/position" or "<joint>/velocity" into out; false for any other name
  static bool parse(const std::string& name, JointChannel& out);
  const char* field_name() const { return position ? "position" : "velocity"; }
  const std::vector<double>& field(const sensor_msgs::JointState& js) const {
    return position ? js.position : js.velocity;
  }
  std::vector<double>& field(sensor_msgs::JointState& js) const { return position ? js.position : js.velocity; }
  long index(const sensor_msgs::JointState& js) const { return joint_index(js, joint); }
  /// a received value in observation units (a velocity clipped to +-velocity_clip where it is > 0)
  double observed(double raw, double velocity_clip) const;
  /// the channel's value in js in observation units; false when the joint is missing or its field
  /// holds no value for it
  bool read(const sensor_msgs::JointState& js, double velocity_clip, double& v) const;
};

/// An observation layout (channel names) and an action layout (actuated joints and their gears).
class JointStateMap {
 public:
  /// obs_names: "<joint>/position" | "<joint>/velocity" (anything else throws
  /// std::invalid_argument); act_names and gear: the actuated joints in action order;
  /// velocity_clip > 0: the observation clips velocities to +-velocity_clip. `topic` names the message's topic in the
  /// report of a missing joint ("joint 'x' missing from <topic>"; empty: "joint 'x' missing").
  JointStateMap(const std::vector<std::string>& obs_names, const std::vector<std::string>& act_names,
                std::vector<double> gear, double velocity_clip, std::string topic = "");
  /// the layouts of an environment
  explicit JointStateMap(const rcfd::MujocoEnv& env, std::string topic = "");

  int obs_dim() const { return static_cast<int>(channels_.size()); }
  int act_dim() const { return static_cast<int>(actuated_.size()); }
  double velocity_clip() const { return velocity_clip_; }

  /// "" when position and velocity both hold one value per name, else what is wrong (for a
  /// consumer of the whole message; observation() checks only the arrays its channels read)
  std::string check_sizes(const sensor_msgs::JointState& js) const;
  /// Fills obs (observation order). Returns "" or what is wrong, for the first channel that cannot
  /// be read: its joint missing, its array not one value per name, its value not finite (unless
  /// allow_nonfinite: the value passes through, for a policy that repairs missing channels).
  std::string observation(const sensor_msgs::JointState& js, Eigen::Ref<rcfd::VecF> obs,
                          bool allow_nonfinite = false) const;
  /// Fills act (action order) with the applied action; returns "" or what is wrong (effort not one
  /// value per name, an actuated joint missing, an effort not finite).
  std::string action(const sensor_msgs::JointState& js, Eigen::Ref<rcfd::VecF> act) const;
  /// The same, lenient: an actuated joint the message lacks, or a non-finite effort, gives 0.
  /// False (act unchanged) when effort does not hold one value per name.
  bool action_or_zero(const sensor_msgs::JointState& js, Eigen::Ref<rcfd::VecF> act) const;
  /// The JointState of the simulator's current state (unstamped): every joint of the MJCF by name
  /// with its position and velocity, effort gear * action (clipped to [-1, 1]) on the actuated
  /// joints and 0 on the others.
  sensor_msgs::JointState state(const rcfd::MujocoEnv& env, const Eigen::Ref<const rcfd::VecD>& action) const;

 private:
  double applied(size_t a, double effort) const;

  std::vector<JointChannel> channels_;
  std::vector<std::string> actuated_;
  std::vector<double> gear_;
  double velocity_clip_ = 0;
  std::string topic_;
};

}  // namespace rcfd_ros
