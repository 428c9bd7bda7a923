// rcfd_core: the soft actor shared by SAC, CQL and EDAC.
#include "rcfd_core/algorithms/soft_actor.h"

#include <algorithm>
#include <cmath>

namespace rcfd {

SoftActor::SoftActor(int obs_dim, int act_dim, const std::vector<int>& hidden, double actor_lr, double alpha_lr,
                     double target_entropy, double init_log_alpha, Rng& rng)
    : policy_("actor", obs_dim, act_dim, hidden),
      log_alpha_("log_alpha", 1, 1),
      target_entropy_(target_entropy == 0.0 ? -static_cast<double>(act_dim) : target_entropy),
      act_dim_(act_dim) {
  policy_.init(rng);
  policy_.collect(params_);
  log_alpha_.value(0, 0) = static_cast<Real>(init_log_alpha);
  actor_opt_ = Adam(params_, AdamConfig{actor_lr});
  alpha_opt_ = Adam({&log_alpha_}, AdamConfig{alpha_lr});
  out_.resize(2 * act_dim);
}

double SoftActor::alpha() const { return std::exp(static_cast<double>(log_alpha_.value(0, 0))); }

void SoftActor::act(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action) const {
  policy_.mlp().infer(obs, out_);
  action = out_.head(act_dim_).array().tanh().matrix();
}

void SoftActor::sample_action(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action, Rng& rng) {
  policy_.mlp().infer(obs, out_);
  for (int i = 0; i < act_dim_; ++i) {
    const float ls = std::clamp(out_(act_dim_ + i), -20.0f, 2.0f);
    action(i) = std::tanh(out_(i) + std::exp(ls) * static_cast<float>(rng.normal()));
  }
}

void SoftActor::step(double mean_log_prob) {
  actor_opt_.step();
  // d/d log_alpha of -log_alpha (log pi + H) = -(mean log pi + H)
  log_alpha_.grad(0, 0) = static_cast<Real>(-(mean_log_prob + target_entropy_));
  alpha_opt_.step();
}

}  // namespace rcfd
