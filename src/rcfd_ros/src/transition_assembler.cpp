// rcfd_ros: transition assembly from raw streams, aligned by stamps.
#include "rcfd_ros/transition_assembler.h"

#include <rcfd_core/env/env.h>

#include <algorithm>
#include <cmath>

namespace rcfd_ros {

JointStateMapper::JointStateMapper(const std::string& env_name) {
  rcfd::MujocoEnv env(env_name);
  for (const auto& n : env.obs_names()) {
    const auto slash = n.rfind('/');
    channels_.emplace_back(n.substr(0, slash), n.substr(slash + 1) == "position");
  }
  actuated_ = env.act_names();
  for (int a = 0; a < env.act_dim(); ++a) gear_.push_back(env.gear(a));
  clip_velocity_ = rcfd::MujocoEnv::clips_velocity(env.name());
  info_.env = env.name();
  info_.observation_names = env.obs_names();
  info_.action_names = env.act_names();
  info_.action_low.assign(actuated_.size(), -1.0f);
  info_.action_high.assign(actuated_.size(), 1.0f);
  dt_ = env.dt();
}

std::string JointStateMapper::map(const sensor_msgs::JointState& js, Eigen::VectorXf& obs, Eigen::VectorXf& act) const {
  obs.resize(obs_dim());
  act.resize(act_dim());
  if (js.position.size() != js.name.size() || js.velocity.size() != js.name.size())
    return "position/velocity have " + std::to_string(js.position.size()) + "/" + std::to_string(js.velocity.size()) +
           " values for " + std::to_string(js.name.size()) + " names";
  auto index = [&](const std::string& joint) -> long {
    const auto it = std::find(js.name.begin(), js.name.end(), joint);
    return it == js.name.end() ? -1 : static_cast<long>(it - js.name.begin());
  };
  for (size_t c = 0; c < channels_.size(); ++c) {
    const auto& [joint, is_pos] = channels_[c];
    const long j = index(joint);
    if (j < 0) return "joint '" + joint + "' missing";
    double v = (is_pos ? js.position : js.velocity)[static_cast<size_t>(j)];
    if (!std::isfinite(v)) return "joint '" + joint + "' " + (is_pos ? "position" : "velocity") + " is not finite";
    if (!is_pos && clip_velocity_) v = std::clamp(v, -10.0, 10.0);
    obs(static_cast<Eigen::Index>(c)) = static_cast<float>(v);
  }
  if (js.effort.size() != js.name.size())
    return "effort has " + std::to_string(js.effort.size()) + " values for " + std::to_string(js.name.size()) +
           " names (the applied action is read from the actuated joints' effort)";
  for (size_t a = 0; a < actuated_.size(); ++a) {
    const long j = index(actuated_[a]);
    if (j < 0) return "actuated joint '" + actuated_[a] + "' missing";
    const double e = js.effort[static_cast<size_t>(j)];
    if (!std::isfinite(e)) return "joint '" + actuated_[a] + "' effort is not finite";
    act(static_cast<Eigen::Index>(a)) = static_cast<float>(std::clamp(e / gear_[a], -1.0, 1.0));
  }
  return "";
}

TransitionAssembler::TransitionAssembler(const std::string& env, size_t max_pending) : map_(env), max_pending_(max_pending) {
  d_.info = map_.info();
  d_.reset(map_.obs_dim(), map_.act_dim(), 1024);
}

std::string TransitionAssembler::add_state(const sensor_msgs::JointState& js) {
  ++st_.states;
  const ros::Time t = js.header.stamp;
  if (st_.states > 1 && t <= last_state_t_) {
    if (t == last_state_t_) ++st_.duplicate_states;  // republished while waiting for a command
    else ++st_.out_of_order_states;
    return "";
  }
  last_state_t_ = t;
  State s;
  s.t = t;
  const std::string problem = map_.map(js, s.obs, s.act);
  s.valid = problem.empty();
  if (!s.valid) {
    ++st_.invalid_states;
    st_.last_problem = "JointState at " + std::to_string(t.toSec()) + " s: " + problem;
  }
  states_.push_back(std::move(s));
  emit_ready(false);
  while (states_.size() > max_pending_) {  // states nobody rewards (no reward stream): bounded memory
    states_.pop_front();
    ++st_.dropped_states;
  }
  return problem;
}

void TransitionAssembler::add_reward(const rcfd_msgs::StepReward& r) {
  ++st_.rewards;
  if (st_.rewards > 1 && r.header.stamp <= last_reward_t_) {
    ++st_.out_of_order_rewards;
    return;
  }
  last_reward_t_ = r.header.stamp;
  rewards_.push_back(r);
  emit_ready(false);
}

void TransitionAssembler::finish() { emit_ready(true); }

void TransitionAssembler::skip(const std::string& why) {
  ++st_.skipped_steps;
  st_.last_problem = why;
}

void TransitionAssembler::emit_ready(bool final) {
  while (!rewards_.empty()) {
    const rcfd_msgs::StepReward r = rewards_.front();
    const ros::Time t = r.header.stamp;
    const std::string which = "reward of episode " + std::to_string(r.episode) + " step " + std::to_string(r.step);
    if (states_.empty() || states_.back().t < t) {
      if (!final) return;  // s' has not arrived yet
    }
    rewards_.pop_front();
    // s' = the state with the reward's stamp
    long k = -1;
    for (long i = static_cast<long>(states_.size()) - 1; i >= 0; --i)
      if (states_[static_cast<size_t>(i)].t == t) {
        k = i;
        break;
      } else if (states_[static_cast<size_t>(i)].t < t) {
        break;
      }
    const bool follows = have_last_ && last_ep_ == r.episode && r.step == last_step_ + 1;
    bool ok = true;
    std::string why;
    if (k < 0) {
      ok = false;
      why = which + ": no JointState with its stamp (lost)";
    } else if (k == 0) {
      ok = false;
      why = which + ": no JointState before its s' (the recording starts here)";
    } else if (r.step > 0 && !(follows && states_[static_cast<size_t>(k - 1)].t == last_t_)) {
      ok = false;
      why = which + ": the previous step was not recorded (lost message or mid-episode start)";
    } else if (r.step == 0 && have_last_ && states_[static_cast<size_t>(k - 1)].t <= last_t_) {
      ok = false;
      why = which + ": the episode's first state was lost";
    } else if (!states_[static_cast<size_t>(k)].valid || !states_[static_cast<size_t>(k - 1)].valid ||
               !std::isfinite(r.reward)) {
      ok = false;
      why = which + ": invalid state or reward (" + st_.last_problem + ")";
    }
    if (ok) {
      const State& s = states_[static_cast<size_t>(k - 1)];
      const State& s2 = states_[static_cast<size_t>(k)];
      const bool continues = last_emitted_ && follows && !last_ended_;
      if (!continues) {
        if (st_.transitions > 0) ++out_ep_;
        out_step_ = 0;
      } else {
        ++out_step_;
      }
      d_.push(s.obs, s2.act, static_cast<float>(r.reward), s2.obs, r.terminal, r.timeout, out_ep_, out_step_);
      ++st_.transitions;
    } else {
      skip(why);
    }
    have_last_ = true;
    last_emitted_ = ok;
    last_ended_ = r.terminal || r.timeout;
    last_ep_ = r.episode;
    last_step_ = r.step;
    last_t_ = t;
    // states before s' can no longer be anyone's predecessor
    if (k > 0) states_.erase(states_.begin(), states_.begin() + k);
    else
      while (!states_.empty() && states_.front().t < t) states_.pop_front();
  }
}

rcfd::Dataset TransitionAssembler::take() {
  rcfd::Dataset out = d_;
  out.shrink();
  return out;
}

}  // namespace rcfd_ros
