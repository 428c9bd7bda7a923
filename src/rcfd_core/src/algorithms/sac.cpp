// rcfd_core: SAC update.
#include "rcfd_core/algorithms/sac.h"

#include <cmath>

namespace rcfd {

Sac::Sac(const SacConfig& cfg, uint64_t seed)
    : cfg_(cfg),
      rng_(seed),
      actor_(cfg.obs_dim, cfg.act_dim, cfg.hidden, cfg.lr, cfg.alpha_lr > 0 ? cfg.alpha_lr : cfg.lr, cfg.target_entropy,
             cfg.init_log_alpha, rng_),
      critics_(cfg.obs_dim, cfg.act_dim, cfg.hidden, 2) {
  if (cfg_.target_entropy == 0.0) cfg_.target_entropy = -static_cast<double>(cfg.act_dim);
  critics_.init(rng_, cfg.critic_lr > 0 ? cfg.critic_lr : cfg.lr);
}

ParamList Sac::params() { return soft_actor_critic_state(actor_, critics_); }

SacLosses Sac::update(const Batch& b) {
  const Eigen::Index B = b.size();
  if (b.obs.rows() != cfg_.obs_dim || b.act.rows() != cfg_.act_dim || b.next_obs.cols() != B || b.rew.size() != B)
    shape_error("SAC batch",
                "obs " + std::to_string(cfg_.obs_dim) + " x B, act " + std::to_string(cfg_.act_dim) + " x B",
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
    Var q_next = t.quantile(critics_.q_target.forward(t, t.concat_rows({next_obs, s2.action}), /*frozen=*/true), 0.0f);
    y_.resize(1, B);
    y_.array() = b.rew.array() + static_cast<Real>(cfg_.gamma) * (Real(1) - b.done.array()) *
                                     (t.value(q_next).array() - alpha * t.value(s2.log_prob).array());
  }
  // critics: L_Q = mean over members and batch of (Q_i(s, a) - y)^2
  Var sa = t.concat_rows({obs, act});
  Var loss_q = t.mean(t.square(t.sub(critics_.q.forward(t, sa), t.constant(y_))));
  // actor: L_pi = mean(alpha log pi(a|s) - min_i Q_i(s, a)), a ~ pi(s); critics frozen here
  auto s1 = actor_.sample(t, obs, t.constant(eps_));
  Var q_pi = t.quantile(critics_.q.forward(t, t.concat_rows({obs, s1.action}), /*frozen=*/true), 0.0f);
  Var loss_pi = t.mean(t.sub(t.scale(s1.log_prob, alpha), q_pi));
  t.backward(t.add(loss_q, loss_pi));
  const double mean_logp = t.value(s1.log_prob).mean();
  critics_.opt.step();
  actor_.step(mean_logp);  // actor, then temperature
  critics_.polyak(cfg_.tau);
  SacLosses l;
  l.q = t.scalar(loss_q);
  l.actor = t.scalar(loss_pi);
  l.alpha = -static_cast<double>(actor_.log_alpha().value(0, 0)) * (mean_logp + cfg_.target_entropy);
  l.entropy = -mean_logp;
  return l;
}

void Sac::act(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action) const { actor_.act(obs, action); }

void Sac::sample_action(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action) {
  actor_.sample_action(obs, action, rng_);
}

}  // namespace rcfd
