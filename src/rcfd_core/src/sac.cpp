// rcfd_core: SAC update.
#include "rcfd_core/sac.h"

#include <cmath>

namespace rcfd {

Sac::Sac(const SacConfig& cfg, uint64_t seed)
    : cfg_(cfg), rng_(seed),
      actor_("actor", cfg.obs_dim, cfg.act_dim, cfg.hidden),
      q_("q", MlpConfig{cfg.obs_dim + cfg.act_dim, cfg.hidden, 1, Activation::kRelu, Activation::kNone, false, 2}),
      q_target_("q_target", q_.config()),
      log_alpha_("log_alpha", 1, 1) {
  if (cfg.obs_dim <= 0 || cfg.act_dim <= 0) throw std::invalid_argument("SAC: obs_dim and act_dim must be positive");
  if (cfg_.target_entropy == 0.0) cfg_.target_entropy = -static_cast<double>(cfg.act_dim);
  actor_.init(rng_);
  q_.init(rng_);
  actor_.collect(actor_params_);
  q_.collect(q_params_);
  q_target_.collect(q_target_params_);
  hard_update(q_target_params_, q_params_);
  log_alpha_.value(0, 0) = static_cast<Real>(cfg.init_log_alpha);
  const AdamConfig adam{cfg.lr};
  q_opt_ = Adam(q_params_, adam);
  actor_opt_ = Adam(actor_params_, adam);
  alpha_opt_ = Adam({&log_alpha_}, adam);
  out_buf_.resize(2 * cfg.act_dim);
}

double Sac::alpha() const { return std::exp(static_cast<double>(log_alpha_.value(0, 0))); }

ParamList Sac::actor_params() { return actor_params_; }

ParamList Sac::params() {
  ParamList all = actor_params_;
  all.insert(all.end(), q_params_.begin(), q_params_.end());
  all.insert(all.end(), q_target_params_.begin(), q_target_params_.end());
  all.push_back(&log_alpha_);
  return all;
}

SacLosses Sac::update(const Batch& b) {
  const Eigen::Index B = b.size();
  if (b.obs.rows() != cfg_.obs_dim || b.act.rows() != cfg_.act_dim || b.next_obs.cols() != B || b.rew.size() != B)
    shape_error("SAC batch", "obs " + std::to_string(cfg_.obs_dim) + " x B, act " + std::to_string(cfg_.act_dim) + " x B",
                b.obs.rows(), b.obs.cols());
  TapeF& t = tape_;
  t.reset();
  eps_next_.resize(cfg_.act_dim, B);
  eps_.resize(cfg_.act_dim, B);
  rng_.fill_normal(eps_next_);
  rng_.fill_normal(eps_);
  const auto alpha = static_cast<Real>(this->alpha());
  Var obs = t.constant(b.obs), act = t.constant(b.act), next_obs = t.constant(b.next_obs);

  // td target: y = r + gamma (1 - d) (min_i Q_target_i(s', a') - alpha log pi(a'|s')), a' ~ pi(s')
  {
    auto s2 = actor_.sample(t, next_obs, t.constant(eps_next_), /*frozen=*/true);
    Var q_next = t.quantile(q_target_.forward(t, t.concat_rows({next_obs, s2.action}), /*frozen=*/true), 0.0f);
    y_.resize(1, B);
    y_.array() = b.rew.array() + static_cast<Real>(cfg_.gamma) * (Real(1) - b.done.array()) *
                                     (t.value(q_next).array() - alpha * t.value(s2.log_prob).array());
  }
  // critics: L_Q = mean over members and batch of (Q_i(s, a) - y)^2
  Var sa = t.concat_rows({obs, act});
  Var loss_q = t.mean(t.square(t.sub(q_.forward(t, sa), t.constant(y_))));
  // actor: L_pi = mean(alpha log pi(a|s) - min_i Q_i(s, a)), a ~ pi(s); critics frozen here
  auto s1 = actor_.sample(t, obs, t.constant(eps_));
  Var q_pi = t.quantile(q_.forward(t, t.concat_rows({obs, s1.action}), /*frozen=*/true), 0.0f);
  Var loss_pi = t.mean(t.sub(t.scale(s1.log_prob, alpha), q_pi));
  t.backward(t.add(loss_q, loss_pi));
  const double mean_logp = t.value(s1.log_prob).mean();
  q_opt_.step();
  actor_opt_.step();
  // temperature: L_alpha = -log_alpha (log pi + target_entropy); d/d log_alpha = -(mean log pi + H)
  log_alpha_.grad(0, 0) = static_cast<Real>(-(mean_logp + cfg_.target_entropy));
  alpha_opt_.step();
  polyak_update(q_target_params_, q_params_, cfg_.tau);
  SacLosses l;
  l.q = t.scalar(loss_q);
  l.actor = t.scalar(loss_pi);
  l.alpha = -static_cast<double>(log_alpha_.value(0, 0)) * (mean_logp + cfg_.target_entropy);
  l.entropy = -mean_logp;
  return l;
}

void Sac::act(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action) const {
  actor_.mlp().infer(obs, out_buf_);
  action = out_buf_.head(cfg_.act_dim).array().tanh().matrix();
}

void Sac::sample_action(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action) {
  act(obs, action);  // fills out_buf_ with mean and log-std
  for (int i = 0; i < cfg_.act_dim; ++i) {
    const float ls = std::clamp(out_buf_(cfg_.act_dim + i), -20.0f, 2.0f);
    action(i) = std::tanh(out_buf_(i) + std::exp(ls) * static_cast<float>(rng_.normal()));
  }
}

}  // namespace rcfd
