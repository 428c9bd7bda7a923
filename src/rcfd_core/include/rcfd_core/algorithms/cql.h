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

class Cql : public OfflineSoftActorCritic {
 public:
  Cql(const CqlConfig& cfg, uint64_t seed);
  const char* name() const override { return "cql"; }
  std::map<std::string, double> update(const Batch& b) override;
  /// min over the twin critics of Q(s, a), for tests
  MatF q_values(const MatF& obs, const MatF& act);

 private:
  CqlConfig cfg_;
  TapeF tape_;
  MatF eps_next_, eps_, y_, obs_rep_, next_rep_, a_rand_, eps_cur_, eps_nxt_;
};

}  // namespace rcfd
