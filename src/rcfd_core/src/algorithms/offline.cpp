// rcfd_core: offline algorithms.
#include "rcfd_core/algorithms/offline.h"

namespace rcfd {

Bc::Bc(const BcConfig& cfg, uint64_t seed) : rng_(seed), actor_("actor", cfg.obs_dim, cfg.act_dim, cfg.hidden) {
  actor_.init(rng_);
  actor_.collect(params_);
  opt_ = Adam(params_, AdamConfig{cfg.lr});
}

std::map<std::string, double> Bc::update(const Batch& b) {
  TapeF& t = tape_;
  t.reset();
  // L = mean over batch of ||pi(s) - a||^2 (sum over action dimensions)
  Var loss = t.mean(t.colwise_sum(t.square(t.sub(actor_.forward(t, t.constant(b.obs)), t.constant(b.act)))));
  t.backward(loss);
  opt_.step();
  ++steps_;
  return {{"actor", t.scalar(loss)}};
}

std::map<std::string, double> IqlAlgorithm::update(const Batch& b) {
  const IqlLosses l = iql_.update(b);
  return {{"value", l.value}, {"q", l.q}, {"actor", l.actor}, {"mean_adv", l.mean_adv}};
}

ParamList IqlAlgorithm::actor_params() {
  ParamList p;
  iql_.actor().collect(p);
  return p;
}

}  // namespace rcfd
