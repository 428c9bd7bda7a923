// rcfd_core: Conservative Q-Learning (Kumar et al., 2020), the SAC-based variant with importance
// sampled logsumexp (CQL(H)): for each critic, alpha_cql * mean_batch(logsumexp over n random,
// n current-policy and n next-policy actions of Q(s, a) - log density) - Q(s, a_data)), added to
// the TD loss; tanh-Gaussian actor with learned temperature; twin critics with Polyak targets.
#pragma once

#include "rcfd_core/algorithms/offline.h"
#include "rcfd_core/algorithms/soft_critics.h"

namespace rcfd {

struct CqlConfig {
  int obs_dim = 0, act_dim = 0;
  std::vector<int> hidden = {256, 256};
  double gamma = 0.99, tau = 0.005;
  double critic_lr = 3e-4, actor_lr = 1e-4, alpha_lr = 3e-4;
  double cql_alpha = 5.0;  // weight of the conservative term
  int n_actions = 10;      // sampled actions per source (random, pi(s), pi(s'))
  double temperature = 1.0;
  double target_entropy = 0.0;  // 0 = -act_dim
};

class Cql : public OfflineAlgorithm {
 public:
  Cql(const CqlConfig& cfg, uint64_t seed);
  const char* name() const override { return "cql"; }
  std::map<std::string, double> update(const Batch& b) override;
  void act(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action) const override;
  ParamList actor_params() override { return actor_.params(); }
  ParamList state_params() override;
  std::vector<Adam*> optimizers() override { return {&critics_.opt, actor_.actor_opt(), actor_.alpha_opt()}; }
  int64_t steps() const override { return steps_; }
  void set_steps(int64_t s) override { steps_ = s; }
  const char* policy_kind() const override { return "tanh_gaussian"; }
  std::vector<int> actor_hidden() const override { return cfg_.hidden; }
  /// min over the twin critics of Q(s, a), for tests
  MatF q_values(const MatF& obs, const MatF& act);

 private:
  CqlConfig cfg_;
  Rng rng_;
  SoftActor actor_;
  SoftCritics critics_;
  TapeF tape_;
  MatF eps_next_, eps_, y_, obs_rep_, next_rep_, a_rand_, eps_cur_, eps_nxt_;
  int64_t steps_ = 0;
};

}  // namespace rcfd
