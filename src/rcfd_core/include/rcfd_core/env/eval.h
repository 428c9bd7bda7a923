// rcfd_core: policy evaluation in the MuJoCo environments (returns and D4RL-normalised scores).
#pragma once

#include <functional>

#include "rcfd_core/env/env.h"

namespace rcfd {

/// Writes the action for an observation (both in the environment's units, float64).
using PolicyFn = std::function<void(const VecD& obs, VecD& action)>;

struct EpisodeResult {
  double ret = 0;
  int length = 0;
  bool terminated = false;
};

struct EvalResult {
  std::vector<EpisodeResult> episodes;
  double mean_return = 0, std_return = 0;  // population std, as numpy's default
  double mean_normalized = 0, std_normalized = 0;
  double mean_length = 0;
  int warnings = 0;  // MuJoCo warnings raised during the evaluation
};

/// Runs `episodes` episodes; episode i resets with the i-th draw of Rng(seed), so an evaluation
/// is reproducible from one seed. `progress`, if set, is called after each episode;
/// `reward_seen`, if set, after each step with its reward (a return-conditioned policy counts
/// down its return-to-go with it).
EvalResult evaluate(MujocoEnv& env, const PolicyFn& policy, int episodes, uint64_t seed,
                    const std::function<void(int done, const EpisodeResult&)>& progress = {},
                    const std::function<void(double reward)>& reward_seen = {});

/// Uniform random actions in [-1, 1] from Rng(seed) (the D4RL random-score reference policy).
PolicyFn random_policy(int act_dim, uint64_t seed);

}  // namespace rcfd
