// rcfd_core: online SAC in a MuJoCo environment, recording every transition it sees in order
// (D4RL's "medium-replay" recipe: the replay buffer of an agent trained to medium performance).
#pragma once

#include <atomic>
#include <functional>
#include <memory>

#include "rcfd_core/algorithms/sac.h"
#include "rcfd_core/data/dataset.h"
#include "rcfd_core/env/env.h"

namespace rcfd {

struct CollectConfig {
  std::string env = "hopper";
  double until_return = 0;  // stop when the deterministic evaluation return reaches this (0: never)
  int64_t max_steps = 300000;
  int64_t start_steps = 10000;  // uniform random actions before the policy acts
  int64_t update_after = 1000;  // first gradient step
  // gradient steps per environment step from update_after on: 1 is SAC's usual ratio; 2 learns
  // about twice as fast per step of data, 0.5 half as fast (a fraction accumulates: 0.5 = one
  // step every other environment step)
  double updates_per_step = 1.0;
  int batch = 256;
  int64_t eval_every = 5000;
  int eval_episodes = 5;
  uint64_t seed = 0;
  SacConfig sac;                            // obs_dim/act_dim are filled from the environment
  const std::atomic<bool>* stop = nullptr;  // set (e.g. by SIGINT): finish now, keep what was collected
};

struct CollectProgress {
  int64_t step = 0, max_steps = 0;
  size_t episodes = 0;
  double recent_return = 0;  // mean of the last 10 training episodes
  double last_eval = 0;      // last deterministic evaluation return
  double steps_per_s = 0;
  SacLosses losses;  // of the latest update (zeros before the first)
  double alpha = 0;  // SAC's temperature now
};

struct CollectResult {
  Dataset data;
  std::unique_ptr<Sac> agent;
  double final_eval_return = 0;
  int64_t steps = 0;
  int64_t updates = 0;  // SAC gradient steps taken
  bool reached = false;
  bool interrupted = false;
  double seconds = 0;
  int mujoco_warnings = 0;
};

/// progress is called about once a second and after every evaluation
CollectResult collect_sac(const CollectConfig& cfg, const std::function<void(const CollectProgress&)>& progress = {});

}  // namespace rcfd
