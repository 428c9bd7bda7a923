// rcfd_core: the soft actor-critic family's critics.
#include "rcfd_core/algorithms/soft_critics.h"

namespace rcfd {

SoftCritics::SoftCritics(int obs_dim, int act_dim, const std::vector<int>& hidden, int members)
    : q("q", MlpConfig{obs_dim + act_dim, hidden, 1, Activation::kRelu, Activation::kNone, false, members}),
      q_target("q_target", q.config()) {}

void SoftCritics::init(Rng& rng, double lr, bool edac_init) {
  if (edac_init)
    q.init(rng, LinearInit::uniform(3e-3), true, 0.1);
  else
    q.init(rng);
  q.collect(params);
  q_target.collect(target_params);
  hard_update(target_params, params);
  opt = Adam(params, AdamConfig{lr});
}

ParamList soft_actor_critic_state(SoftActor& actor, SoftCritics& critics) {
  ParamList all = actor.params();
  all.insert(all.end(), critics.params.begin(), critics.params.end());
  all.insert(all.end(), critics.target_params.begin(), critics.target_params.end());
  all.push_back(&actor.log_alpha());
  return all;
}

}  // namespace rcfd
