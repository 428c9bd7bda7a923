// rcfd_core: GCAN diagnosis and repair (see gcan.h).
#include "rcfd_core/rcfd/gcan.h"
#include "rcfd_core/autodiff/seed.h"

#include "rcfd_core/data/bundle.h"

#include <Eigen/Cholesky>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cmath>
#include <limits>
#include <random>
#include <set>
#include <stdexcept>

namespace rcfd {

namespace {
constexpr float kFeatClip = 10.0f;

float quantile_of(std::vector<float> v, double q) {
  if (v.empty()) return 0.0f;
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(lo + 1, v.size() - 1);
  const double w = pos - static_cast<double>(lo);
  return static_cast<float>((1 - w) * v[lo] + w * v[hi]);
}

// inverse standard normal CDF (Acklam's rational approximation, |error| < 1.2e-9)
double normal_quantile(double p) {
  static const double a[] = {-3.969683028665376e+01, 2.209460984245205e+02, -2.759285104469687e+02,
                             1.383577518672690e+02, -3.066479806614716e+01, 2.506628277459239e+00};
  static const double b[] = {-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
                             6.680131188771972e+01, -1.328068155288572e+01};
  static const double c[] = {-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
                             -2.549732539343734e+00, 4.374664141464968e+00, 2.938163982698783e+00};
  static const double d[] = {7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00,
                             3.754408661907416e+00};
  const double pl = 0.02425;
  if (p < pl) {
    const double q = std::sqrt(-2 * std::log(p));
    return (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
           ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1);
  }
  if (p > 1 - pl) return -normal_quantile(1 - p);
  const double q = p - 0.5, r = q * q;
  return (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
         (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1);
}

std::string joint_of(const std::string& name) { return name.substr(0, name.find('/')); }
}  // namespace

Gcan::Gcan(const GcanConfig& cfg, int obs_dim, int act_dim, const std::vector<std::string>& obs_names, uint64_t seed)
    : cfg_(cfg), obs_dim_(obs_dim), act_dim_(act_dim), n_(obs_dim + act_dim + 1), obs_names_(obs_names) {
  if (obs_dim <= 0 || act_dim <= 0) throw std::invalid_argument("GCAN: obs_dim and act_dim must be positive");
  if (cfg.window < 2) throw std::invalid_argument("GCAN: window must be at least 2 (now and one previous step)");
  if (cfg.embed < 1 || cfg.heads < 1 || cfg.key_dim < 1 || cfg.hidden < 1)
    throw std::invalid_argument("GCAN: embed, heads, key_dim and hidden must be positive");
  if (!obs_names.empty() && static_cast<int>(obs_names.size()) != obs_dim)
    throw std::invalid_argument("GCAN: " + std::to_string(obs_names.size()) + " observation names for " +
                                std::to_string(obs_dim) + " dimensions");
  build(seed);
}

void Gcan::build(uint64_t seed) {
  const int d = cfg_.embed, w = cfg_.window, hk = cfg_.heads * cfg_.key_dim;
  id_ = ParamF("gcan.identity", d, n_);
  ws_ = ParamF("gcan.sender.weight", d, w + 1);
  bs_ = ParamF("gcan.sender.bias", d, 1);
  wr_ = ParamF("gcan.receiver.weight", d, w - 1);
  br_ = ParamF("gcan.receiver.bias", d, 1);
  wq_ = ParamF("gcan.query.weight", hk, d);
  wk_ = ParamF("gcan.key.weight", hk, d);
  wv_ = ParamF("gcan.value.weight", d, d);
  theta_ = ParamF("gcan.adjacency_logits", n_, n_);
  out_ = Mlp("gcan.out", MlpConfig{2 * d, {cfg_.hidden}, 1, Activation::kRelu, Activation::kNone, false, 1});
  Rng rng(derive_seed(seed, SeedPurpose::kGcanModel));
  auto uni = [&](ParamF& p, double fan_in) {
    const double bound = 1.0 / std::sqrt(fan_in);
    rng.fill_uniform(p.value, -bound, bound);
  };
  uni(id_, 1.0 * d);
  uni(ws_, w + 1);
  uni(bs_, w + 1);
  uni(wr_, w - 1);
  uni(br_, w - 1);
  uni(wq_, d);
  uni(wk_, d);
  uni(wv_, d);
  out_.init(rng);
  // priors: position and velocity of the same joint, and neighbouring observation components
  prior_a = MatF::Ones(n_, n_);
  prior_b = MatF::Ones(n_, n_);
  auto confident = [&](int i, int j) {
    prior_a(i, j) = prior_a(j, i) = static_cast<float>(cfg_.prior_alpha);
    prior_b(i, j) = prior_b(j, i) = static_cast<float>(cfg_.prior_beta);
  };
  for (int i = 0; i + 1 < obs_dim_; ++i) confident(i, i + 1);
  for (int i = 0; i < static_cast<int>(obs_names_.size()); ++i)
    for (int j = i + 1; j < static_cast<int>(obs_names_.size()); ++j)
      if (joint_of(obs_names_[i]) == joint_of(obs_names_[j])) confident(i, j);
  // A0_ij ~ Beta(alpha, beta) through two Gamma draws, stored as logits
  for (int i = 0; i < n_; ++i)
    for (int j = 0; j < n_; ++j) {
      std::gamma_distribution<double> ga(prior_a(i, j), 1.0), gb(prior_b(i, j), 1.0);
      const double x = ga(rng.engine()), y = gb(rng.engine());
      const double a0 = std::clamp(x / (x + y), 0.05, 0.95);
      theta_.value(i, j) = static_cast<float>(std::log(a0 / (1 - a0)));
    }
  prior_am1_ = prior_a.array() - 1.0f;
  prior_bm1_ = prior_b.array() - 1.0f;
  eye_ = MatF::Identity(n_, n_);
  scale_mean = VecF::Zero(n_);
  scale_std = VecF::Ones(n_);
  edge_mean = MatF::Zero(n_, n_);
  stats.assign(static_cast<size_t>(n_), GcanChannelStats{});
}

void Gcan::freeze() {
  queries_ = wq_.value * id_.value;
  prior_edges_ = (1.0f / (1.0f + (-theta_.value.array()).exp())).matrix();
  frozen_ = true;
}

ParamList Gcan::params() {
  frozen_ = false;
  ParamList p = {&id_, &ws_, &bs_, &wr_, &br_, &wq_, &wk_, &wv_, &theta_};
  out_.collect(p);
  return p;
}

MatF Gcan::edge_mask() const {
  MatF m = MatF::Ones(n_, n_);
  m.diagonal().setZero();
  m.col(n_ - 1).setZero();
  return m;
}

Var Gcan::loss(TapeF& t, const MatF& X, const MatF& target, const MatF& mask, Var* pred_out,
               std::map<std::string, Var>* parts) {
  const Eigen::Index C = X.cols();
  if (X.rows() != cfg_.window + 1 || C % n_ != 0)
    shape_error("GCAN features", std::to_string(cfg_.window + 1) + " x (B*" + std::to_string(n_) + ")", X.rows(), C);
  if (target.rows() != 1 || target.cols() != C) shape_error("GCAN target", shape_str(1, C), target.rows(), target.cols());
  if (mask.rows() != n_ || mask.cols() != C) shape_error("GCAN mask", shape_str(n_, C), mask.rows(), mask.cols());
  if (tile_.cols() != C) {
    tile_.setZero(n_, C);
    for (Eigen::Index c = 0; c < C; ++c) tile_(c % n_, c) = 1.0f;
  }
  const int dk = cfg_.key_dim;
  Var T = t.constant(tile_);
  Var id = t.param(id_);
  Var idt = t.matmul(id, T);
  Var x = t.constant(X);
  Var h = t.relu(t.add(t.linear(t.param(ws_), x, t.param(bs_)), idt));
  Var p = t.relu(t.add(t.linear(t.param(wr_), t.slice_rows(x, 1, cfg_.window - 1), t.param(br_)), idt));
  Var q = t.matmul(t.param(wq_), id);
  Var k = t.matmul(t.param(wk_), h);
  Var e{};
  for (int hh = 0; hh < cfg_.heads; ++hh) {
    Var s = t.sigmoid(t.scale(t.matmul(t.transpose(t.slice_rows(q, hh * dk, dk)), t.slice_rows(k, hh * dk, dk)),
                              static_cast<Real>(1.0 / std::sqrt(static_cast<double>(dk)))));
    e = hh == 0 ? s : t.add(e, s);
  }
  if (cfg_.heads > 1) e = t.scale(e, static_cast<Real>(1.0 / cfg_.heads));
  Var a0 = t.sigmoid(t.param(theta_));
  Var a = t.mul(t.mul(t.matmul(a0, T), e), t.constant(mask));
  Var z = t.graph_aggregate(t.matmul(t.param(wv_), h), a, n_);
  Var pred = out_.forward(t, t.concat_rows({z, p}));
  Var lp = t.mean(t.smooth_l1(t.sub(pred, t.constant(target)), Real(1)));
  const auto m = static_cast<Real>(n_);
  Var dag = t.add_scalar(t.trace(t.matpow(t.add(t.constant(eye_), t.scale(t.square(a0), Real(1) / m)), n_)), -m);
  Var sparse = t.mean(a0);
  Var prior = t.scale(t.mean(t.add(t.mul(t.constant(prior_am1_), t.log(t.add_scalar(a0, Real(1e-6)))),
                                   t.mul(t.constant(prior_bm1_), t.log(t.add_scalar(t.scale(a0, Real(-1)), Real(1 + 1e-6)))))),
                      Real(-1));
  Var total = t.add(lp, t.add(t.scale(dag, static_cast<Real>(cfg_.lambda_dag)),
                              t.add(t.scale(sparse, static_cast<Real>(cfg_.lambda_sparse)),
                                    t.scale(prior, static_cast<Real>(cfg_.lambda_prior)))));
  if (pred_out) *pred_out = pred;
  if (parts) {
    (*parts)["gcan_pred"] = lp;
    (*parts)["gcan_dag"] = dag;
    (*parts)["gcan_sparse"] = sparse;
    (*parts)["gcan_prior"] = prior;
  }
  return total;
}

void Gcan::predict(const MatF& feats, const MatF& mask, GcanWorkspace& w) const {
  const int d = cfg_.embed, dk = cfg_.key_dim, H = cfg_.heads;
  if (feats.rows() != cfg_.window + 1 || feats.cols() != n_)
    shape_error("GCAN::predict features", shape_str(cfg_.window + 1, n_), feats.rows(), feats.cols());
  w.h.resize(d, n_);
  w.h.noalias() = ws_.value * feats;
  w.h.colwise() += bs_.value.col(0);
  w.h = (w.h + id_.value).cwiseMax(0.0f);
  w.p.resize(d, n_);
  w.p.noalias() = wr_.value * feats.middleRows(1, cfg_.window - 1);
  w.p.colwise() += br_.value.col(0);
  w.p = (w.p + id_.value).cwiseMax(0.0f);
  if (!frozen_) {
    w.id_plus.resize(H * dk, n_);
    w.id_plus.noalias() = wq_.value * id_.value;  // queries
  }
  const MatF& queries = frozen_ ? queries_ : w.id_plus;
  w.k.resize(H * dk, n_);
  w.k.noalias() = wk_.value * w.h;
  w.e.setZero(n_, n_);
  const float inv = 1.0f / std::sqrt(static_cast<float>(dk));
  for (int hh = 0; hh < H; ++hh) {
    w.a.resize(n_, n_);
    w.a.noalias() = queries.middleRows(hh * dk, dk).transpose() * w.k.middleRows(hh * dk, dk);
    w.e.array() += 1.0f / (1.0f + (-inv * w.a.array()).exp());
  }
  w.e /= static_cast<float>(H);
  if (frozen_)
    w.a = prior_edges_.array() * w.e.array() * mask.array();
  else
    w.a = (1.0f / (1.0f + (-theta_.value.array()).exp())) * w.e.array() * mask.array();
  w.v.resize(d, n_);
  w.v.noalias() = wv_.value * w.h;
  w.zp.resize(2 * d, n_);
  w.zp.topRows(d).noalias() = w.v * w.a.transpose();
  w.zp.bottomRows(d) = w.p;
  const Linear &l1 = const_cast<Mlp&>(out_).layer(0), &l2 = const_cast<Mlp&>(out_).layer(1);
  w.hid.resize(cfg_.hidden, n_);
  w.hid.noalias() = l1.weight.value * w.zp;
  w.hid.colwise() += l1.bias.value.col(0);
  w.hid = w.hid.cwiseMax(0.0f);
  w.pred.resize(n_);
  w.pred.transpose().noalias() = l2.weight.value * w.hid;  // (1 x hidden)(hidden x n), no temporary
  w.pred.array() += l2.bias.value(0, 0);
  // deviation of each channel's outgoing edges (column j, i != j) from the clean mean
  w.dev.resize(n_);
  for (int j = 0; j < n_; ++j) {
    float s = 0;
    for (int i = 0; i < n_; ++i)
      if (i != j) s += std::abs(w.e(i, j) - edge_mean(i, j));
    w.dev(j) = s / static_cast<float>(n_ - 1);
  }
}

void Gcan::save(Bundle& b) const {
  b.put(const_cast<Gcan*>(this)->params());
  b.tensors["gcan.scale_mean"] = scale_mean;
  b.tensors["gcan.scale_std"] = scale_std;
  b.tensors["gcan.edge_mean"] = edge_mean;
  b.tensors["gcan.prior_alpha"] = prior_a;
  b.tensors["gcan.prior_beta"] = prior_b;
  MatF st(7, n_);
  for (int j = 0; j < n_; ++j) {
    const auto& s = stats[static_cast<size_t>(j)];
    st.col(j) << s.err_median, s.err_iqr, s.edge_median, s.edge_iqr, s.threshold, s.low, s.alpha;
  }
  b.tensors["gcan.channel_stats"] = st;
  MatF gt(3, 1);
  gt << group_threshold[0], group_threshold[1], group_threshold[2];
  b.tensors["gcan.group_thresholds"] = gt;
  nlohmann::json c = {{"window", cfg_.window},       {"embed", cfg_.embed},         {"heads", cfg_.heads},
                      {"key_dim", cfg_.key_dim},     {"hidden", cfg_.hidden},       {"obs_dim", obs_dim_},
                      {"act_dim", act_dim_},         {"edge_weight", cfg_.edge_weight},
                      {"false_alarm", cfg_.false_alarm}, {"obs_names", obs_names_}};
  b.metadata["rcfd.gcan.config"] = c.dump();
  if (!action_check.empty()) {
    const ActionCheck& ac = action_check;
    b.tensors["gcan.action_check.s_mean"] = ac.s_mean;
    b.tensors["gcan.action_check.s_std"] = ac.s_std;
    b.tensors["gcan.action_check.d_std"] = ac.d_std;
    b.tensors["gcan.action_check.weights"] = ac.weights;
    MatF per(5, act_dim_);
    per.row(0) = ac.a_lo.transpose();
    per.row(1) = ac.a_hi.transpose();
    per.row(2) = ac.median.transpose();
    per.row(3) = ac.threshold.transpose();
    per.row(4) = ac.low.transpose();
    b.tensors["gcan.action_check.channels"] = per;
    b.metadata["rcfd.gcan.action_check"] =
        nlohmann::json{{"used", ac.used}, {"check_recall", ac.check_recall}, {"check_false_alarm", ac.check_false_alarm},
                       {"gcan_recall", ac.gcan_recall}, {"gcan_false_alarm", ac.gcan_false_alarm}}.dump();
  }
}

Gcan Gcan::load(const Bundle& b) {
  const auto c = nlohmann::json::parse(b.meta("rcfd.gcan.config"));
  GcanConfig cfg;
  cfg.window = c.at("window");
  cfg.embed = c.at("embed");
  cfg.heads = c.at("heads");
  cfg.key_dim = c.at("key_dim");
  cfg.hidden = c.at("hidden");
  cfg.edge_weight = c.at("edge_weight");
  cfg.false_alarm = c.at("false_alarm");
  Gcan g(cfg, c.at("obs_dim").get<int>(), c.at("act_dim").get<int>(), c.at("obs_names").get<std::vector<std::string>>(), 0);
  b.get(g.params());
  auto take = [&](const char* name, MatF& dst, Eigen::Index r, Eigen::Index cc) {
    const MatF& m = b.tensor(name);
    if (m.rows() != r || m.cols() != cc) shape_error(std::string("bundle tensor ") + name, shape_str(r, cc), m.rows(), m.cols());
    dst = m;
  };
  MatF tmp;
  take("gcan.scale_mean", tmp, g.n_, 1);
  g.scale_mean = tmp.col(0);
  take("gcan.scale_std", tmp, g.n_, 1);
  g.scale_std = tmp.col(0);
  take("gcan.edge_mean", g.edge_mean, g.n_, g.n_);
  take("gcan.prior_alpha", g.prior_a, g.n_, g.n_);
  take("gcan.prior_beta", g.prior_b, g.n_, g.n_);
  take("gcan.channel_stats", tmp, 7, g.n_);
  for (int j = 0; j < g.n_; ++j)
    g.stats[static_cast<size_t>(j)] = {tmp(0, j), tmp(1, j), tmp(2, j), tmp(3, j), tmp(4, j), tmp(5, j), tmp(6, j)};
  take("gcan.group_thresholds", tmp, 3, 1);
  for (int k = 0; k < 3; ++k) g.group_threshold[k] = tmp(k, 0);
  if (b.tensors.count("gcan.action_check.weights")) {
    ActionCheck& ac = g.action_check;
    const int od = g.obs_dim_, ad = g.act_dim_;
    take("gcan.action_check.s_mean", tmp, od, 1);
    ac.s_mean = tmp.col(0);
    take("gcan.action_check.s_std", tmp, od, 1);
    ac.s_std = tmp.col(0);
    take("gcan.action_check.d_std", tmp, od, 1);
    ac.d_std = tmp.col(0);
    take("gcan.action_check.weights", ac.weights, ActionCheck::feature_count(od), ad);
    take("gcan.action_check.channels", tmp, 5, ad);
    ac.a_lo = tmp.row(0).transpose();
    ac.a_hi = tmp.row(1).transpose();
    ac.median = tmp.row(2).transpose();
    ac.threshold = tmp.row(3).transpose();
    ac.low = tmp.row(4).transpose();
    const auto j = nlohmann::json::parse(b.meta("rcfd.gcan.action_check"));
    ac.used = j.at("used");
    ac.check_recall = j.at("check_recall");
    ac.check_false_alarm = j.at("check_false_alarm");
    ac.gcan_recall = j.at("gcan_recall");
    ac.gcan_false_alarm = j.at("gcan_false_alarm");
  }
  return g;
}

std::vector<int64_t> previous_index(const Dataset& d) {
  std::vector<int64_t> prev(static_cast<size_t>(d.size()), -1);
  for (Eigen::Index i = 1; i < d.size(); ++i) {
    const auto u = static_cast<size_t>(i);
    if (d.episode[u - 1] == d.episode[u] && d.step[u - 1] + 1 == d.step[u]) prev[u] = i - 1;
  }
  return prev;
}

namespace {
float clip_feat(float v) { return std::clamp(v, -kFeatClip, kFeatClip); }

// The graph of a transition k: "now" holds the state that follows it (now_obs column now_i) and
// its action and reward (column k of act/rew; zeros when k < 0); past row r holds the state before
// (obs column c_{r-1}) and the action and reward before that (column c_r), c_0 = k,
// c_r = prev(c_{r-1}). Values are normalised and clipped.
void fill_graph(const Gcan& g, const MatF& now_obs, Eigen::Index now_i, Eigen::Index k, const MatF& obs, const MatF& act,
                const MatF& rew, const std::vector<int64_t>& prev, Eigen::Ref<MatF> out) {
  const int od = g.obs_dim(), ad = g.act_dim(), n = g.nodes(), w = g.config().window;
  auto norm = [&](int j, float raw) { return clip_feat((raw - g.scale_mean(j)) / g.scale_std(j)); };
  auto put_ar = [&](int r, Eigen::Index c) {
    for (int j = 0; j < ad; ++j) out(r, od + j) = c >= 0 ? norm(od + j, act(j, c)) : 0.0f;
    out(r, n - 1) = c >= 0 ? norm(n - 1, rew(0, c)) : 0.0f;
  };
  for (int j = 0; j < od; ++j) out(0, j) = norm(j, now_obs(j, now_i));
  put_ar(0, k);
  out.row(w).setOnes();  // every current value known...
  if (k < 0) out.row(w).segment(od, ad).setZero();  // ...but the action before an episode's first state
  Eigen::Index c = k;
  for (int r = 1; r < w; ++r) {
    for (int j = 0; j < od; ++j) out(r, j) = c >= 0 ? norm(j, obs(j, c)) : 0.0f;
    c = c >= 0 ? prev[static_cast<size_t>(c)] : -1;
    put_ar(r, c);
  }
}


bool same_state(const MatF& a, Eigen::Index i, const MatF& b, Eigen::Index k) {
  return (a.col(i).array() == b.col(k).array()).all();
}

// robust per-channel scaling: median and IQR / 1.349 over the training transitions
void robust_scale(const Gcan& g, const Dataset& d, const std::vector<Eigen::Index>& idx, VecF& mean, VecF& sd) {
  const int n = g.nodes(), od = g.obs_dim(), ad = g.act_dim();
  mean.resize(n);
  sd.resize(n);
  std::vector<float> v;
  v.reserve(idx.size());
  for (int j = 0; j < n; ++j) {
    v.clear();
    for (Eigen::Index i : idx) v.push_back(j < od ? d.obs(j, i) : j < od + ad ? d.act(j - od, i) : d.rew(0, i));
    mean(j) = quantile_of(v, 0.5);
    sd(j) = (quantile_of(v, 0.75) - quantile_of(v, 0.25)) / 1.349f + 1e-3f;
  }
}
}  // namespace

void ActionCheck::predict(const float* s, const float* s_next, VecF& f, VecF& a_hat) const {
  const int od = obs_dim(), m = 2 * od;
  f.resize(feature_count(od));
  f(0) = 1.0f;
  for (int j = 0; j < od; ++j) {
    f(1 + j) = (s[j] - s_mean(j)) / s_std(j);
    f(1 + od + j) = (s_next[j] - s[j]) / d_std(j);
  }
  int k = 1 + m;
  for (int i = 0; i < m; ++i)
    for (int j = i; j < m; ++j) f(k++) = f(1 + i) * f(1 + j);
  a_hat.noalias() = weights.transpose() * f;
}

bool ActionCheck::check(const float* s, const float* s_next, const float* a, VecF& f, VecF& a_hat,
                        std::vector<uint8_t>& repair) const {
  predict(s, s_next, f, a_hat);
  const int ad = static_cast<int>(a_hat.size());
  repair.assign(static_cast<size_t>(ad), 0);
  bool any = false;
  for (int j = 0; j < ad; ++j) any = any || std::abs(a_hat(j) - a[j]) > threshold(j);
  if (any)
    for (int j = 0; j < ad; ++j) repair[static_cast<size_t>(j)] = std::abs(a_hat(j) - a[j]) > low(j);
  return any;
}

namespace {

// Fits g.action_check on the training transitions and calibrates it on the held-out ones, calib_idx (see
// ActionCheck), then compares it with the GCAN's action diagnosis under synthetic corruption.
void fit_action_check(Gcan& g, const Dataset& d, const std::vector<Eigen::Index>& fit_idx,
                      const std::vector<Eigen::Index>& calib_idx, const std::vector<int64_t>& prev, uint64_t seed,
                      GcanTrainReport& rep) {
  ActionCheck& ac = g.action_check;
  const int od = d.obs_dim(), ad = d.act_dim(), nf = ActionCheck::feature_count(od);
  if (fit_idx.size() < static_cast<size_t>(2 * nf) || calib_idx.size() < 100) {
    ac = ActionCheck{};  // too little data for the fit: the GCAN alone judges actions
    return;
  }
  // normalisation of the state and of its change over one step
  ac.s_mean = VecF::Zero(od);
  VecF s2 = VecF::Zero(od), dm = VecF::Zero(od), d2 = VecF::Zero(od);
  for (Eigen::Index i : fit_idx) {
    const VecF x = d.obs.col(i), dx = d.next_obs.col(i) - d.obs.col(i);
    ac.s_mean += x;
    s2 += x.cwiseProduct(x);
    dm += dx;
    d2 += dx.cwiseProduct(dx);
  }
  const float cnt = static_cast<float>(fit_idx.size());
  ac.s_mean /= cnt;
  ac.s_std = (s2 / cnt - ac.s_mean.cwiseProduct(ac.s_mean)).cwiseMax(0.0f).cwiseSqrt().cwiseMax(1e-6f);
  dm /= cnt;
  ac.d_std = (d2 / cnt - dm.cwiseProduct(dm)).cwiseMax(0.0f).cwiseSqrt().cwiseMax(1e-6f);
  ac.a_lo = d.act.rowwise().minCoeff();
  ac.a_hi = d.act.rowwise().maxCoeff();
  // ridge least squares through the normal equations, accumulated in blocks
  VecF f, a_hat;
  auto fit = [&](const std::vector<Eigen::Index>& idx) {
    MatD gram = MatD::Zero(nf, nf), rhs = MatD::Zero(nf, ad);
    constexpr Eigen::Index kBlock = 2048;
    MatD fb(nf, kBlock), ab(ad, kBlock);
    for (size_t start = 0; start < idx.size(); start += kBlock) {
      const Eigen::Index len = static_cast<Eigen::Index>(std::min<size_t>(kBlock, idx.size() - start));
      for (Eigen::Index c = 0; c < len; ++c) {
        const Eigen::Index i = idx[start + static_cast<size_t>(c)];
        ac.predict(d.obs.col(i).data(), d.next_obs.col(i).data(), f, a_hat);
        fb.col(c) = f.cast<double>();
        ab.col(c) = d.act.col(i).cast<double>();
      }
      gram.selfadjointView<Eigen::Lower>().rankUpdate(fb.leftCols(len));
      rhs.noalias() += fb.leftCols(len) * ab.leftCols(len).transpose();
    }
    gram.triangularView<Eigen::StrictlyUpper>() = gram.transpose();
    gram.diagonal().array() += 1e-4 * gram.diagonal().mean();
    ac.weights = gram.ldlt().solve(rhs).cast<float>();
  };
  // calibration on the held-out residuals (their actions may be corrupted: the fence reads the
  // spread from the lower half)
  VecF amean = VecF::Zero(ad);
  for (Eigen::Index i : calib_idx) amean += d.act.col(i);
  amean /= static_cast<float>(calib_idx.size());
  const double f_alarm = g.config().false_alarm;
  auto calibrate = [&] {
    std::vector<std::vector<float>> res(static_cast<size_t>(ad));
    std::vector<double> sse(static_cast<size_t>(ad), 0.0), sst(static_cast<size_t>(ad), 0.0);
    for (Eigen::Index i : calib_idx) {
      ac.predict(d.obs.col(i).data(), d.next_obs.col(i).data(), f, a_hat);
      for (int j = 0; j < ad; ++j) {
        const float r = a_hat(j) - d.act(j, i);
        res[static_cast<size_t>(j)].push_back(std::abs(r));
        sse[static_cast<size_t>(j)] += double(r) * r;
        sst[static_cast<size_t>(j)] += double(d.act(j, i) - amean(j)) * (d.act(j, i) - amean(j));
      }
    }
    ac.median = VecF::Zero(ad);
    ac.threshold = VecF::Zero(ad);
    ac.low = VecF::Zero(ad);
    rep.action_check_r2 = 0;
    for (int j = 0; j < ad; ++j) {
      auto& x = res[static_cast<size_t>(j)];
      const float med = quantile_of(x, 0.5);
      ac.median(j) = med;
      // contacts give the residuals a heavier tail than a half-normal's (on the HalfCheetah log a
      // Gaussian fence flagged 25 % of the clean held-out actions): a Laplace fence, |r| ~ Exp(b),
      // Q50 - Q25 = b ln(3/2), q-quantile -b ln(1 - q)
      const float b = (med - quantile_of(x, 0.25)) / static_cast<float>(std::log(1.5));
      ac.threshold(j) = -b * static_cast<float>(std::log(0.5 * f_alarm / ad));
      ac.low(j) = -b * static_cast<float>(std::log(0.05));
      rep.action_check_r2 += (sst[static_cast<size_t>(j)] > 0 ? 1 - sse[static_cast<size_t>(j)] / sst[static_cast<size_t>(j)] : 0) / ad;
    }
  };
  // (a second fit without the transitions the first one flags found more corrupted actions, F1
  // 0.851 -> 0.881 on the HalfCheetah action log, but its tighter bulk left the contact tail further
  // out: clean actions flagged 4,450 -> 6,052 on the observation log, 3,864 -> 7,286 on Hopper's)
  fit(fit_idx);
  calibrate();
  // the two detectors on the held-out transitions, as logged and with synthetic corruption
  VecF astd = VecF::Zero(ad);
  for (Eigen::Index i : calib_idx) astd += (d.act.col(i) - amean).cwiseAbs2();
  astd = (astd / static_cast<float>(calib_idx.size())).cwiseSqrt();
  Rng rng(derive_seed(seed, SeedPurpose::kActionCheck));
  const int n = g.nodes(), w = g.config().window;
  MatF feats(w + 1, n), full = g.edge_mask(), act = d.act;
  GcanWorkspace ws;
  std::vector<uint8_t> rep_flags;
  size_t cf = 0, cr = 0, gf = 0, gr = 0;
  for (Eigen::Index i : calib_idx) {
    for (int pass = 0; pass < 2; ++pass) {
      if (pass == 1)
        for (int j = 0; j < ad; ++j) act(j, i) = d.act(j, i) + static_cast<float>(rng.uniform(-1, 1)) * astd(j);
      const bool c = ac.check(d.obs.col(i).data(), d.next_obs.col(i).data(), act.col(i).data(), f, a_hat, rep_flags);
      fill_graph(g, d.next_obs, i, i, d.obs, act, d.rew, prev, feats);
      std::fill(ws.forced.begin(), ws.forced.end(), 0);
      g.diagnose(feats, full, kGroupAct, ws);
      bool gflag = false;
      for (int j = od; j < od + ad; ++j) gflag = gflag || ws.flags[static_cast<size_t>(j)];
      (pass == 0 ? cf : cr) += c;
      (pass == 0 ? gf : gr) += gflag;
    }
    act.col(i) = d.act.col(i);
  }
  const double h = static_cast<double>(calib_idx.size());
  ac.check_false_alarm = cf / h;
  ac.check_recall = cr / h;
  ac.gcan_false_alarm = gf / h;
  ac.gcan_recall = gr / h;
  ac.used = ac.check_recall - ac.check_false_alarm > ac.gcan_recall - ac.gcan_false_alarm;
  if (std::getenv("RCFD_GCAN_DEBUG")) {
    std::fprintf(stderr, "action check: R2 %.3f, held-out recall %.3f false alarms %.3f; GCAN recall %.3f false alarms %.3f; used %d\n",
                 rep.action_check_r2, ac.check_recall, ac.check_false_alarm, ac.gcan_recall, ac.gcan_false_alarm, ac.used);
    for (int j = 0; j < ad; ++j)
      std::fprintf(stderr, "  action %d median %.4f threshold %.4f low %.4f\n", j, ac.median(j), ac.threshold(j), ac.low(j));
  }
}

}  // namespace

Gcan train_gcan(const Dataset& d, const GcanConfig& cfg, uint64_t seed, GcanTrainReport* report,
                const std::function<void(int64_t, double)>& progress, const std::atomic<bool>* stop) {
  if (d.size() < 10) throw std::invalid_argument("GCAN: the dataset has fewer than 10 transitions");
  if (cfg.holdout <= 0 || cfg.holdout >= 1) throw std::invalid_argument("GCAN: holdout must be in (0, 1)");
  Gcan g(cfg, d.obs_dim(), d.act_dim(), d.info.observation_names, seed);
  const int n = g.nodes(), od = d.obs_dim(), w = cfg.window;
  const auto prev = previous_index(d);
  // hold out a fraction of the episodes (every k-th by rank, deterministic)
  std::vector<uint32_t> eps(d.episode.begin(), d.episode.end());
  std::sort(eps.begin(), eps.end());
  eps.erase(std::unique(eps.begin(), eps.end()), eps.end());
  std::set<uint32_t> held;
  for (size_t r = 0; r < eps.size(); ++r)
    if (std::floor((r + 1) * cfg.holdout) > std::floor(r * cfg.holdout)) held.insert(eps[r]);
  std::vector<Eigen::Index> train_idx, hold_idx;
  for (Eigen::Index i = 0; i < d.size(); ++i)
    (held.count(d.episode[static_cast<size_t>(i)]) ? hold_idx : train_idx).push_back(i);
  if (train_idx.empty() || hold_idx.empty()) {  // too few episodes: split transitions instead
    train_idx.clear();
    hold_idx.clear();
    for (Eigen::Index i = 0; i < d.size(); ++i)
      (i % static_cast<Eigen::Index>(std::lround(1.0 / cfg.holdout)) == 0 ? hold_idx : train_idx).push_back(i);
  }
  GcanTrainReport rep;
  robust_scale(g, d, train_idx, g.scale_mean, g.scale_std);
  // train on transitions whose states are certified clean by their duplicates (each state is
  // logged twice: as a next observation and as the following observation; independent
  // corruption makes the copies differ), when there are enough of them: a model fitted to
  // corrupted inputs learns to hedge and predicts worse everywhere
  std::vector<int64_t> succ(static_cast<size_t>(d.size()), -1);
  for (Eigen::Index i = 0; i < d.size(); ++i)
    if (prev[static_cast<size_t>(i)] >= 0) succ[static_cast<size_t>(prev[static_cast<size_t>(i)])] = i;
  {
    std::vector<Eigen::Index> certified;
    for (Eigen::Index i : train_idx) {
      const int64_t p = prev[static_cast<size_t>(i)], q = succ[static_cast<size_t>(i)];
      const bool in_ok = p < 0 || same_state(d.obs, i, d.next_obs, p);
      const bool out_ok = q >= 0 && same_state(d.next_obs, i, d.obs, q);
      if (in_ok && out_ok) certified.push_back(i);
    }
    if (certified.size() * 5 >= train_idx.size()) {
      rep.train_certified = certified.size();
      train_idx = std::move(certified);
    }
  }

  // ---- training ----
  ParamList params = g.params();
  Adam opt(params, AdamConfig{cfg.lr});
  TapeF t;
  Rng rng(derive_seed(seed, SeedPurpose::kGcanTraining));
  const int B = cfg.batch;
  MatF X(w + 1, static_cast<Eigen::Index>(B) * n), target(1, static_cast<Eigen::Index>(B) * n), mask(n, static_cast<Eigen::Index>(B) * n);
  const auto t0 = std::chrono::steady_clock::now();
  for (int64_t step = 1; step <= cfg.steps; ++step) {
    mask.setOnes();
    for (int b = 0; b < B; ++b) {
      const Eigen::Index i = train_idx[rng.index(train_idx.size())];
      auto blk = X.middleCols(static_cast<Eigen::Index>(b) * n, n);
      fill_graph(g, d.next_obs, i, i, d.obs, d.act, d.rew, prev, blk);
      target.middleCols(static_cast<Eigen::Index>(b) * n, n) = blk.row(0);
      auto mb = mask.middleCols(static_cast<Eigen::Index>(b) * n, n);
      mb.diagonal().setZero();
      mb.col(n - 1).setZero();  // the reward never sends (the runtime does not know it)
      // the regimes of diagnosis and repair, by hiding current values (their past stays): all
      // known; the whole observation hidden (a flagged observation is predicted from the past
      // and the action); a random subset hidden (single flagged channels); the action hidden
      // (an episode's first state)
      const double u = rng.uniform();
      auto hide = [&](int j) {
        blk(0, j) = 0.0f;
        blk(w, j) = 0.0f;
      };
      if (u < cfg.sender_drop * 0.5) {
        for (int j = 0; j < od; ++j) hide(j);
      } else if (u < cfg.sender_drop) {
        for (int j = 0; j < od; ++j)
          if (rng.uniform() < 0.3) hide(j);
      }
      if (rng.uniform() < 0.1)
        for (int j = od; j < n - 1; ++j) hide(j);
    }
    t.reset();
    std::map<std::string, Var> parts;
    Var l = g.loss(t, X, target, mask, nullptr, &parts);
    t.backward(t.scale(l, static_cast<Real>(cfg.lambda_consistency)));
    clip_grad_norm(params, 1.0);
    opt.step();
    rep.final_loss = t.scalar(l);
    rep.final_pred_loss = t.scalar(parts["gcan_pred"]);
    rep.dag = t.scalar(parts["gcan_dag"]);
    if (!std::isfinite(rep.final_loss)) throw std::runtime_error("GCAN: the loss became non-finite at step " + std::to_string(step));
    if (step % 100 == 0 || step == cfg.steps) {
      rep.curve.emplace_back(step, rep.final_loss);
      if (progress) progress(step, rep.final_loss);
    }
    rep.steps = step;
    if (stop && stop->load()) break;
  }

  // ---- held-out statistics ----
  MatF feats(w + 1, n), full = g.edge_mask();
  GcanWorkspace ws;
  // transitions whose next observation is certified clean: the next transition's observation
  // is the same state, bit for bit (independent corruption would make them differ)
  std::vector<int64_t> next(static_cast<size_t>(d.size()), -1);
  for (Eigen::Index i = 0; i < d.size(); ++i)
    if (prev[static_cast<size_t>(i)] >= 0) next[static_cast<size_t>(prev[static_cast<size_t>(i)])] = i;
  // (and whose observation is too: the whole context is clean)
  std::vector<Eigen::Index> clean;
  for (Eigen::Index i : hold_idx) {
    const int64_t q = next[static_cast<size_t>(i)], p = prev[static_cast<size_t>(i)];
    if (q >= 0 && same_state(d.next_obs, i, d.obs, q) && (p < 0 || same_state(d.obs, i, d.next_obs, p))) clean.push_back(i);
  }
  rep.calibration_clean = clean.size() >= 200;
  const std::vector<Eigen::Index>& calib = rep.calibration_clean ? clean : hold_idx;
  rep.calibration_samples = calib.size();
  g.edge_mean.setZero();
  for (Eigen::Index i : calib) {
    fill_graph(g, d.next_obs, i, i, d.obs, d.act, d.rew, prev, feats);
    g.predict(feats, full, ws);
    g.edge_mean += ws.e;
  }
  g.edge_mean /= static_cast<float>(calib.size());
  std::vector<std::vector<float>> err(static_cast<size_t>(n)), dev(static_cast<size_t>(n));
  std::vector<std::vector<float>> cerr(static_cast<size_t>(n)), cdev(static_cast<size_t>(n));
  const std::set<Eigen::Index> clean_set(calib.begin(), calib.end());
  for (Eigen::Index i : hold_idx) {
    fill_graph(g, d.next_obs, i, i, d.obs, d.act, d.rew, prev, feats);
    g.predict(feats, full, ws);
    const bool c = clean_set.count(i) > 0;
    for (int j = 0; j < n; ++j) {
      const float e = std::abs(ws.pred(j) - feats(0, j));
      err[static_cast<size_t>(j)].push_back(e);
      dev[static_cast<size_t>(j)].push_back(ws.dev(j));
      if (c) {
        cerr[static_cast<size_t>(j)].push_back(e);
        cdev[static_cast<size_t>(j)].push_back(ws.dev(j));
      }
    }
  }
  // thresholds: half the false-alarm budget for the element score, half for single channels
  // (split over the element's channels)
  const double f = cfg.false_alarm;
  const int ad = d.act_dim();
  const int gsize[3] = {od, ad, 1};
  std::vector<std::vector<float>> sc_all(static_cast<size_t>(n)), sc_clean(static_cast<size_t>(n));
  for (int j = 0; j < n; ++j) {
    auto& s = g.stats[static_cast<size_t>(j)];
    // GDN's normalisation statistics come from normal data: the certified transitions if any
    const auto& e = rep.calibration_clean ? cerr[static_cast<size_t>(j)] : err[static_cast<size_t>(j)];
    const auto& v = rep.calibration_clean ? cdev[static_cast<size_t>(j)] : dev[static_cast<size_t>(j)];
    s.err_median = quantile_of(e, 0.5);
    // an uncertifiable channel (action, reward) may hold corrupted values in its upper tail: its
    // spread comes from the lower half (for half-normal errors IQR = 0.831 s, Q50 - Q25 = 0.355 s)
    s.err_iqr = j < od && rep.calibration_clean ? quantile_of(e, 0.75) - quantile_of(e, 0.25)
                                               : 2.34f * (s.err_median - quantile_of(e, 0.25));
    s.edge_median = quantile_of(v, 0.5);
    s.edge_iqr = quantile_of(v, 0.75) - quantile_of(v, 0.25);
    auto sc = [&](float ee, float vv) { return g.channel_score(j, ee, vv); };
    for (size_t k = 0; k < err[static_cast<size_t>(j)].size(); ++k)
      sc_all[static_cast<size_t>(j)].push_back(sc(err[static_cast<size_t>(j)][k], dev[static_cast<size_t>(j)][k]));
    for (size_t k = 0; k < cerr[static_cast<size_t>(j)].size(); ++k)
      sc_clean[static_cast<size_t>(j)].push_back(sc(cerr[static_cast<size_t>(j)][k], cdev[static_cast<size_t>(j)][k]));
  }
  // the observation channels are certified clean on `clean`; actions and rewards cannot be
  // certified from the log: for them a Gaussian fence on the robust spread of all held-out scores
  // The fence reads the spread from the lower half only, which corruption (always in the upper
  // tail) barely moves: scores are shifted absolute errors, |N(0, s)| + c, whose median and first
  // quartile sit at 0.674 s and 0.319 s, so s = (Q50 - Q25) / 0.355 and the q-quantile of the
  // clean scores is Q50 + s (z_((1+q)/2) - 0.674).
  auto fence = [&](const std::vector<float>& x, double q) {
    const float med = quantile_of(x, 0.5), s = (med - quantile_of(x, 0.25)) / 0.355f;
    return med + s * static_cast<float>(normal_quantile(0.5 * (1 + q)) - 0.674);
  };
  for (int grp = 0; grp < 3; ++grp) {
    const int lo = grp == 0 ? 0 : grp == 1 ? od : od + ad, hi = lo + gsize[grp];
    const bool certified = grp == 0 && rep.calibration_clean;
    const double q_ch = 1 - 0.5 * f / gsize[grp];
    std::vector<float> agg;
    const size_t rows = (certified ? sc_clean : sc_all)[static_cast<size_t>(lo)].size();
    for (size_t k = 0; k < rows; ++k) {
      // the empirical quantile takes the decision's clipped mean; the fence needs the raw mean
      // (clipping at 0 would squeeze the spread it reads)
      float m = 0;
      for (int j = lo; j < hi; ++j) {
        const float x = (certified ? sc_clean : sc_all)[static_cast<size_t>(j)][k];
        m += certified ? std::clamp(x, 0.0f, 10.0f) : x;
      }
      agg.push_back(m / static_cast<float>(hi - lo));
    }
    g.group_threshold[grp] = certified ? quantile_of(agg, 1 - 0.5 * f) : fence(agg, 1 - 0.5 * f);
    for (int j = lo; j < hi; ++j) {
      auto& s = g.stats[static_cast<size_t>(j)];
      const auto& x = (certified ? sc_clean : sc_all)[static_cast<size_t>(j)];
      s.threshold = certified ? quantile_of(x, q_ch) : fence(x, q_ch);
      s.low = certified ? quantile_of(x, 0.9) : fence(x, 0.9);
    }
  }
  if (std::getenv("RCFD_GCAN_DEBUG"))
    for (int j = 0; j < n; ++j) {
      const auto& s = g.stats[static_cast<size_t>(j)];
      std::fprintf(stderr, "gcan ch %2d err med %.4f iqr %.4f edge med %.4f iqr %.4f thr %.3f low %.3f\n", j, s.err_median,
                   s.err_iqr, s.edge_median, s.edge_iqr, s.threshold, s.low);
    }
  if (std::getenv("RCFD_GCAN_DEBUG"))
    std::fprintf(stderr, "gcan groups %.3f %.3f %.3f\n", g.group_threshold[0], g.group_threshold[1], g.group_threshold[2]);
  // repair weights: synthetic corruption of held-out clean samples, least squares per channel
  std::vector<double> num(static_cast<size_t>(n), 0.0), den(static_cast<size_t>(n), 0.0);
  for (Eigen::Index i : calib) {
    fill_graph(g, d.next_obs, i, i, d.obs, d.act, d.rew, prev, feats);
    const VecF clean_now = feats.row(0).transpose();
    std::vector<int> hit;
    for (int j = 0; j < n; ++j)
      if (rng.uniform() < 0.3) hit.push_back(j);
    if (hit.empty()) hit.push_back(static_cast<int>(rng.index(static_cast<uint64_t>(n))));
    std::vector<float> corrupted(static_cast<size_t>(n));
    for (int j : hit) {
      corrupted[static_cast<size_t>(j)] = clip_feat(feats(0, j) + static_cast<float>(rng.uniform(-1, 1)));
      feats(0, j) = 0.0f;  // flagged: predicted with its current value hidden
      feats(w, j) = 0.0f;
    }
    g.predict(feats, full, ws);
    for (int j : hit) {
      const double x = corrupted[static_cast<size_t>(j)];
      const double r = ws.pred(j) - x, c = clean_now(j) - x;
      num[static_cast<size_t>(j)] += r * c;
      den[static_cast<size_t>(j)] += r * r;
    }
  }
  for (int j = 0; j < n; ++j)
    g.stats[static_cast<size_t>(j)].alpha =
        den[static_cast<size_t>(j)] > 0 ? static_cast<float>(std::clamp(num[static_cast<size_t>(j)] / den[static_cast<size_t>(j)], 0.0, 1.0)) : 1.0f;
  // calibrated where the held-out states are certified clean (a corrupted state would make its
  // clean action look inconsistent)
  fit_action_check(g, d, train_idx, calib, prev, seed, rep);
  rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (report) *report = rep;
  return g;
}

void Gcan::score(const MatF& feats, GcanWorkspace& w) const {
  w.scores.resize(n_);
  for (int j = 0; j < n_; ++j) w.scores(j) = channel_score(j, std::abs(w.pred(j) - feats(0, j)), w.dev(j));
}

float Gcan::group_ratio(const MatF& feats, const MatF& mask, int grp, GcanWorkspace& w) const {
  predict(feats, mask, w);
  score(feats, w);
  return ratio_of(grp, w);
}

float Gcan::ratio_of(int grp, const GcanWorkspace& w, float threshold_factor) const {
  const int od = obs_dim_, ad = act_dim_;
  const int lo = grp == 0 ? 0 : grp == 1 ? od : od + ad, hi = grp == 0 ? od : grp == 1 ? od + ad : n_;
  float agg = 0, ch = 0;
  for (int j = lo; j < hi; ++j) {
    agg += std::clamp(w.scores(j), 0.0f, 10.0f);
    ch = std::max(ch, w.scores(j) / (threshold_factor * std::max(stats[static_cast<size_t>(j)].threshold, 1e-3f)));
  }
  agg /= static_cast<float>(hi - lo);
  return std::max(agg / (threshold_factor * std::max(group_threshold[grp], 1e-3f)), ch);
}

int Gcan::diagnose_in_better_past(MatF& feats, MatF* alt, const MatF& mask, unsigned groups, GcanWorkspace& ws,
                                  GcanWorkspace& ws_alt, bool* used_alt, float threshold_factor) const {
  const int od = obs_dim_, ad = act_dim_;
  const int lo[3] = {0, od, od + ad}, hi[3] = {od, od + ad, n_};
  predict(feats, mask, ws);
  score(feats, ws);
  bool use_alt = false;
  if (alt) {
    bool flag = false, forced = false;
    for (int grp = 0; grp < 3; ++grp)
      if (groups & (1u << grp)) flag = flag || ratio_of(grp, ws, threshold_factor) > 1.0f;
    for (uint8_t f : ws.forced) forced = forced || f;
    const int w = cfg_.window;
    if (flag && !forced && alt->middleRows(1, w - 1) != feats.middleRows(1, w - 1)) {
      if (ws_alt.forced.size() != static_cast<size_t>(n_)) ws_alt.forced.assign(static_cast<size_t>(n_), 0);
      std::fill(ws_alt.forced.begin(), ws_alt.forced.end(), 0);
      predict(*alt, mask, ws_alt);
      score(*alt, ws_alt);
      auto misfit = [&](const GcanWorkspace& x) {
        float sum = 0;
        for (int grp = 0; grp < 3; ++grp)
          if (groups & (1u << grp))
            for (int j = lo[grp]; j < hi[grp]; ++j)
              sum += std::clamp(x.scores(j) / std::max(stats[static_cast<size_t>(j)].threshold, 1e-3f), 0.0f, 10.0f);
        return sum;
      };
      use_alt = misfit(ws_alt) < misfit(ws);
    }
  }
  if (used_alt) *used_alt = use_alt;
  return use_alt ? diagnose(*alt, mask, groups, ws_alt, /*scored=*/true, threshold_factor)
                 : diagnose(feats, mask, groups, ws, /*scored=*/true, threshold_factor);
}

int Gcan::diagnose(MatF& feats, const MatF& base_mask, unsigned groups, GcanWorkspace& w, bool scored,
                   float threshold_factor) const {
  const int od = obs_dim_, ad = act_dim_;
  const int lo[3] = {0, od, od + ad}, hi[3] = {od, od + ad, n_};
  w.flags.assign(static_cast<size_t>(n_), 0);
  if (w.forced.size() != static_cast<size_t>(n_)) w.forced.assign(static_cast<size_t>(n_), 0);
  w.known.resize(n_);
  unsigned flagged_groups = 0;
  int count = 0;
  for (int round = 0; round < 3; ++round) {
    if (round > 0 && (groups & 7u & ~flagged_groups) == 0) break;  // nothing left to decide (the runtime: one group)
    if (round > 0 || !scored) predict(feats, base_mask, w);
    if (round == 0) {
      if (!scored) score(feats, w);
    } else {
      // the other elements are scored again against the repaired one (explaining away)
      for (int j = 0; j < n_; ++j)
        if (!w.flags[static_cast<size_t>(j)]) w.scores(j) = channel_score(j, std::abs(w.pred(j) - feats(0, j)), w.dev(j));
    }
    int best = -1;
    float best_ratio = 1.0f;
    for (int grp = 0; grp < 3; ++grp) {
      if (!(groups & (1u << grp)) || (flagged_groups & (1u << grp))) continue;
      float agg = 0, ch = 0;
      bool forced = false;
      for (int j = lo[grp]; j < hi[grp]; ++j) {
        agg += std::clamp(w.scores(j), 0.0f, 10.0f);
        ch = std::max(ch, w.scores(j) / (threshold_factor * std::max(stats[static_cast<size_t>(j)].threshold, 1e-3f)));
        forced = forced || w.forced[static_cast<size_t>(j)];
      }
      agg /= static_cast<float>(hi[grp] - lo[grp]);
      const float ratio = forced ? std::numeric_limits<float>::max()
                                 : std::max(agg / (threshold_factor * std::max(group_threshold[grp], 1e-3f)), ch);
      if (ratio > best_ratio) {
        best_ratio = ratio;
        best = grp;
      }
    }
    if (best < 0) break;
    flagged_groups |= 1u << best;
    int argmax = lo[best];
    for (int j = lo[best]; j < hi[best]; ++j) {
      if (w.scores(j) > w.scores(argmax)) argmax = j;
      if (w.scores(j) > stats[static_cast<size_t>(j)].low || w.forced[static_cast<size_t>(j)]) w.flags[static_cast<size_t>(j)] = 1;
    }
    w.flags[static_cast<size_t>(argmax)] = 1;
    // the whole element is suspect: predicted with its current values hidden (their past stays)
    const int wr = cfg_.window;
    w.cur.resize(n_);
    for (int j = lo[best]; j < hi[best]; ++j) {
      w.cur(j) = feats(0, j);
      w.known(j) = feats(wr, j);
      feats(0, j) = 0.0f;
      feats(wr, j) = 0.0f;
    }
    predict(feats, base_mask, w);
    for (int j = lo[best]; j < hi[best]; ++j) {
      feats(0, j) = w.cur(j);
      feats(wr, j) = 1.0f;
      if (w.flags[static_cast<size_t>(j)]) {
        const bool replace = w.forced[static_cast<size_t>(j)] || w.known(j) == 0.0f;
        const float a = replace ? 1.0f : stats[static_cast<size_t>(j)].alpha;
        feats(0, j) += a * (w.pred(j) - feats(0, j));
        ++count;
      } else if (w.known(j) == 0.0f) {
        feats(wr, j) = 0.0f;
      }
    }
  }
  return count;
}

Dataset repair_dataset(const Gcan& g, const Dataset& d, RepairReport* report, const std::vector<CorruptionEntry>* truth,
                       bool duplicates, bool action_check) {
  if (d.obs_dim() != g.obs_dim() || d.act_dim() != g.act_dim())
    throw std::invalid_argument("repair: the dataset's sizes (" + std::to_string(d.obs_dim()) + " obs, " +
                                std::to_string(d.act_dim()) + " act) differ from the GCAN's (" +
                                std::to_string(g.obs_dim()) + ", " + std::to_string(g.act_dim()) + ")");
  Dataset out = d;
  const int n = g.nodes(), od = g.obs_dim(), ad = g.act_dim(), w = g.config().window;
  const auto prev = previous_index(d);
  MatF feats(w + 1, n), full = g.edge_mask();
  GcanWorkspace ws;
  const char* names[4] = {"observation", "action", "reward", "next_observation"};
  std::vector<std::vector<uint8_t>> flagged(4, std::vector<uint8_t>(static_cast<size_t>(d.size()) * n, 0));
  auto denorm = [&](int j, float v) { return v * g.scale_std(j) + g.scale_mean(j); };
  std::vector<int64_t> next(static_cast<size_t>(d.size()), -1);
  for (Eigen::Index i = 0; i < d.size(); ++i)
    if (prev[static_cast<size_t>(i)] >= 0) next[static_cast<size_t>(prev[static_cast<size_t>(i)])] = i;
  MatF other(w + 1, n), alt(w + 1, n);
  GcanWorkspace ws_alt;
  // the inverse-dynamics check (ActionCheck) judges the actions instead of the GCAN: with
  // duplicates only, and only where both states of the transition are known exactly (their two
  // copies agree, or the corrupted copy took the clean one's value): a state the GCAN predicted is
  // not exact enough for inverse dynamics, and makes its clean action look inconsistent
  const bool check_acts = duplicates && action_check && !g.action_check.empty() && g.action_check.used;
  std::vector<uint8_t> next_exact(static_cast<size_t>(d.size()), 0);
  VecF ac_f, ac_hat;
  std::vector<uint8_t> ac_repair;
  // judges transition i's action from its (decided) state and next state, repairs it in out and
  // writes the result into the now row of f
  auto check_action = [&](Eigen::Index i, const float* next, MatF& f) {
    const ActionCheck& ac = g.action_check;
    if (!ac.check(out.obs.col(i).data(), next, d.act.col(i).data(), ac_f, ac_hat, ac_repair)) return;
    for (int j = 0; j < ad; ++j) {
      if (!ac_repair[static_cast<size_t>(j)]) continue;
      flagged[1][static_cast<size_t>(i) * n + od + j] = 1;
      out.act(j, i) = std::clamp(ac_hat(j), ac.a_lo(j), ac.a_hi(j));
      f(0, od + j) = clip_feat((out.act(j, i) - g.scale_mean(od + j)) / g.scale_std(od + j));
    }
  };
  auto take_flags = [&](int el, Eigen::Index i, int lo, int hi) {
    for (int j = lo; j < hi; ++j)
      if (ws.flags[static_cast<size_t>(j)]) flagged[static_cast<size_t>(el)][static_cast<size_t>(i) * n + j] = 1;
  };
  auto write_obs = [&](MatF& dst, Eigen::Index i, const MatF& f) {
    for (int j = 0; j < od; ++j)
      if (ws.flags[static_cast<size_t>(j)]) dst(j, i) = denorm(j, f(0, j));
  };
  for (Eigen::Index i = 0; i < d.size(); ++i) {
    const int64_t p = prev[static_cast<size_t>(i)], q = next[static_cast<size_t>(i)];
    // 1. the observation, as the state that followed the (repaired) previous transition; with
    // duplicates it was already decided together with the previous next observation
    // Context (the past and the previous action): with duplicates the repaired copy, whose states
    // were decided by their duplicates; without, the logged values, exactly as in calibration (a
    // context of repaired values lets one false alarm breed the next); without duplicates, a
    // flagged state also gets a second opinion against the repaired past (diagnose_in_better_past)
    const Dataset& ctx = duplicates ? out : d;
    // diagnoses feats, or without duplicates the better of feats and the same rows with the
    // repaired observations as the past; leaves the result in feats and ws
    auto decide = [&](const MatF& now_obs, Eigen::Index k, const MatF& act, const MatF& rew, unsigned groups) {
      if (duplicates) {
        g.diagnose(feats, full, groups, ws);
        return;
      }
      fill_graph(g, now_obs, i, k, out.obs, act, rew, prev, alt);
      // a past that holds a repair asks for more evidence (kAfterRepairThresholdFactor)
      bool past_repaired = false;
      for (int64_t c = k, r = 1; c >= 0 && r < w && !past_repaired; c = prev[static_cast<size_t>(c)], ++r)
        past_repaired = out.obs.col(static_cast<Eigen::Index>(c)) != d.obs.col(static_cast<Eigen::Index>(c));
      bool used_alt = false;
      g.diagnose_in_better_past(feats, &alt, full, groups, ws, ws_alt, &used_alt,
                                past_repaired ? kAfterRepairThresholdFactor : 1.0f);
      if (used_alt) {
        feats.swap(alt);
        std::swap(ws, ws_alt);
      }
    };
    // An episode's first observation has no past to be judged against (the GCAN never learned
    // that regime and flagged most first states): it is taken as logged, as the runtime takes an
    // episode's first state.
    if (p >= 0 && !duplicates) {
      fill_graph(g, d.obs, i, p, ctx.obs, ctx.act, ctx.rew, prev, feats);
      decide(d.obs, p, ctx.act, ctx.rew, kGroupObs);
      take_flags(0, i, 0, od);
      write_obs(out.obs, i, feats);
    }
    // 2. the transition itself: next observation, action and reward, after the repaired obs
    fill_graph(g, d.next_obs, i, i, ctx.obs, d.act, d.rew, prev, feats);
    if (duplicates && q >= 0) {
      // the next observation and the next transition's observation are the same state
      next_exact[static_cast<size_t>(i)] = 1;
      if (!same_state(d.next_obs, i, d.obs, q)) {
        other = feats;
        for (int j = 0; j < od; ++j) other(0, j) = clip_feat((d.obs(j, q) - g.scale_mean(j)) / g.scale_std(j));
        const float ra = g.group_ratio(feats, full, 0, ws), rb = g.group_ratio(other, full, 0, ws);
        // the copy that fits worse is corrupted; it takes the other's value when that one fits,
        // else both are repaired by the GCAN
        const bool next_bad = ra >= rb;
        MatF& bad = next_bad ? feats : other;
        MatF& good = next_bad ? other : feats;
        const float r_good = next_bad ? rb : ra;
        next_exact[static_cast<size_t>(i)] = r_good <= 1.0f;
        if (r_good <= 1.0f) {
          for (int j = 0; j < n; ++j) ws.flags[static_cast<size_t>(j)] = j < od && bad(0, j) != good(0, j);
          for (int j = 0; j < od; ++j) bad(0, j) = good(0, j);
        } else {
          std::fill(ws.forced.begin(), ws.forced.end(), 0);
          g.diagnose(bad, full, kGroupObs, ws);
        }
        // bad now holds the decided state; record what changed
        if (next_bad) {
          take_flags(3, i, 0, od);
          for (int j = 0; j < od; ++j)
            if (ws.flags[static_cast<size_t>(j)]) out.next_obs(j, i) = r_good <= 1.0f ? d.obs(j, q) : denorm(j, bad(0, j));
        } else {
          take_flags(0, q, 0, od);
          for (int j = 0; j < od; ++j)
            if (ws.flags[static_cast<size_t>(j)]) out.obs(j, q) = r_good <= 1.0f ? d.next_obs(j, i) : denorm(j, bad(0, j));
        }
        if (r_good > 1.0f) {  // both fit badly: repair the other copy too
          g.diagnose(good, full, kGroupObs, ws);
          if (next_bad) {
            take_flags(0, q, 0, od);
            write_obs(out.obs, q, good);
          } else {
            take_flags(3, i, 0, od);
            write_obs(out.next_obs, i, good);
          }
        }
        for (int j = 0; j < od; ++j) feats(0, j) = clip_feat((out.next_obs(j, i) - g.scale_mean(j)) / g.scale_std(j));
      }
      const bool checked = check_acts && p >= 0 && next_exact[static_cast<size_t>(p)] && next_exact[static_cast<size_t>(i)];
      if (checked) check_action(i, out.next_obs.col(i).data(), feats);
      g.diagnose(feats, full, (checked ? 0u : static_cast<unsigned>(kGroupAct)) | kGroupRew, ws);
    } else {
      decide(d.next_obs, i, d.act, d.rew, kGroupObs | kGroupAct | kGroupRew);
    }
    for (int j = 0; j < n; ++j) {
      if (!ws.flags[static_cast<size_t>(j)]) continue;
      const int el = j < od ? 3 : j < od + ad ? 1 : 2;
      flagged[static_cast<size_t>(el)][static_cast<size_t>(i) * n + j] = 1;
      const float v = denorm(j, feats(0, j));
      if (j < od) out.next_obs(j, i) = v;
      else if (j < od + ad) out.act(j - od, i) = v;
      else out.rew(0, i) = v;
    }
  }
  if (!report) return out;
  report->elements.clear();
  // ground truth by element
  std::vector<std::vector<uint8_t>> truth_ch(4);
  std::vector<std::vector<float>> clean_val(4);
  bool any_truth = truth != nullptr;
  if (any_truth)
    for (int e = 0; e < 4; ++e) {
      truth_ch[static_cast<size_t>(e)].assign(static_cast<size_t>(d.size()) * n, 0);
      clean_val[static_cast<size_t>(e)].assign(static_cast<size_t>(d.size()) * n, 0.0f);
    }
  if (any_truth)
    for (const auto& r : *truth) {
      int e = -1, off = 0;
      if (r.field == "observation") e = 0;
      else if (r.field == "action") e = 1, off = od;
      else if (r.field == "reward") e = 2, off = od + ad;
      else if (r.field == "next_observation") e = 3;
      if (e < 0 || r.index >= d.size()) continue;
      for (size_t k = 0; k < r.dims.size(); ++k) {
        const size_t at = static_cast<size_t>(r.index) * n + off + r.dims[k];
        truth_ch[static_cast<size_t>(e)][at] = 1;
        clean_val[static_cast<size_t>(e)][at] = k < r.clean.size() ? r.clean[k] : 0.0f;
      }
    }
  for (int e = 0; e < 4; ++e) {
    const int lo = e == 1 ? od : e == 2 ? od + ad : 0;
    const int hi = e == 1 ? od + ad : e == 2 ? n : od;
    DetectionCounts c;
    c.element = names[e];
    c.checked = static_cast<size_t>(d.size());
    c.has_truth = any_truth;
    double sb = 0, sa = 0;
    size_t cnt = 0;
    for (Eigen::Index i = 0; i < d.size(); ++i) {
      bool f = false, tr = false;
      for (int j = lo; j < hi; ++j) {
        const size_t at = static_cast<size_t>(i) * n + j;
        const bool fj = flagged[static_cast<size_t>(e)][at] != 0;
        f = f || fj;
        c.channels_repaired += fj;
        if (!any_truth) continue;
        const bool tj = truth_ch[static_cast<size_t>(e)][at] != 0;
        tr = tr || tj;
        c.channel_tp += fj && tj;
        c.channel_fp += fj && !tj;
        c.channel_fn += !fj && tj;
        if (tj) {
          const float cv = clean_val[static_cast<size_t>(e)][at];
          const int k = j - lo;
          const float before = e == 0 ? d.obs(k, i) : e == 1 ? d.act(k, i) : e == 2 ? d.rew(0, i) : d.next_obs(k, i);
          const float after = e == 0 ? out.obs(k, i) : e == 1 ? out.act(k, i) : e == 2 ? out.rew(0, i) : out.next_obs(k, i);
          const double s = g.scale_std(j);
          sb += (before - cv) * (before - cv) / (s * s);
          sa += (after - cv) * (after - cv) / (s * s);
          ++cnt;
        }
      }
      c.flagged += f;
      if (any_truth) {
        c.truth += tr;
        c.tp += f && tr;
        c.fp += f && !tr;
        c.fn += !f && tr;
      }
    }
    if (any_truth) {
      c.precision = c.tp + c.fp ? double(c.tp) / double(c.tp + c.fp) : 0.0;
      c.recall = c.tp + c.fn ? double(c.tp) / double(c.tp + c.fn) : 0.0;
      c.f1 = c.precision + c.recall > 0 ? 2 * c.precision * c.recall / (c.precision + c.recall) : 0.0;
      const double cp = c.channel_tp + c.channel_fp ? double(c.channel_tp) / double(c.channel_tp + c.channel_fp) : 0.0;
      const double cr = c.channel_tp + c.channel_fn ? double(c.channel_tp) / double(c.channel_tp + c.channel_fn) : 0.0;
      c.channel_f1 = cp + cr > 0 ? 2 * cp * cr / (cp + cr) : 0.0;
      c.rmse_before = cnt ? std::sqrt(sb / double(cnt)) : 0.0;
      c.rmse_after = cnt ? std::sqrt(sa / double(cnt)) : 0.0;
    }
    report->elements.push_back(c);
  }
  return out;
}

std::string RepairReport::json() const {
  nlohmann::json j = nlohmann::json::array();
  for (const auto& c : elements) {
    nlohmann::json e = {{"element", c.element}, {"checked", c.checked}, {"flagged", c.flagged},
                        {"channels_repaired", c.channels_repaired}};
    if (c.has_truth) {
      e["corrupted"] = c.truth;
      e["precision"] = c.precision;
      e["recall"] = c.recall;
      e["f1"] = c.f1;
      e["channel_f1"] = c.channel_f1;
      e["repair_rmse_before"] = c.rmse_before;
      e["repair_rmse_after"] = c.rmse_after;
    }
    j.push_back(e);
  }
  return j.dump();
}

}  // namespace rcfd
