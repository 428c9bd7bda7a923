// rcfd_core: CQL update.
#include "rcfd_core/algorithms/cql.h"

#include <cmath>

namespace rcfd {

Cql::Cql(const CqlConfig& cfg, uint64_t seed)
    : OfflineSoftActorCritic({cfg.obs_dim, cfg.act_dim, cfg.hidden, 2, cfg.actor_lr, cfg.alpha_lr, cfg.target_entropy},
                             seed),
      cfg_(cfg) {
  if (cfg.n_actions < 1) throw std::invalid_argument("CQL: n_actions must be >= 1");
  critics_.init(rng_, cfg.critic_lr);
}

std::map<std::string, double> Cql::update(const Batch& b) {
  const Eigen::Index B = b.size();
  const int ad = cfg_.act_dim, n = cfg_.n_actions;
  TapeF& t = tape_;
  t.reset();
  const auto alpha = static_cast<Real>(actor_.alpha());
  eps_next_.resize(ad, B);
  eps_.resize(ad, B);
  rng_.fill_normal(eps_next_);
  rng_.fill_normal(eps_);
  Var obs = t.constant(b.obs), act = t.constant(b.act), next_obs = t.constant(b.next_obs);

  // td target: y = r + gamma (1 - d) (min_i Q_target_i(s', a')), a' ~ pi(s') (no entropy backup)
  auto s2 = actor_.sample(t, next_obs, t.constant(eps_next_), true);
  Var q_next = t.quantile(critics_.q_target.forward(t, t.concat_rows({next_obs, s2.action}), true), 0.0f);
  y_.resize(1, B);
  y_.array() = b.rew.array() + static_cast<Real>(cfg_.gamma) * (Real(1) - b.done.array()) * t.value(q_next).array();
  Var q_data = critics_.q.forward(t, t.concat_rows({obs, act}));
  Var loss_td = t.scale(t.mean(t.square(t.sub(q_data, t.constant(y_)))), Real(2));  // sum over the 2 critics

  // conservative term: n actions from each of U(-1, 1), pi(.|s), pi(.|s'), all evaluated at s;
  // repeated copies are laid out as columns r * B + j (copy r of sample j)
  obs_rep_.resize(b.obs.rows(), n * B);
  next_rep_.resize(b.obs.rows(), n * B);
  for (int r = 0; r < n; ++r) {
    obs_rep_.middleCols(r * B, B) = b.obs;
    next_rep_.middleCols(r * B, B) = b.next_obs;
  }
  a_rand_.resize(ad, n * B);
  eps_cur_.resize(ad, n * B);
  eps_nxt_.resize(ad, n * B);
  rng_.fill_uniform(a_rand_, -1, 1);
  rng_.fill_normal(eps_cur_);
  rng_.fill_normal(eps_nxt_);
  Var obs_r = t.constant(obs_rep_);
  auto cur = actor_.sample(t, obs_r, t.constant(eps_cur_), true);
  auto nxt = actor_.sample(t, t.constant(next_rep_), t.constant(eps_nxt_), true);
  Var q_rand = critics_.q.forward(t, t.concat_rows({obs_r, t.constant(a_rand_)}));
  Var q_cur = critics_.q.forward(t, t.concat_rows({obs_r, cur.action}));
  Var q_nxt = critics_.q.forward(t, t.concat_rows({obs_r, nxt.action}));
  const Real log_uniform = static_cast<Real>(ad * std::log(0.5));  // density of U(-1, 1)^ad
  const auto inv_temp = static_cast<Real>(1.0 / cfg_.temperature);
  Var cql_total;
  for (int k = 0; k < 2; ++k) {
    // (3n) x B matrix of importance-weighted values for critic k
    std::vector<Var> rows;
    rows.reserve(static_cast<size_t>(3 * n));
    for (int r = 0; r < n; ++r)
      rows.push_back(t.add_scalar(t.slice_cols(t.slice_rows(q_rand, k, 1), r * B, B), -log_uniform));
    for (int r = 0; r < n; ++r)
      rows.push_back(t.sub(t.slice_cols(t.slice_rows(q_cur, k, 1), r * B, B), t.slice_cols(cur.log_prob, r * B, B)));
    for (int r = 0; r < n; ++r)
      rows.push_back(t.sub(t.slice_cols(t.slice_rows(q_nxt, k, 1), r * B, B), t.slice_cols(nxt.log_prob, r * B, B)));
    // temp * logsumexp(values / temp) - Q_k(s, a_data)
    Var lse = t.scale(t.logsumexp(t.scale(t.concat_rows(rows), inv_temp)), static_cast<Real>(cfg_.temperature));
    Var diff = t.mean(t.sub(lse, t.slice_rows(q_data, k, 1)));
    cql_total = k == 0 ? diff : t.add(cql_total, diff);
  }
  Var loss_cql = t.scale(cql_total, static_cast<Real>(cfg_.cql_alpha));

  // actor: mean(alpha log pi - min_i Q_i(s, pi(s))), critics frozen
  auto s1 = actor_.sample(t, obs, t.constant(eps_));
  Var q_pi = t.quantile(critics_.q.forward(t, t.concat_rows({obs, s1.action}), true), 0.0f);
  Var loss_pi = t.mean(t.sub(t.scale(s1.log_prob, alpha), q_pi));
  t.backward(t.add(t.add(loss_td, loss_cql), loss_pi));
  const double mean_logp = t.value(s1.log_prob).mean();
  critics_.opt.step();
  actor_.step(mean_logp);  // actor, then temperature
  critics_.polyak(cfg_.tau);
  ++steps_;
  return {{"q", t.scalar(loss_td) / 2},
          {"cql", t.scalar(loss_cql)},
          {"actor", t.scalar(loss_pi)},
          {"alpha", actor_.alpha()}};
}

MatF Cql::q_values(const MatF& obs, const MatF& act) {
  TapeF t;
  return t.value(t.quantile(critics_.q.forward(t, t.concat_rows({t.constant(obs), t.constant(act)}), true), 0.0f));
}

}  // namespace rcfd
