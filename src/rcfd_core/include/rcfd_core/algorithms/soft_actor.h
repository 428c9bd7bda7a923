// rcfd_core: the tanh-Gaussian actor with a learned temperature that SAC, CQL and EDAC share:
// the policy and its Adam, log(alpha) and its Adam, the deterministic action tanh(mean), and the
// temperature step L_alpha = -log_alpha (log pi + target_entropy).
#pragma once

#include "rcfd_core/optim/optim.h"

namespace rcfd {

class SoftActor {
 public:
  SoftActor() = default;
  /// initialises the policy from rng; target_entropy 0 means -act_dim
  SoftActor(int obs_dim, int act_dim, const std::vector<int>& hidden, double actor_lr, double alpha_lr,
            double target_entropy, double init_log_alpha, Rng& rng);
  /// a ~ pi(s) on the tape (frozen: the actor's parameters enter as constants)
  TanhGaussianPolicy::Sample sample(TapeF& t, Var obs, Var eps, bool frozen = false) {
    return policy_.sample(t, obs, eps, frozen);
  }
  /// deterministic action tanh(mean), allocation-free
  void act(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action) const;
  /// stochastic action tanh(mean + std * N(0, 1)) for exploration
  void sample_action(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action, Rng& rng);
  double alpha() const;
  /// after backward: the actor's Adam step, then the temperature step from the batch's mean log pi
  void step(double mean_log_prob);
  ParamList& params() { return params_; }
  ParamF& log_alpha() { return log_alpha_; }
  Adam* actor_opt() { return &actor_opt_; }
  Adam* alpha_opt() { return &alpha_opt_; }
  const Mlp& mlp() const { return policy_.mlp(); }

 private:
  TanhGaussianPolicy policy_;
  ParamF log_alpha_;
  ParamList params_;
  Adam actor_opt_, alpha_opt_;
  double target_entropy_ = 0;
  int act_dim_ = 0;
  mutable VecF out_;  // (mean, log-std)
};

}  // namespace rcfd
