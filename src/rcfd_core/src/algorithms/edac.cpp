// rcfd_core: EDAC update.
#include "rcfd_core/algorithms/edac.h"

#include <cmath>
#include <nlohmann/json.hpp>

#include "rcfd_core/data/bundle.h"

namespace rcfd {

Edac::Edac(const EdacConfig& cfg, uint64_t seed)
    : OfflineSoftActorCritic(
          {cfg.obs_dim, cfg.act_dim, cfg.hidden, cfg.num_critics, cfg.lr, cfg.lr, cfg.target_entropy}, seed),
      cfg_(cfg) {
  if (cfg.num_critics < 2) throw std::invalid_argument("EDAC: num_critics must be >= 2");
  if (cfg.hidden.empty()) throw std::invalid_argument("EDAC: the critics need at least one hidden layer (hidden)");
  critics_.init(rng_, cfg.lr, /*edac_init=*/true);
}

// g_k = d Q_k / d a for every critic k, as tape ops on the weights: going down the layers,
// g <- relu'(pre_l) . (W_{l+1}^T g), ending with the action columns of the first weight.
Var Edac::action_gradients(TapeF& t, const std::vector<Var>& pre) {
  // d q_k / d a for every critic k at once: W_last_k^T, then back through each layer's ReLU and
  // W_l^T, member by member inside one record per layer (Tape::members_matmul_tn)
  const int N = cfg_.num_critics, od = cfg_.obs_dim, ad = cfg_.act_dim;
  const size_t L = critics_.q.num_layers();
  masks_.resize(pre.size());
  for (size_t l = 0; l < pre.size(); ++l) masks_[l] = (t.value(pre[l]).array() > 0).cast<Real>().matrix();
  const Eigen::Index B = t.value(pre.front()).cols();
  if (ones_.rows() != N || ones_.cols() != B) ones_ = MatF::Ones(N, B);
  // member k's block: W_last_k^T (a column) over the batch, (N*h) x B
  Var g = t.members_matmul_tn(t.param(critics_.q.layer(L - 1).weight), t.constant(ones_), N);
  for (size_t l = L - 1; l-- > 0;) {
    g = t.mul(t.constant(masks_[l]), g);  // through the ReLU
    Var w = t.param(critics_.q.layer(l).weight);
    if (l == 0) w = t.slice_cols(w, od, ad);  // the action columns only
    g = t.members_matmul_tn(w, g, N);
  }
  return g;  // (N*ad) x B
}

std::map<std::string, double> Edac::update(const Batch& b) {
  const Eigen::Index B = b.size();
  const int N = cfg_.num_critics, ad = cfg_.act_dim;
  TapeF& t = tape_;
  t.reset();
  eps_next_.resize(ad, B);
  eps_.resize(ad, B);
  rng_.fill_normal(eps_next_);
  rng_.fill_normal(eps_);
  const auto alpha = static_cast<Real>(actor_.alpha());
  Var obs = t.constant(b.obs), act = t.constant(b.act), next_obs = t.constant(b.next_obs);

  // target: y = r + gamma (1 - d) (min_i Q_target_i(s', a') - alpha log pi(a'|s'))
  auto s2 = actor_.sample(t, next_obs, t.constant(eps_next_), /*frozen=*/true);
  Var q_next = t.quantile(critics_.q_target.forward(t, t.concat_rows({next_obs, s2.action}), true), 0.0f);
  y_.resize(1, B);
  y_.array() = b.rew.array() + static_cast<Real>(cfg_.gamma) * (Real(1) - b.done.array()) *
                                   (t.value(q_next).array() - alpha * t.value(s2.log_prob).array());
  // critics: sum_i mean_batch (Q_i - y)^2 + eta * diversity
  Var sa = t.concat_rows({obs, act});
  std::vector<Var> pre;
  Var q_data = critics_.q.forward(t, sa, false, &pre);
  Var loss_q = t.scale(t.mean(t.square(t.sub(q_data, t.constant(y_)))), static_cast<Real>(N));
  Var g = action_gradients(t, pre);
  Var sum_g = t.l2_normalize(t.slice_rows(g, 0, ad), Real(1e-10));
  for (int k = 1; k < N; ++k) sum_g = t.add(sum_g, t.l2_normalize(t.slice_rows(g, k * ad, ad), Real(1e-10)));
  // sum_{i != j} <g_i, g_j> = ||sum_i g_i||^2 - N for unit vectors
  Var div = t.scale(t.add_scalar(t.mean(t.colwise_sum(t.square(sum_g))), -static_cast<Real>(N)),
                    static_cast<Real>(1.0 / (N - 1)));
  Var loss_critic = t.add(loss_q, t.scale(div, static_cast<Real>(cfg_.eta)));
  // actor: mean(alpha log pi - min_i Q_i(s, pi(s))), critics frozen
  auto s1 = actor_.sample(t, obs, t.constant(eps_));
  Var q_pi = t.quantile(critics_.q.forward(t, t.concat_rows({obs, s1.action}), true), 0.0f);
  Var loss_pi = t.mean(t.sub(t.scale(s1.log_prob, alpha), q_pi));
  t.backward(t.add(loss_critic, loss_pi));
  const double mean_logp = t.value(s1.log_prob).mean();
  critics_.opt.step();
  actor_.step(mean_logp);  // actor, then temperature
  critics_.polyak(cfg_.tau);
  ++steps_;
  return {{"q", t.scalar(loss_q) / N},
          {"diversity", t.scalar(div)},
          {"actor", t.scalar(loss_pi)},
          {"alpha", actor_.alpha()},
          {"entropy", -mean_logp}};
}

double Edac::diversity(const MatF& obs, const MatF& act, bool backward) {
  TapeF t;
  const int N = cfg_.num_critics, ad = cfg_.act_dim;
  Var sa = t.concat_rows({t.constant(obs), t.constant(act)});
  std::vector<Var> pre;
  critics_.q.forward(t, sa, false, &pre);
  Var g = action_gradients(t, pre);
  Var sum_g = t.l2_normalize(t.slice_rows(g, 0, ad), Real(1e-10));
  for (int k = 1; k < N; ++k) sum_g = t.add(sum_g, t.l2_normalize(t.slice_rows(g, k * ad, ad), Real(1e-10)));
  Var div = t.scale(t.add_scalar(t.mean(t.colwise_sum(t.square(sum_g))), -static_cast<Real>(N)),
                    static_cast<Real>(1.0 / (N - 1)));
  if (backward) t.backward(div);
  return t.scalar(div);
}

std::unique_ptr<Edac> load_edac(const std::string& path) {
  const Bundle b = Bundle::load(path);
  if (b.meta("rcfd.algo") != "edac" || !b.has_meta("rcfd.num_critics"))
    throw std::runtime_error("model bundle " + path + ": not an EDAC bundle with critics (algo '" +
                             b.meta("rcfd.algo") + "'); train one with rcfd train --algo edac");
  EdacConfig c;
  c.obs_dim = static_cast<int>(nlohmann::json::parse(b.meta("rcfd.obs_names")).size());
  c.act_dim = static_cast<int>(nlohmann::json::parse(b.meta("rcfd.act_names")).size());
  c.hidden = nlohmann::json::parse(b.meta("rcfd.hidden")).get<std::vector<int>>();
  c.num_critics = std::stoi(b.meta("rcfd.num_critics"));
  auto e = std::make_unique<Edac>(c, 0);
  ParamList p = e->actor_params();
  e->critics().collect(p);
  b.get(p);
  return e;
}

Bundle Edac::make_bundle(const PolicyMeta& meta, const std::map<std::string, std::string>& extra) {
  ParamList p = actor_params();
  critics_.q.collect(p);
  auto m = extra;
  m["rcfd.num_critics"] = std::to_string(cfg_.num_critics);
  return make_policy_bundle(meta, p, m);
}

}  // namespace rcfd
