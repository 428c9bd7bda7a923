// rcfd_ros: transition assembly from raw streams, aligned by stamps.
#include "rcfd_ros/transition_assembler.h"

#include <rcfd_core/env/env.h>

#include <algorithm>
#include <cmath>

namespace rcfd_ros {

TransitionAssembler::TransitionAssembler(const std::string& env, size_t max_pending)
    : TransitionAssembler(rcfd::MujocoEnv(env), max_pending) {}

TransitionAssembler::TransitionAssembler(const rcfd::MujocoEnv& env, size_t max_pending)
    : map_(env), dt_(env.dt()), max_pending_(max_pending) {
  d_.info.env = env.name();
  d_.info.observation_names = env.obs_names();
  d_.info.action_names = env.act_names();
  d_.info.action_low.assign(env.act_names().size(), -1.0f);
  d_.info.action_high.assign(env.act_names().size(), 1.0f);
  d_.reset(map_.obs_dim(), map_.act_dim(), 1024);
}

std::string TransitionAssembler::map_state(const sensor_msgs::JointState& js, State& s) const {
  s.obs.resize(map_.obs_dim());
  s.act.resize(map_.act_dim());
  std::string problem = map_.check_sizes(js);
  if (problem.empty()) problem = map_.observation(js, s.obs);
  if (problem.empty()) problem = map_.action(js, s.act);
  return problem;
}

std::string TransitionAssembler::add_state(const sensor_msgs::JointState& js) {
  ++st_.states;
  const ros::Time t = js.header.stamp;
  if (st_.states > 1 && t <= last_state_t_) {
    if (t == last_state_t_)
      ++st_.duplicate_states;  // republished while waiting for a command
    else
      ++st_.out_of_order_states;
    return "";
  }
  last_state_t_ = t;
  State s;
  s.t = t;
  const std::string problem = map_state(js, s);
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
    if (k > 0)
      states_.erase(states_.begin(), states_.begin() + k);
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
