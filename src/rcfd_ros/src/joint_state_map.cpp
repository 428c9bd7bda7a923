// rcfd_ros: JointState <-> observation and action vectors (see rcfd_ros/joint_state_map.h).
#include "rcfd_ros/joint_state_map.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace rcfd_ros {

long joint_index(const sensor_msgs::JointState& js, const std::string& joint) {
  const auto it = std::find(js.name.begin(), js.name.end(), joint);
  return it == js.name.end() ? -1 : static_cast<long>(it - js.name.begin());
}

bool JointChannel::parse(const std::string& name, JointChannel& out) {
  const auto slash = name.rfind('/');
  if (slash == std::string::npos) return false;
  const std::string field = name.substr(slash + 1);
  if (field != "position" && field != "velocity") return false;
  out.joint = name.substr(0, slash);
  out.position = field == "position";
  return true;
}

double JointChannel::observed(double raw, double velocity_clip) const {
  return !position && velocity_clip > 0 ? std::clamp(raw, -velocity_clip, velocity_clip) : raw;
}

bool JointChannel::read(const sensor_msgs::JointState& js, double velocity_clip, double& v) const {
  const long j = index(js);
  const auto& values = field(js);
  if (j < 0 || static_cast<size_t>(j) >= values.size()) return false;
  v = observed(values[static_cast<size_t>(j)], velocity_clip);
  return true;
}

JointStateMap::JointStateMap(const std::vector<std::string>& obs_names, const std::vector<std::string>& act_names,
                             std::vector<double> gear, double velocity_clip, std::string topic)
    : actuated_(act_names), gear_(std::move(gear)), velocity_clip_(velocity_clip), topic_(std::move(topic)) {
  if (!(velocity_clip >= 0)) throw std::invalid_argument("velocity_clip must be >= 0 (0: no clip)");
  for (const auto& n : obs_names) {
    JointChannel c;
    if (!JointChannel::parse(n, c))
      throw std::invalid_argument("model channel '" + n + "' is not <joint>/position|velocity");
    channels_.push_back(c);
  }
  if (gear_.size() != actuated_.size())
    throw std::invalid_argument(std::to_string(actuated_.size()) + " actuated joints but " +
                                std::to_string(gear_.size()) + " gears");
}

JointStateMap::JointStateMap(const rcfd::MujocoEnv& env, std::string topic)
    : JointStateMap(env.obs_names(), env.act_names(), env.gears(), env.velocity_clip(), std::move(topic)) {}

std::string JointStateMap::check_sizes(const sensor_msgs::JointState& js) const {
  if (js.position.size() == js.name.size() && js.velocity.size() == js.name.size()) return "";
  return "position/velocity have " + std::to_string(js.position.size()) + "/" + std::to_string(js.velocity.size()) +
         " values for " + std::to_string(js.name.size()) + " names";
}

std::string JointStateMap::observation(const sensor_msgs::JointState& js, Eigen::Ref<rcfd::VecF> obs,
                                       bool allow_nonfinite) const {
  for (size_t c = 0; c < channels_.size(); ++c) {
    const JointChannel& ch = channels_[c];
    const long j = ch.index(js);
    if (j < 0) return "joint '" + ch.joint + "' missing" + (topic_.empty() ? "" : " from " + topic_);
    const auto& values = ch.field(js);
    if (values.size() != js.name.size())
      return std::string(ch.field_name()) + " has " + std::to_string(values.size()) + " values for " +
             std::to_string(js.name.size()) + " names";
    const double v = values[static_cast<size_t>(j)];
    if (!std::isfinite(v) && !allow_nonfinite) return "joint '" + ch.joint + "' " + ch.field_name() + " is not finite";
    obs(static_cast<Eigen::Index>(c)) = static_cast<float>(ch.observed(v, velocity_clip_));
  }
  return "";
}

double JointStateMap::applied(size_t a, double effort) const { return std::clamp(effort / gear_[a], -1.0, 1.0); }

std::string JointStateMap::action(const sensor_msgs::JointState& js, Eigen::Ref<rcfd::VecF> act) const {
  if (js.effort.size() != js.name.size())
    return "effort has " + std::to_string(js.effort.size()) + " values for " + std::to_string(js.name.size()) +
           " names (the applied action is read from the actuated joints' effort)";
  for (size_t a = 0; a < actuated_.size(); ++a) {
    const long j = joint_index(js, actuated_[a]);
    if (j < 0) return "actuated joint '" + actuated_[a] + "' missing";
    const double e = js.effort[static_cast<size_t>(j)];
    if (!std::isfinite(e)) return "joint '" + actuated_[a] + "' effort is not finite";
    act(static_cast<Eigen::Index>(a)) = static_cast<float>(applied(a, e));
  }
  return "";
}

bool JointStateMap::action_or_zero(const sensor_msgs::JointState& js, Eigen::Ref<rcfd::VecF> act) const {
  if (js.effort.size() != js.name.size()) return false;
  for (size_t a = 0; a < actuated_.size(); ++a) {
    const long j = joint_index(js, actuated_[a]);
    const double e = j < 0 ? 0.0 : js.effort[static_cast<size_t>(j)];
    act(static_cast<Eigen::Index>(a)) = std::isfinite(e) ? static_cast<float>(applied(a, e)) : 0.0f;
  }
  return true;
}

sensor_msgs::JointState JointStateMap::state(const rcfd::MujocoEnv& env,
                                             const Eigen::Ref<const rcfd::VecD>& action) const {
  sensor_msgs::JointState js;
  js.name = env.joint_names();
  const rcfd::VecD q = env.qpos(), v = env.qvel();
  js.position.assign(q.data(), q.data() + q.size());
  js.velocity.assign(v.data(), v.data() + v.size());
  js.effort.assign(js.name.size(), 0.0);
  for (size_t a = 0; a < actuated_.size(); ++a) {
    const long j = joint_index(js, actuated_[a]);
    if (j >= 0)
      js.effort[static_cast<size_t>(j)] = gear_[a] * std::clamp(action(static_cast<Eigen::Index>(a)), -1.0, 1.0);
  }
  return js;
}

}  // namespace rcfd_ros
