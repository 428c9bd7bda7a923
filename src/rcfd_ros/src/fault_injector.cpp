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

std::vector<std::string> split_channels(const std::string& s) {
  std::vector<std::string> out;
  size_t a = 0;
  while (a <= s.size()) {
    size_t b = s.find(',', a);
    if (b == std::string::npos) b = s.size();
    std::string name = s.substr(a, b - a);
    const auto first = name.find_first_not_of(" \t"), last = name.find_last_not_of(" \t");
    name = first == std::string::npos ? "" : name.substr(first, last - first + 1);
    if (!name.empty()) out.push_back(name);
    a = b + 1;
  }
  return out;
}

std::string join_channels(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& c : v) s += (s.empty() ? "" : ",") + c;
  return s;
}

FaultParams FaultParams::load(ros::NodeHandle& pnh) {
  FaultParams p;
  pnh.param("kind", p.kind, p.kind);
  std::string one;
  if (!pnh.getParam("channels", p.channels) && pnh.getParam("channels", one)) p.channels = split_channels(one);
  pnh.param("magnitude", p.magnitude, p.magnitude);
  pnh.param("rate", p.rate, p.rate);
  pnh.param("start", p.start, p.start);
  pnh.param("duration", p.duration, p.duration);
  pnh.param("period", p.period, p.period);
  pnh.param("schedule", p.schedule, p.schedule);
  pnh.param("seed", p.seed, p.seed);
  pnh.param("model", p.model, p.model);
  if (const std::string why = p.problem(); !why.empty()) throw std::invalid_argument(why);
  return p;
}

std::string FaultParams::problem() const {
  if (std::find(kKinds.begin(), kKinds.end(), kind) == kKinds.end())
    return "~kind '" + kind + "': expected none, random, noise, bias, stuck, dropout, spike or delay";
  if (channels.empty()) return "~channels is empty: name observation channels or use [all]";
  for (const auto& n : channels) {
    JointChannel ch;
    if (!(channels.size() == 1 && n == "all") && !JointChannel::parse(n, ch))
      return "~channels: '" + n + "' is not <joint>/position or <joint>/velocity";
  }
  if (!(magnitude >= 0)) return "~magnitude must be >= 0";
  if (!(rate >= 0 && rate <= 1)) return "~rate must be in [0, 1]";
  if (!(start >= 0 && duration >= 0 && period >= 0)) return "~start, ~duration, ~period must be >= 0";
  if (schedule != "time" && schedule != "messages") return "~schedule '" + schedule + "': expected time or messages";
  if (period > 0 && duration > period) return "~duration must not exceed ~period";
  if (kind == "delay" && (magnitude < 1 || std::floor(magnitude) != magnitude))
    return "~magnitude of a delay is a whole number of messages >= 1";
  return "";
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
  joints_ = js.name;  // what a live change of ~channels is checked against
  resolved_ = true;
}

bool FaultInjector::active(double t) const {
  if (p_.kind == "none" || t < p_.start) return false;
  const double s = t - p_.start;
  if (p_.period > 0) return std::fmod(s, p_.period) < p_.duration;
  return p_.duration == 0 || s < p_.duration;
}

std::string FaultInjector::reconfigure(const std::string& kind, const std::vector<std::string>& channels,
                                       double magnitude, double rate) {
  FaultParams q = p_;
  q.kind = kind;
  q.channels = channels;
  q.magnitude = magnitude;
  q.rate = rate;
  if (std::string why = q.problem(); !why.empty()) return why;
  if (!joints_.empty() && !(channels.size() == 1 && channels[0] == "all"))
    for (const auto& n : channels) {
      JointChannel ch;
      JointChannel::parse(n, ch);
      if (std::find(joints_.begin(), joints_.end(), ch.joint) == joints_.end()) {
        std::string known;
        for (const auto& j : joints_) known += (known.empty() ? "" : ", ") + j;
        return "~channels: no joint '" + ch.joint + "' in the joint_states received (" + known + ")";
      }
    }
  if (q.kind != p_.kind || q.channels != p_.channels) {
    // the new fault starts afresh: targets resolved again, a stuck value held from its onset
    targets_.clear();
    resolved_ = false;
    was_active_ = false;
  }
  if (q.kind != p_.kind) history_.clear();
  p_ = q;
  return "";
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
    ++corrupted_messages_;
  }
  if (p_.kind == "delay") {
    history_.push_back(original);
    while (history_.size() > static_cast<size_t>(p_.magnitude) + 1) history_.pop_front();
  }
  return f;
}

FaultInjectorNode::FaultInjectorNode(ros::NodeHandle nh, ros::NodeHandle pnh)
    : nh_(nh), pnh_(pnh), inj_(FaultParams::load(pnh)), diag_(nh, pnh, pnh.getNamespace()) {
  // queues as deep as sim_node's: a realtime catch-up burst passes through whole, and a monitor
  // that lags a lockstep chain for a moment loses no fault record
  js_pub_ = nh_.advertise<sensor_msgs::JointState>("joint_states", 1000);
  fault_pub_ = nh_.advertise<rcfd_msgs::Fault>("rcfd/faults", 1000);
  sub_ = nh_.subscribe("joint_states_in", 1000, &FaultInjectorNode::on_joint_state, this,
                       ros::TransportHints().tcpNoDelay());
  diag_.setHardwareID("fault_injector");
  diag_.add("faults", this, &FaultInjectorNode::diagnose);
  diag_timer_ = nh_.createWallTimer(ros::WallDuration(1.0), [this](const ros::WallTimerEvent&) {
    std::lock_guard<std::mutex> lock(mu_);
    diag_.update();
  });
  // live parameters: ~channels as one comma-separated string (dynamic_reconfigure has no lists);
  // the server starts from the values loaded and calls on_reconfigure once, which changes nothing
  pnh_.setParam("channels", join_channels(inj_.params().channels));
  reconfigure_ = std::make_unique<dynamic_reconfigure::Server<FaultInjectorConfig>>(pnh_);
  reconfigure_->setCallback([this](FaultInjectorConfig& c, uint32_t level) { on_reconfigure(c, level); });
  ROS_INFO("fault_injector_node: ready (joint_states_in -> joint_states, ground truth on rcfd/faults)");
}

void FaultInjectorNode::on_reconfigure(FaultInjectorConfig& c, uint32_t) {
  std::lock_guard<std::mutex> lock(mu_);
  const FaultParams before = inj_.params();
  const std::vector<std::string> channels = split_channels(c.channels);
  if (c.kind == before.kind && channels == before.channels && c.magnitude == before.magnitude && c.rate == before.rate)
    return;  // the first call (the values loaded) or nothing new
  const std::string why = inj_.reconfigure(c.kind, channels, c.magnitude, c.rate);
  if (!why.empty()) {  // the values in force stay
    c.kind = before.kind;
    c.channels = join_channels(before.channels);
    c.magnitude = before.magnitude;
    c.rate = before.rate;
    last_reconfiguration_ = "refused: " + why;
    ROS_WARN("fault_injector_node: reconfiguration refused: %s", why.c_str());
  } else {
    const FaultParams& p = inj_.params();
    c.channels = join_channels(p.channels);  // as it is kept: "a, b" answers "a,b"
    last_reconfiguration_ = "applied: kind " + p.kind + ", channels " + join_channels(p.channels) + ", magnitude " +
                            std::to_string(p.magnitude) + ", rate " + std::to_string(p.rate);
    ROS_INFO("fault_injector_node: reconfigured: %s", last_reconfiguration_.c_str() + 9);
  }
  diag_.force_update();
}

void FaultInjectorNode::diagnose(diagnostic_updater::DiagnosticStatusWrapper& stat) {
  const FaultParams& p = inj_.params();
  stat.summary(errors_ ? diagnostic_msgs::DiagnosticStatus::WARN : diagnostic_msgs::DiagnosticStatus::OK,
               p.kind == "none" ? "passing messages through" : "injecting " + p.kind);
  stat.add("kind", p.kind);
  stat.add("channels", join_channels(p.channels));
  stat.add("magnitude", p.magnitude);
  stat.add("rate", p.rate);
  stat.add("messages", messages_);
  stat.add("corrupted messages", inj_.corrupted_messages());
  stat.add("errors (messages passed through)", errors_);
  stat.add("last error", last_error_);
  stat.add("last reconfiguration", last_reconfiguration_);
}

void FaultInjectorNode::on_joint_state(const sensor_msgs::JointState::ConstPtr& msg) {
  std::lock_guard<std::mutex> lock(mu_);
  ++messages_;
  sensor_msgs::JointState js = *msg;
  rcfd_msgs::Fault f;
  try {
    f = inj_.apply(js);
  } catch (const std::exception& e) {
    ++errors_;
    last_error_ = e.what();
    ROS_ERROR_THROTTLE(1.0, "fault_injector_node: %s; passing the message through", e.what());
    js = *msg;
  }
  fault_pub_.publish(f);
  js_pub_.publish(js);
}

}  // namespace rcfd_ros
