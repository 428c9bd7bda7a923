// rcfd_ros: turning a robot's raw streams (JointState, StepReward) into transitions.
//
// Alignment is by header stamp, never by arrival or record time: sim_node stamps each StepReward
// with the stamp of the JointState its step produced (s'), and the action that step applied is
// the effort of that JointState (effort = gear * action on the actuated joints, what
// sensor_msgs/JointState documents as the effort applied in the joint). A transition (s, a, r, s')
// is emitted for the reward of step k of an episode when
//   s' = the JointState with the reward's stamp,
//   s  = for k > 0 the JointState of step k-1's reward, for k = 0 the state just before s'
//        (the episode's first state),
// and s is the state immediately before s' in the stream (nothing lost in between).
// Republished states (same stamp) are dropped as duplicates; every step that cannot be proved
// complete (a lost message, a recording that starts mid-episode, NaN) is skipped and counted.
// Output episodes are renumbered from 0 in log order; a skipped step splits an episode.
#pragma once

#include <rcfd_core/data/dataset.h>
#include <rcfd_msgs/StepReward.h>
#include <sensor_msgs/JointState.h>

#include <deque>
#include <string>
#include <vector>

#include "rcfd_ros/joint_state_map.h"

namespace rcfd_ros {

struct AssemblerStats {
  uint64_t states = 0, duplicate_states = 0, out_of_order_states = 0, invalid_states = 0;
  uint64_t rewards = 0, out_of_order_rewards = 0;
  uint64_t transitions = 0, skipped_steps = 0, dropped_states = 0;
  std::string last_problem;
};

class TransitionAssembler {
 public:
  explicit TransitionAssembler(const std::string& env, size_t max_pending = 100000);
  /// returns "" or what is wrong with the message (its sizes, observation or applied action, see
  /// JointStateMap; repeats return "")
  std::string add_state(const sensor_msgs::JointState& js);
  void add_reward(const rcfd_msgs::StepReward& r);
  /// the end of the streams: rewards still waiting for their state are skipped
  void finish();
  /// transitions assembled so far (the capacity beyond size() is unused)
  const rcfd::Dataset& dataset() const { return d_; }
  rcfd::Dataset take();  // shrunk copy
  const AssemblerStats& stats() const { return st_; }
  /// the environment's control period, s
  double dt() const { return dt_; }

 private:
  struct State {
    ros::Time t;
    Eigen::VectorXf obs, act;
    bool valid = false;
  };
  TransitionAssembler(const rcfd::MujocoEnv& env, size_t max_pending);
  void emit_ready(bool final);
  void skip(const std::string& why);
  std::string map_state(const sensor_msgs::JointState& js, State& s) const;

  JointStateMap map_;
  double dt_ = 0;
  size_t max_pending_;
  std::deque<State> states_;
  std::deque<rcfd_msgs::StepReward> rewards_;
  rcfd::Dataset d_;
  AssemblerStats st_;
  // the last reward taken from the queue
  bool have_last_ = false, last_emitted_ = false, last_ended_ = true;
  uint32_t last_ep_ = 0, last_step_ = 0;
  ros::Time last_t_, last_state_t_, last_reward_t_;
  uint32_t out_ep_ = 0, out_step_ = 0;
};

}  // namespace rcfd_ros
