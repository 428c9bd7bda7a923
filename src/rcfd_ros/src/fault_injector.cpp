// rcfd_ros: fault_injector_node (see rcfd_ros/fault_injector.h).
#include "rcfd_ros/fault_injector.h"

#include <rcfd_core/serving/policy.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace rcfd_ros {

namespace {
const std::vector<std::string> kKinds = {"none", "random", "noise", "bias", "stuck", "dropout", "spike", "delay"};
}

FaultParams FaultParams::load(ros::NodeHandle& pnh) {
  FaultParams p;
  pnh.param("kind", p.kind, p.kind);
  pnh.param("channels", p.channels, p.channels);
  pnh.param("magnitude", p.magnitude, p.magnitude);
  pnh.param("rate", p.rate, p.rate);
  pnh.param("start", p.start, p.start);
  pnh.param("duration", p.duration, p.duration);
  pnh.param("period", p.period, p.period);
  pnh.param("schedule", p.schedule, p.schedule);
  pnh.param("seed", p.seed, p.seed);
  pnh.param("model", p.model, p.model);
  if (std::find(kKinds.begin(), kKinds.end(), p.kind) == kKinds.end())
    throw std::invalid_argument("~kind '" + p.kind +
                                "': expected none, random, noise, bias, stuck, dropout, spike or delay");
  if (p.channels.empty()) throw std::invalid_argument("~channels is empty: name observation channels or use [all]");
  if (!(p.magnitude >= 0)) throw std::invalid_argument("~magnitude must be >= 0");
  if (!(p.rate >= 0 && p.rate <= 1)) throw std::invalid_argument("~rate must be in [0, 1]");
  if (!(p.start >= 0 && p.duration >= 0 && p.period >= 0))
    throw std::invalid_argument("~start, ~duration, ~period must be >= 0");
  if (p.schedule != "time" && p.schedule != "messages")
    throw std::invalid_argument("~schedule '" + p.schedule + "': expected time or messages");
  if (p.period > 0 && p.duration > p.period) throw std::invalid_argument("~duration must not exceed ~period");
  if (p.kind == "delay" && (p.magnitude < 1 || std::floor(p.magnitude) != p.magnitude))
    throw std::invalid_argument("~magnitude of a delay is a whole number of messages >= 1");
  return p;
}

FaultInjector::FaultInjector(const FaultParams& p) : p_(p), rng_(static_cast<uint64_t>(p.seed)) {
  if (!p.model.empty()) {
    const rcfd::Bundle b = rcfd::Bundle::load(p.model);
    const rcfd::PolicyMeta m = rcfd::read_policy_meta(b, p.model, {});
    std_names_ = m.obs_names;
    std_values_.assign(m.obs_std.data(), m.obs_std.data() + m.obs_std.size());
  }
}

void FaultInjector::resolve(const sensor_msgs::JointState& js) {
  std::vector<std::string> names = p_.channels;
  if (names.size() == 1 && names[0] == "all") {
    names.clear();
    for (const auto& j : js.name) {
      names.push_back(j + "/position");
      names.push_back(j + "/velocity");
    }
  }
  for (const auto& n : names) {
    Target t{{}, n, 1.0};
    if (!JointChannel::parse(n, t.channel))
      throw std::invalid_argument("~channels: '" + n + "' is not <joint>/position or <joint>/velocity");
    const auto it = std::find(std_names_.begin(), std_names_.end(), n);
    if (it != std_names_.end()) t.std = std_values_[static_cast<size_t>(it - std_names_.begin())];
    targets_.push_back(t);
  }
  held_.assign(targets_.size(), 0.0);
  resolved_ = true;
}

bool FaultInjector::active(double t) const {
  if (p_.kind == "none" || t < p_.start) return false;
  const double s = t - p_.start;
  if (p_.period > 0) return std::fmod(s, p_.period) < p_.duration;
  return p_.duration == 0 || s < p_.duration;
}

rcfd_msgs::Fault FaultInjector::apply(sensor_msgs::JointState& js) {
  if (!resolved_) resolve(js);
  const double t = js.header.stamp.toSec();
  if (!have_t0_) {
    t0_ = t;
    have_t0_ = true;
    last_stamp_ = js.header.stamp;
  } else if (js.header.stamp != last_stamp_) {  // a republished state (same stamp) is the same message
    ++messages_;
    last_stamp_ = js.header.stamp;
  }
  const sensor_msgs::JointState original = js;
  rcfd_msgs::Fault f;
  f.header = js.header;
  f.kind = "none";
  f.magnitude = 0;
  const bool on = active(p_.schedule == "messages" ? static_cast<double>(messages_) : t - t0_);
  const bool onset = on && !was_active_;
  was_active_ = on;
  // random and spike corrupt a message with probability rate (one draw per message, always made
  // so the stream of draws does not depend on the schedule)
  const bool hit = rng_.uniform() < p_.rate;
  bool corrupted = false;
  for (size_t k = 0; k < targets_.size(); ++k) {
    const auto& tg = targets_[k];
    const long found = tg.channel.index(js);
    const double noise_u = rng_.uniform(-1, 1), noise_n = rng_.normal(), sign = rng_.uniform() < 0.5 ? -1.0 : 1.0;
    if (found < 0) continue;
    auto& field = tg.channel.field(js);
    const auto j = static_cast<size_t>(found);
    if (j >= field.size()) continue;
    double& v = field[j];
    if (onset) held_[k] = v;
    if (!on) continue;
    const double m = p_.magnitude * tg.std;
    if (p_.kind == "random") {
      if (!hit) continue;
      v += m * noise_u;
    } else if (p_.kind == "noise") {
      v += m * noise_n;
    } else if (p_.kind == "bias") {
      v += m;
    } else if (p_.kind == "stuck") {
      v = held_[k];
    } else if (p_.kind == "dropout") {
      v = std::numeric_limits<double>::quiet_NaN();
    } else if (p_.kind == "spike") {
      if (!hit) continue;
      v += sign * m;
    } else if (p_.kind == "delay") {
      const auto lag = static_cast<size_t>(p_.magnitude);
      if (history_.size() < lag) continue;
      const auto& old = history_[history_.size() - lag];
      const auto& of = tg.channel.field(old);
      if (j < of.size()) v = of[j];
    }
    f.channels.push_back(tg.name);
    corrupted = true;
  }
  if (corrupted) {
    f.kind = p_.kind;
    f.magnitude = static_cast<float>(p_.magnitude);
  }
  if (p_.kind == "delay") {
    history_.push_back(original);
    while (history_.size() > static_cast<size_t>(p_.magnitude) + 1) history_.pop_front();
  }
  return f;
}

FaultInjectorNode::FaultInjectorNode(ros::NodeHandle nh, ros::NodeHandle pnh)
    : nh_(nh), pnh_(pnh), inj_([&] {
        auto p = FaultParams::load(pnh);
        return p;
      }()) {
  // queues as deep as sim_node's: a realtime catch-up burst passes through whole, and a monitor
  // that lags a lockstep chain for a moment loses no fault record
  js_pub_ = nh_.advertise<sensor_msgs::JointState>("joint_states", 1000);
  fault_pub_ = nh_.advertise<rcfd_msgs::Fault>("rcfd/faults", 1000);
  sub_ = nh_.subscribe("joint_states_in", 1000, &FaultInjectorNode::on_joint_state, this,
                       ros::TransportHints().tcpNoDelay());
  ROS_INFO("fault_injector_node: ready (joint_states_in -> joint_states, ground truth on rcfd/faults)");
}

void FaultInjectorNode::on_joint_state(const sensor_msgs::JointState::ConstPtr& msg) {
  sensor_msgs::JointState js = *msg;
  rcfd_msgs::Fault f;
  try {
    f = inj_.apply(js);
  } catch (const std::exception& e) {
    ROS_ERROR_THROTTLE(1.0, "fault_injector_node: %s; passing the message through", e.what());
    js = *msg;
  }
  fault_pub_.publish(f);
  js_pub_.publish(js);
}

}  // namespace rcfd_ros
