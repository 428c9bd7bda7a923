// rcfd_ros: policy_node.
#include "rcfd_ros/policy_node.h"

#include <std_msgs/Float64MultiArray.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <utility>

namespace rcfd_ros {

PolicyParams PolicyParams::load(ros::NodeHandle& pnh) {
  PolicyParams p;
  if (!pnh.getParam("model", p.model) || p.model.empty())
    throw std::invalid_argument("~model is required: the model bundle (.rcfd) to serve");
  pnh.param("input_timeout", p.input_timeout, p.input_timeout);
  pnh.param("max_stamp_age", p.max_stamp_age, p.max_stamp_age);
  pnh.param("max_repaired", p.max_repaired, p.max_repaired);
  pnh.param("repair", p.repair, p.repair);
  pnh.param("stuck_after", p.stuck_after, p.stuck_after);
  pnh.param("latch_offsets", p.latch_offsets, p.latch_offsets);
  pnh.param("queue_size", p.queue_size, p.queue_size);
  pnh.param("last_action_from_effort", p.last_action_from_effort, p.last_action_from_effort);
  if (p.queue_size < 1) throw std::invalid_argument("~queue_size must be >= 1");
  if (!(p.input_timeout > 0)) throw std::invalid_argument("~input_timeout must be > 0");
  if (!(p.max_stamp_age > 0)) throw std::invalid_argument("~max_stamp_age must be > 0");
  if (p.max_repaired < 0) throw std::invalid_argument("~max_repaired must be >= 0");
  if (p.stuck_after < 0) throw std::invalid_argument("~stuck_after must be >= 0 (0: no stuck-channel check)");
  return p;
}

PolicyNode::PolicyNode(ros::NodeHandle nh, ros::NodeHandle pnh, ros::CallbackQueueInterface* input_queue)
    : nh_(nh), pnh_(pnh), diag_(nh, pnh, pnh.getNamespace()) {  // named after this node, also in a manager
  p_ = PolicyParams::load(pnh_);
  policy_ = std::make_unique<rcfd::LoadedPolicy>(p_.model);
  const auto& m = policy_->meta();
  // the robot's channel contract comes from the bundle: no model of the robot is needed here
  if (!m.has_robot_contract())
    throw std::invalid_argument("~model " + p_.model + ": the bundle has no robot contract (rcfd.robot.gear, " +
                                "rcfd.robot.velocity_clip) and robot '" + m.env +
                                "' is not built in: retrain it with this rcfd");
  map_.emplace(m.obs_names, m.act_names, m.gear, m.velocity_clip, "joint_states");
  rcfd_ = m.kind == "rcfd";
  if (rcfd_ && !p_.repair) policy_->set_repair(false);
  const int channels = static_cast<int>(m.obs_names.size());
  if (rcfd_ && p_.max_repaired > channels) {
    // more than every channel: flagged channels never give the safe command; held as the model's count,
    // the largest value the live parameter accepts
    ROS_INFO(
        "policy_node: ~max_repaired %d is above the model's %d observation channels: the safe command "
        "never comes from flagged channels (~max_repaired = %d)",
        p_.max_repaired, channels, channels);
    p_.max_repaired = channels;
    pnh_.setParam("max_repaired", channels);
  }
  if (rcfd_) {
    policy_->set_stuck_after(p_.stuck_after);
    policy_->set_latch_offsets(p_.latch_offsets);
  }
  channel_repairs_.assign(m.obs_names.size(), 0);
  obs_.resize(static_cast<Eigen::Index>(m.obs_names.size()));
  act_.resize(static_cast<Eigen::Index>(m.act_names.size()));
  cmd_pub_ = nh_.advertise<std_msgs::Float64MultiArray>("rcfd/command", static_cast<uint32_t>(p_.queue_size));
  diag_pub_ = nh_.advertise<rcfd_msgs::Diagnosis>("rcfd/diagnosis", static_cast<uint32_t>(p_.queue_size));
  // a deep input queue: a scheduling hiccup must not drop states (stale ones are refused by stamp age)
  ros::SubscribeOptions js = ros::SubscribeOptions::create<sensor_msgs::JointState>(
      "joint_states", static_cast<uint32_t>(p_.queue_size),
      [this](const sensor_msgs::JointState::ConstPtr& m) { on_joint_state(m); }, ros::VoidConstPtr(), input_queue);
  js.transport_hints = ros::TransportHints().tcpNoDelay();
  js_sub_ = nh_.subscribe(js);
  // the episode boundary in the same queue as the states: a reset is seen before the next state
  ros::SubscribeOptions ep = ros::SubscribeOptions::create<rcfd_msgs::EpisodeStats>(
      "rcfd/episode", 10, [this](const rcfd_msgs::EpisodeStats::ConstPtr& m) { on_episode(m); }, ros::VoidConstPtr(),
      input_queue);
  ep_sub_ = nh_.subscribe(ep);
  // a return-conditioned policy (DT, RDT) counts its return-to-go down by each step's reward,
  // paired with the state by stamp (sim_node publishes it on rcfd/reward right after the state)
  needs_reward_ = policy_->needs_reward();
  if (needs_reward_) {
    ros::SubscribeOptions rw = ros::SubscribeOptions::create<rcfd_msgs::StepReward>(
        "rcfd/reward", static_cast<uint32_t>(p_.queue_size),
        [this](const rcfd_msgs::StepReward::ConstPtr& m) { on_reward(m); }, ros::VoidConstPtr(), input_queue);
    rw.transport_hints = ros::TransportHints().tcpNoDelay();
    rew_sub_ = nh_.subscribe(rw);
  }
  diag_.setHardwareID("policy/" + m.algo);
  diag_.add("policy", this, &PolicyNode::diagnose);
  started_ = last_valid_ = ros::WallTime::now();
  watchdog_ =
      nh_.createWallTimer(ros::WallDuration(std::min(0.1, p_.input_timeout / 2)), &PolicyNode::on_watchdog, this);
  // live parameters: the server starts from the values loaded above (it reads the same private
  // parameters) and calls on_reconfigure once at once, which then changes nothing
  reconfigure_ = std::make_unique<dynamic_reconfigure::Server<PolicyConfig>>(pnh_);
  reconfigure_->setCallback([this](PolicyConfig& c, uint32_t level) { on_reconfigure(c, level); });
  ROS_INFO("policy_node: serving %s (%s, %s policy) for %s: %zu observation channels, %zu actions%s", p_.model.c_str(),
           m.algo.c_str(), m.kind.c_str(), m.env.c_str(), m.obs_names.size(), m.act_names.size(),
           rcfd_ && !p_.repair ? ", repair off (diagnosis only)"
           : needs_reward_     ? ", return-to-go counted down by rcfd/reward"
                               : "");
}

void PolicyNode::on_episode(const rcfd_msgs::EpisodeStats::ConstPtr& msg) {
  std::lock_guard<std::mutex> lock(mu_);
  episode_end_ = msg->header.stamp;  // stamp of the episode's last state
  reset_pending_ = true;
}

void PolicyNode::reset_policy() {
  policy_->reset();
  acted_since_reset_ = false;
  rewards_.clear();
}

bool PolicyNode::take_reward(const ros::Time& stamp) {
  // the reward of this stamp; for an unstamped state the latest one
  const auto it = stamp.isZero() ? (rewards_.empty() ? rewards_.end() : std::prev(rewards_.end()))
                                 : std::find_if(rewards_.begin(), rewards_.end(),
                                                [&stamp](const auto& r) { return r.first == stamp; });
  if (it == rewards_.end()) return false;
  policy_->set_last_reward(it->second);
  ++rewards_counted_;
  rewards_.erase(rewards_.begin(), std::next(it));  // older ones belong to states already served
  return true;
}

void PolicyNode::on_reward(const rcfd_msgs::StepReward::ConstPtr& msg) {
  std::unique_lock<std::mutex> lock(mu_);
  if (!std::isfinite(msg->reward)) {
    ROS_WARN_THROTTLE(1.0, "policy_node: a non-finite reward on rcfd/reward (ignored)");
    return;
  }
  rewards_.emplace_back(msg->header.stamp, msg->reward);
  while (rewards_.size() > 64) rewards_.pop_front();
  if (pending_ && (pending_->header.stamp.isZero() || pending_->header.stamp == msg->header.stamp)) {
    take_reward(pending_->header.stamp);
    const auto m = std::move(pending_);
    pending_.reset();
    act_on(*m, pending_t0_);
  }
  out_.send(lock);
}

void PolicyNode::flush_pending() {
  if (!pending_) return;
  ++rewards_missing_;
  ROS_WARN_THROTTLE(1.0, "policy_node: no reward on rcfd/reward for the state stamped %.3f s: acting without it",
                    pending_->header.stamp.toSec());
  const auto m = std::move(pending_);
  pending_.reset();
  act_on(*m, pending_t0_);
}

void PolicyNode::serve_state(const sensor_msgs::JointState::ConstPtr& msg, std::chrono::steady_clock::time_point t0) {
  // an episode's first state follows no step; with nobody publishing rewards there is none to wait for
  if (!needs_reward_ || !acted_since_reset_ || take_reward(msg->header.stamp)) {
    act_on(*msg, t0);
    return;
  }
  if (rew_sub_.getNumPublishers() == 0) {
    ++rewards_missing_;
    ROS_WARN_THROTTLE(5.0,
                      "policy_node: nobody publishes rcfd/reward: the %s policy's return-to-go is not counted down",
                      policy_->meta().algo.c_str());
    act_on(*msg, t0);
    return;
  }
  pending_ = msg;
  pending_t0_ = t0;
  pending_since_ = ros::WallTime::now();
}

void PolicyNode::on_joint_state(const sensor_msgs::JointState::ConstPtr& msg) {
  std::unique_lock<std::mutex> lock(mu_);
  handle_joint_state(msg);
  out_.send(lock);
}

void PolicyNode::handle_joint_state(const sensor_msgs::JointState::ConstPtr& msg) {
  ++received_;
  flush_pending();  // a newer state: the one still waiting for its reward is served now
  // out-of-order or stale stamps are dropped (a zero stamp is accepted: some drivers leave it unset)
  if (!msg->header.stamp.isZero()) {
    if (!last_stamp_.isZero() && msg->header.stamp == last_stamp_ && have_last_cmd_) {
      // the same state again: sim_node republishes a state nobody answered (in lockstep a command
      // sent before its subscription connected is lost); answer it with the same command, without
      // stepping the diagnoser's window a second time
      ++repeats_;
      publish_command(last_cmd_);
      return;
    }
    // the clock itself went back (a restarted simulator's /clock, a log replayed again): a state
    // stamped before the last one is then a new time base, not an out-of-order message, and the
    // diagnoser's window starts again. (A state may arrive before the /clock tick of its step, so
    // the test is the clock against its own latest reading, not against the last stamp.)
    const ros::Time now = ros::Time::now();
    const bool clock_back = !clock_high_.isZero() && now < clock_high_;
    if (now > clock_high_) clock_high_ = now;
    if (!last_stamp_.isZero() && msg->header.stamp <= last_stamp_ && clock_back) {
      clock_high_ = now;
      ++clock_resets_;
      ROS_WARN("policy_node: the clock went back (a state stamped %.3f s after %.3f s, now %.3f s): a new time base",
               msg->header.stamp.toSec(), last_stamp_.toSec(), ros::Time::now().toSec());
      last_stamp_ = ros::Time();
      have_last_cmd_ = false;
      reset_policy();
      reset_pending_ = false;
    }
    if (!last_stamp_.isZero() && msg->header.stamp <= last_stamp_) {
      ++stale_;
      ROS_WARN_THROTTLE(1.0, "policy_node: dropped an out-of-order JointState (stamp %.3f after %.3f)",
                        msg->header.stamp.toSec(), last_stamp_.toSec());
      flag_bad_input("out-of-order", "out-of-order stamp " + std::to_string(msg->header.stamp.toSec()) + " s after " +
                                         std::to_string(last_stamp_.toSec()) + " s");
      return;
    }
    const double age = (ros::Time::now() - msg->header.stamp).toSec();
    if (age > p_.max_stamp_age) {
      // too old to act on: the safe command. It is also the answer a lockstep simulator waits for:
      // its first state, republished with its stamp until answered, is stale when this node comes
      // up more than ~max_stamp_age after it, and before the first valid state the watchdog is
      // not armed; without an answer both would wait for each other for good
      ++stale_;
      ROS_WARN_THROTTLE(1.0, "policy_node: a stale JointState (%.3f s old): safe command", age);
      publish_safe("stale stamp");
      flag_bad_input("stale", "stale stamp (" + std::to_string(age) + " s old)");
      return;
    }
    last_age_ = age;
  }
  const auto t0 = std::chrono::steady_clock::now();
  // an RCFD model repairs a missing (non-finite) channel from the others; other models cannot
  const std::string problem = map_->observation(*msg, obs_, rcfd_);
  if (!problem.empty()) {
    ++rejected_;
    ROS_WARN_THROTTLE(1.0, "policy_node: invalid JointState: %s; publishing the safe command", problem.c_str());
    publish_safe(problem);
    flag_bad_input(problem, problem);
    return;  // an invalid message does not move last_stamp_ (a bad stamp must not block the valid ones)
  }
  bad_input_ = false;
  // the action that produced this state, as the robot reports it (a replayed log: the node's own
  // commands did not drive it)
  if (p_.last_action_from_effort && rcfd_ && map_->action_or_zero(*msg, act_)) policy_->set_last_action(act_);
  if (!msg->header.stamp.isZero()) {
    last_stamp_ = msg->header.stamp;
    if (reset_pending_ && msg->header.stamp > episode_end_) {
      // the first state after an episode end: the diagnoser's window (the transformer's context)
      // must not mix episodes
      reset_policy();
      reset_pending_ = false;
      ++episode_resets_;
    }
  }
  serve_state(msg, t0);
}

void PolicyNode::act_on(const sensor_msgs::JointState& msg, std::chrono::steady_clock::time_point t0) {
  auto elapsed_us = [&t0] {
    return std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
  };
  const rcfd::CommandSource source = rcfd::serve_command(*policy_, obs_, act_, rcfd::CommandRules{p_.max_repaired});
  acted_since_reset_ = true;  // the policy's context holds this state (and the command sent)
  if (const rcfd::RuntimeOutput* ro = policy_->diagnosis())
    for (size_t c = 0; c < ro->flags.size(); ++c) channel_repairs_[c] += ro->flags[c];
  if (source == rcfd::CommandSource::kTooManyRepaired) {
    ++fallbacks_;
    ROS_WARN_THROTTLE(1.0, "policy_node: %d channels flagged as corrupted (more than ~max_repaired = %d): safe command",
                      policy_->diagnosis()->flagged, p_.max_repaired);
    publish_safe("too many corrupted channels", true);
    publish_diagnosis(msg, elapsed_us(), true);
    return;
  }
  if (source == rcfd::CommandSource::kNonFinite) {  // never put NaN on the wire
    ++rejected_;
    publish_safe("the policy produced a non-finite action", true);
    return;
  }
  std_msgs::Float64MultiArray cmd;
  cmd.data.assign(act_.data(), act_.data() + act_.size());  // in [-1, 1]: serve_command clipped it
  const double us = elapsed_us();
  publish_command(cmd);
  last_cmd_ = cmd;
  have_last_cmd_ = true;
  ++acted_;
  last_valid_ = ros::WallTime::now();
  timed_out_ = false;
  last_compute_us_ = us;
  max_compute_us_ = std::max(max_compute_us_, us);
  publish_diagnosis(msg, us, false);
}

void PolicyNode::publish_diagnosis(const sensor_msgs::JointState& msg, double us, bool fallback) {
  if (diag_pub_.getNumSubscribers() == 0) return;
  const rcfd::RuntimeOutput* ro = policy_->diagnosis();
  rcfd_msgs::Diagnosis d;
  d.header = msg.header;
  d.channels.resize(policy_->meta().obs_names.size());
  for (size_t c = 0; c < d.channels.size(); ++c) {
    const auto k = static_cast<Eigen::Index>(c);
    auto& ch = d.channels[c];
    ch.name = policy_->meta().obs_names[c];
    ch.observed = obs_(k);
    ch.repaired = ro ? ro->repaired(k) : obs_(k);
    ch.anomaly_score = ro ? (std::isfinite(ro->scores(k)) ? ro->scores(k) : 1e30f) : 0.0f;
    ch.corrupted = ro ? ro->flags[c] != 0 : false;
  }
  if (ro) d.causal_features.assign(ro->causal.data(), ro->causal.data() + ro->causal.size());
  d.num_repaired = ro ? static_cast<uint32_t>(ro->flagged) : 0;
  d.fallback = fallback;
  d.compute_time_us = static_cast<float>(us);
  out_.add(diag_pub_, boost::make_shared<rcfd_msgs::Diagnosis>(std::move(d)));
}

void PolicyNode::flag_bad_input(const std::string& kind, const std::string& why) {
  last_problem_ = why;
  bad_input_ = true;
  // an ERROR on /diagnostics at the watchdog's next tick (at most 0.1 s), not at the next period
  // (simulated time may be paused); not from here, which may run inside another node's publish
  const ros::WallTime now = ros::WallTime::now();
  if (kind != last_forced_problem_ || (now - last_forced_diag_).toSec() > 0.2) {  // a stream of one kind: 5 Hz
    last_forced_diag_ = now;
    last_forced_problem_ = kind;
    force_diag_ = true;
  }
}

void PolicyNode::publish_command(const std_msgs::Float64MultiArray& cmd) {
  // as a shared message: a subscriber in the same process (a nodelet manager) gets it without
  // serialisation, in the sending thread
  out_.add(cmd_pub_, boost::make_shared<std_msgs::Float64MultiArray>(cmd));
}

void PolicyNode::publish_safe(const std::string& why, bool answers_state) {
  std_msgs::Float64MultiArray cmd;
  cmd.data.assign(static_cast<size_t>(act_.size()), 0.0);
  publish_command(cmd);
  if (answers_state) {  // the answer to the accepted state (a republish of it gets it again)
    last_cmd_ = cmd;
    have_last_cmd_ = true;
  }
  ++safe_;
  last_problem_ = why;
}

void PolicyNode::on_watchdog(const ros::WallTimerEvent&) {
  // a bad input's ERROR first, before this tick's own news (a timeout) replaces its text; without
  // mu_: diagnose() takes it
  bool force = false;
  {
    std::lock_guard<std::mutex> lock(mu_);
    force = std::exchange(force_diag_, false);
  }
  if (force) diag_.force_update();
  {
    std::unique_lock<std::mutex> lock(mu_);
    // a state's reward comes right after it: one still missing after 50 ms is not coming
    if (pending_ && (ros::WallTime::now() - pending_since_).toSec() > 0.05) flush_pending();
    // armed by the first valid JointState: before it, nothing is commanded (diagnostics say waiting)
    if (acted_ > 0 && (ros::WallTime::now() - last_valid_).toSec() > p_.input_timeout) {
      if (!timed_out_)
        ROS_ERROR("policy_node: no valid JointState for %.2f s: publishing the safe command", p_.input_timeout);
      timed_out_ = true;
      publish_safe("input timeout");
    }
    out_.send(lock);
  }
  diag_.update();
}

void PolicyNode::on_reconfigure(PolicyConfig& c, uint32_t) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    reconfigure(c);
    if (!std::exchange(force_diag_, false)) return;
  }
  diag_.force_update();  // the values in force, now
}

void PolicyNode::reconfigure(PolicyConfig& c) {
  std::vector<std::string> applied, refused;
  const auto& m = policy_->meta();
  const std::string no_repair = "the " + m.algo + " bundle does not diagnose or repair (an RCFD bundle does)";
  if (!rcfd_ && c.repair != p_.repair) refused.push_back("repair: " + no_repair);
  if (!rcfd_ && c.stuck_after != p_.stuck_after) refused.push_back("stuck_after: " + no_repair);
  if (!rcfd_ && c.latch_offsets != p_.latch_offsets) refused.push_back("latch_offsets: " + no_repair);
  if (!rcfd_ && c.max_repaired != p_.max_repaired) refused.push_back("max_repaired: " + no_repair);
  if (rcfd_ && c.max_repaired != p_.max_repaired && c.max_repaired > static_cast<int>(m.obs_names.size()))
    refused.push_back("max_repaired " + std::to_string(c.max_repaired) + ": the model has " +
                      std::to_string(m.obs_names.size()) + " observation channels");
  if (!refused.empty()) {  // all or nothing: the values in force stay
    c.repair = p_.repair;
    c.max_repaired = p_.max_repaired;
    c.stuck_after = p_.stuck_after;
    c.latch_offsets = p_.latch_offsets;
    c.input_timeout = p_.input_timeout;
    std::string why;
    for (const auto& r : refused) why += (why.empty() ? "" : "; ") + r;
    last_reconfiguration_ = "refused: " + why;
    ROS_WARN("policy_node: reconfiguration refused: %s", why.c_str());
    force_diag_ = true;
    return;
  }
  auto note = [&applied](const std::string& name, const std::string& from, const std::string& to) {
    applied.push_back(name + " " + from + " -> " + to);
  };
  auto b = [](bool v) { return std::string(v ? "true" : "false"); };
  if (c.repair != p_.repair) {
    note("repair", b(p_.repair), b(c.repair));
    p_.repair = c.repair;
    policy_->set_repair(p_.repair);
  }
  if (c.max_repaired != p_.max_repaired) {
    note("max_repaired", std::to_string(p_.max_repaired), std::to_string(c.max_repaired));
    p_.max_repaired = c.max_repaired;
  }
  if (c.stuck_after != p_.stuck_after) {
    note("stuck_after", std::to_string(p_.stuck_after), std::to_string(c.stuck_after));
    p_.stuck_after = c.stuck_after;
    policy_->set_stuck_after(p_.stuck_after);
  }
  if (c.latch_offsets != p_.latch_offsets) {
    note("latch_offsets", b(p_.latch_offsets), b(c.latch_offsets));
    p_.latch_offsets = c.latch_offsets;
    policy_->set_latch_offsets(p_.latch_offsets);
  }
  if (c.input_timeout != p_.input_timeout) {
    note("input_timeout", std::to_string(p_.input_timeout), std::to_string(c.input_timeout));
    p_.input_timeout = c.input_timeout;
    watchdog_.setPeriod(ros::WallDuration(std::min(0.1, p_.input_timeout / 2)));
  }
  if (applied.empty()) return;  // the first call (the values loaded) or nothing new
  std::string what;
  for (const auto& a : applied) what += (what.empty() ? "" : ", ") + a;
  last_reconfiguration_ = "applied: " + what;
  ROS_INFO("policy_node: reconfigured: %s", what.c_str());
  force_diag_ = true;
}

void PolicyNode::diagnose(diagnostic_updater::DiagnosticStatusWrapper& stat) {
  std::lock_guard<std::mutex> lock(mu_);
  const double wall = (ros::WallTime::now() - started_).toSec();
  if (acted_ == 0)
    stat.summary(diagnostic_msgs::DiagnosticStatus::ERROR, "waiting for valid joint_states");
  else if (bad_input_)
    stat.summary(diagnostic_msgs::DiagnosticStatus::ERROR, "bad joint_states: " + last_problem_);
  else if (timed_out_)
    stat.summary(diagnostic_msgs::DiagnosticStatus::ERROR, "no valid joint_states: safe command");
  else if (rejected_ > 0 || stale_ > 0)
    stat.summary(diagnostic_msgs::DiagnosticStatus::WARN, "rejected or stale inputs");
  else
    stat.summary(diagnostic_msgs::DiagnosticStatus::OK, "acting");
  stat.add("model", p_.model);
  stat.add("repair", p_.repair ? "true" : "false");
  stat.add("max repaired", p_.max_repaired);
  stat.add("stuck after", p_.stuck_after);
  stat.add("latch offsets", p_.latch_offsets ? "true" : "false");
  stat.add("input timeout (s)", p_.input_timeout);
  stat.add("last reconfiguration", last_reconfiguration_);
  stat.add("input rate (Hz)", wall > 0 ? received_ / wall : 0.0);
  stat.add("stamp age (s)", last_age_);
  stat.add("actions", acted_);
  stat.add("rejected inputs", rejected_);
  stat.add("stale or out-of-order inputs", stale_);
  stat.add("safe commands", safe_);
  stat.add("episode resets", episode_resets_);
  stat.add("clock resets", clock_resets_);
  stat.add("repeated states answered again", repeats_);
  if (needs_reward_) {
    stat.add("rewards counted down", rewards_counted_);
    stat.add("states served without their reward", rewards_missing_);
  }
  if (rcfd_) {
    stat.add("fallbacks (too many corrupted channels)", fallbacks_);
    for (size_t c = 0; c < channel_repairs_.size(); ++c)
      stat.add("repairs " + policy_->meta().obs_names[c], channel_repairs_[c]);
  }
  stat.add("compute time (us)", last_compute_us_);
  stat.add("max compute time (us)", max_compute_us_);
  stat.add("last problem", last_problem_);
}

}  // namespace rcfd_ros
