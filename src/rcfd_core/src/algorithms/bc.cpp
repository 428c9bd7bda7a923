// rcfd_core: behaviour cloning.
#include "rcfd_core/algorithms/bc.h"

namespace rcfd {

Bc::Bc(const BcConfig& cfg, uint64_t seed)
    : rng_(seed), hidden_(cfg.hidden), actor_("actor", cfg.obs_dim, cfg.act_dim, cfg.hidden) {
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

}  // namespace rcfd
