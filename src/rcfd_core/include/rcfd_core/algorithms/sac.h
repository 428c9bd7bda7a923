// rcfd_core: Soft Actor-Critic (Haarnoja et al., 2018, with learned temperature): tanh-Gaussian
// actor, twin critics with Polyak targets, temperature tuned to a target entropy of -|A|.
#pragma once

#include "rcfd_core/algorithms/iql.h"  // Batch
#include "rcfd_core/algorithms/soft_critics.h"

namespace rcfd {

struct SacConfig {
  int obs_dim = 0;
  int act_dim = 0;
  std::vector<int> hidden = {256, 256};
  double gamma = 0.99;
  double tau = 0.005;
  double lr = 3e-4;             // actor (and critics, temperature where theirs is 0); Haarnoja et al.
  double critic_lr = 0;         // 0: lr (CleanRL's SAC: 1e-3)
  double alpha_lr = 0;          // 0: lr (CleanRL's SAC: 1e-3)
  double init_log_alpha = 0.0;  // alpha = 1 at the start
  double target_entropy = 0.0;  // 0 = -act_dim
};

struct SacLosses {
  double q = 0, actor = 0, alpha = 0, entropy = 0;
};

class Sac {
 public:
  Sac(const SacConfig& cfg, uint64_t seed);
  SacLosses update(const Batch& b);
  /// stochastic action for exploration (draws from the internal generator)
  void sample_action(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action);
  /// deterministic action tanh(mean)
  void act(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action) const;
  double alpha() const { return actor_.alpha(); }
  ParamList actor_params() { return actor_.params(); }
  ParamList params();  // everything, for checkpoints
  const SacConfig& config() const { return cfg_; }

 private:
  SacConfig cfg_;
  Rng rng_;
  SoftActor actor_;
  SoftCritics critics_;
  TapeF tape_;
  MatF eps_next_, eps_, y_;
};

}  // namespace rcfd
