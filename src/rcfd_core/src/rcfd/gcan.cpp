// rcfd_core: the GCAN model: the network, its diagnosis and repair of one sample, and its
// bundle format (see gcan.h).
#include "rcfd_core/rcfd/gcan.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>
#include <stdexcept>

#include "rcfd_core/autodiff/gemm.h"
#include "rcfd_core/autodiff/seed.h"
#include "rcfd_core/data/bundle.h"
#include "rcfd_core/rcfd/dag.h"
#include "rcfd_core/util/names.h"

namespace rcfd {

namespace {
std::string joint_of(const std::string& name) { return name.substr(0, name.find('/')); }
}  // namespace

namespace {
constexpr NamedValue<GcanConfig::Queries> kQueriesNames[] = {{GcanConfig::Queries::kIdentity, "identity"},
                                                             {GcanConfig::Queries::kFeatures, "features"}};
constexpr NamedValue<GcanConfig::Detection> kDetectionNames[] = {{GcanConfig::Detection::kScore, "score"},
                                                                 {GcanConfig::Detection::kEdges, "edges"}};
constexpr NamedValue<GcanConfig::Nodes> kNodesNames[] = {{GcanConfig::Nodes::kChannel, "channel"},
                                                         {GcanConfig::Nodes::kTransition, "transition"}};
}  // namespace

const char* gcan_queries_name(GcanConfig::Queries q) { return name_in(kQueriesNames, q); }
GcanConfig::Queries parse_gcan_queries(const std::string& name) { return value_named(kQueriesNames, name); }
const char* gcan_detection_name(GcanConfig::Detection d) { return name_in(kDetectionNames, d); }
GcanConfig::Detection parse_gcan_detection(const std::string& name) { return value_named(kDetectionNames, name); }
const char* gcan_nodes_name(GcanConfig::Nodes n) { return name_in(kNodesNames, n); }
GcanConfig::Nodes parse_gcan_nodes(const std::string& name) { return value_named(kNodesNames, name); }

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
  const int sender_in = cfg_.nodes == GcanConfig::Nodes::kTransition ? 2 * n_ : w + 1;
  id_ = ParamF("gcan.identity", d, n_);
  ws_ = ParamF("gcan.sender.weight", d, sender_in);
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
  uni(ws_, sender_in);
  uni(bs_, sender_in);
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
      const double a0 = std::clamp(x / (x + y), kPriorEdgeMin, kPriorEdgeMax);
      theta_.value(i, j) = static_cast<float>(std::log(a0 / (1 - a0)));
    }
  prior_am1_ = prior_a.array() - 1.0f;
  prior_bm1_ = prior_b.array() - 1.0f;
  eye_ = MatF::Identity(n_, n_);
  dag_mask_ = edge_mask();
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

Var Gcan::forward(TapeF& t, const MatF& X, const MatF& mask, Var* a0_out, Var* kl_out) {
  const Eigen::Index C = X.cols();
  if (X.rows() != cfg_.window + 1 || C % n_ != 0)
    shape_error("GCAN features", std::to_string(cfg_.window + 1) + " x (B*" + std::to_string(n_) + ")", X.rows(), C);
  if (mask.rows() != n_ || mask.cols() != C) shape_error("GCAN mask", shape_str(n_, C), mask.rows(), mask.cols());
  if (tile_.cols() != C) {
    tile_.setZero(n_, C);
    for (Eigen::Index c = 0; c < C; ++c) tile_(c % n_, c) = 1.0f;
  }
  const int dk = cfg_.key_dim;
  Var T = t.input(tile_);  // copied: one tape may hold forwards of several sizes
  Var id = t.param(id_);
  Var idt = t.matmul(id, T);
  Var x = t.constant(X);
  Var sender_in = x;
  if (cfg_.nodes == GcanConfig::Nodes::kTransition) {
    // every column (b, j) gets sample b's whole transition: current values, then known flags
    const int w = cfg_.window;
    transition_.resize(2 * n_, C);
    for (Eigen::Index c0 = 0; c0 < C; c0 += n_) {
      transition_.block(0, c0, n_, n_) = X.row(0).segment(c0, n_).transpose().replicate(1, n_);
      transition_.block(n_, c0, n_, n_) = X.row(w).segment(c0, n_).transpose().replicate(1, n_);
    }
    sender_in = t.constant(transition_);
  }
  Var h = t.relu(t.add(t.linear(t.param(ws_), sender_in, t.param(bs_)), idt));
  Var p = t.relu(t.add(t.linear(t.param(wr_), t.slice_rows(x, 1, cfg_.window - 1), t.param(br_)), idt));
  const bool from_features = cfg_.queries == GcanConfig::Queries::kFeatures;
  Var q = t.matmul(t.param(wq_), from_features ? p : id);
  Var k = t.matmul(t.param(wk_), h);
  Var e{};
  for (int hh = 0; hh < cfg_.heads; ++hh) {
    Var qh = t.slice_rows(q, hh * dk, dk), kh = t.slice_rows(k, hh * dk, dk);
    Var s = t.sigmoid(t.scale(from_features ? t.graph_scores(qh, kh, n_) : t.matmul(t.transpose(qh), kh),
                              static_cast<Real>(1.0 / std::sqrt(static_cast<double>(dk)))));
    e = hh == 0 ? s : t.add(e, s);
  }
  if (cfg_.heads > 1) e = t.scale(e, static_cast<Real>(1.0 / cfg_.heads));
  Var a0 = t.sigmoid(t.param(theta_));
  Var a0t = t.matmul(a0, T);
  Var ae = t.mul(a0t, e);  // A = A0 e, before the mask
  Var m = t.constant(mask);
  Var a = t.mul(ae, m);
  Var z = t.graph_aggregate(t.matmul(t.param(wv_), h), a, n_);
  if (a0_out) *a0_out = a0;
  if (kl_out) {
    // KL(Bernoulli(A) || Bernoulli(A0)) per allowed edge of every sample:
    // A log(A / A0) + (1 - A) log((1 - A) / (1 - A0)), with A / A0 = e
    const Real eps(kPriorLogEpsilon);
    Var one_minus_a = t.add_scalar(t.scale(ae, Real(-1)), Real(1));
    Var one_minus_a0 = t.add_scalar(t.scale(a0t, Real(-1)), Real(1));
    Var kl =
        t.add(t.mul(ae, t.log(t.add_scalar(e, eps))),
              t.mul(one_minus_a, t.sub(t.log(t.add_scalar(one_minus_a, eps)), t.log(t.add_scalar(one_minus_a0, eps)))));
    const double edges = static_cast<double>(mask.sum());
    *kl_out = t.scale(t.sum(t.mul(kl, m)), static_cast<Real>(edges > 0 ? 1.0 / edges : 0.0));
  }
  return out_.forward(t, t.concat_rows({z, p}));
}

Var Gcan::loss(TapeF& t, const MatF& X, const MatF& target, const MatF& mask, Var* pred_out,
               std::map<std::string, Var>* parts) {
  const Eigen::Index C = X.cols();
  if (target.rows() != 1 || target.cols() != C)
    shape_error("GCAN target", shape_str(1, C), target.rows(), target.cols());
  Var a0{}, kl{};
  const bool with_kl = cfg_.lambda_kl > 0;
  Var pred = forward(t, X, mask, &a0, with_kl ? &kl : nullptr);
  Var sl = t.smooth_l1(t.sub(pred, t.constant(target)), Real(1));
  Var lp;
  if (cfg_.trim > 0) {
    // per sample (n_ consecutive columns) its summed loss; keep the best-fitting ones
    const MatF& v = t.value(sl);
    const Eigen::Index B = C / n_;
    trim_loss_.resize(static_cast<size_t>(B));
    for (Eigen::Index b = 0; b < B; ++b) trim_loss_[static_cast<size_t>(b)] = v.middleCols(b * n_, n_).sum();
    const auto keep = std::max<Eigen::Index>(1, static_cast<Eigen::Index>(std::lround((1.0 - cfg_.trim) * B)));
    trim_sorted_ = trim_loss_;
    std::nth_element(trim_sorted_.begin(), trim_sorted_.begin() + (keep - 1), trim_sorted_.end());
    const float cut = trim_sorted_[static_cast<size_t>(keep - 1)];
    trim_keep_.setZero(1, C);
    Eigen::Index kept = 0;
    for (Eigen::Index b = 0; b < B && kept < keep; ++b)
      if (trim_loss_[static_cast<size_t>(b)] <= cut) {
        trim_keep_.middleCols(b * n_, n_).setOnes();
        ++kept;
      }
    lp = t.scale(t.sum(t.mul(sl, t.constant(trim_keep_))), static_cast<Real>(1.0 / static_cast<double>(kept * n_)));
  } else {
    lp = t.mean(sl);
  }
  // acyclicity over the edges the graph may have (no self-loops, the reward never sends)
  Var dag = dag_penalty(t, a0, dag_mask_, eye_);
  Var sparse = t.mean(a0);
  Var prior = t.scale(t.mean(t.add(t.mul(t.constant(prior_am1_), t.log(t.add_scalar(a0, Real(kPriorLogEpsilon)))),
                                   t.mul(t.constant(prior_bm1_),
                                         t.log(t.add_scalar(t.scale(a0, Real(-1)), Real(1 + kPriorLogEpsilon)))))),
                      Real(-1));
  Var total = t.add(lp, t.add(t.scale(dag, static_cast<Real>(cfg_.lambda_dag)),
                              t.add(t.scale(sparse, static_cast<Real>(cfg_.lambda_sparse)),
                                    t.scale(prior, static_cast<Real>(cfg_.lambda_prior)))));
  if (with_kl) total = t.add(total, t.scale(kl, static_cast<Real>(cfg_.lambda_kl)));
  if (pred_out) *pred_out = pred;
  if (parts) {
    (*parts)["gcan_pred"] = lp;
    (*parts)["gcan_dag"] = dag;
    (*parts)["gcan_sparse"] = sparse;
    (*parts)["gcan_prior"] = prior;
    if (with_kl) (*parts)["gcan_kl"] = kl;
  }
  return total;
}

namespace {
// C (m x n, leading dimension ldc) = op(A) op(B) (+ a bias per row, then relu) for predict()'s
// per-step products: rcfd's float32 kernel where the CPU has one and the shape suits it, else
// Eigen's product (which packs A again on every call: most of a step of a wide GCAN)
void step_product(bool ta, bool tb, int m, int n, int k, const float* A, int lda, const float* B, int ldb, float* C,
                  int ldc, const float* bias = nullptr, bool relu = false) {
  if (f32_kernel() != F32Kernel::kEigen && f32_worthwhile(m, n, k)) {
    gemm_f32(ta, tb, m, n, k, A, lda, B, ldb, C, ldc, /*accumulate=*/false, bias, relu);
    return;
  }
  using Stride = Eigen::OuterStride<>;
  const Eigen::Map<const MatF, 0, Stride> a(A, ta ? k : m, ta ? m : k, Stride(lda)),
      b(B, tb ? n : k, tb ? k : n, Stride(ldb));
  Eigen::Map<MatF, 0, Stride> c(C, m, n, Stride(ldc));
  // coefficient-based: no blocking buffers and no thread team (Eigen's blocked product allocates
  // them when it runs on more than one thread), so a prediction never allocates on any kernel
  if (ta && tb)
    c.noalias() = a.transpose().lazyProduct(b.transpose());
  else if (ta)
    c.noalias() = a.transpose().lazyProduct(b);
  else if (tb)
    c.noalias() = a.lazyProduct(b.transpose());
  else
    c.noalias() = a.lazyProduct(b);
  if (bias) c.colwise() += Eigen::Map<const VecF>(bias, m);
  if (relu) c = c.cwiseMax(0.0f);
}

// step_product of two whole column-major matrices into C (resized)
void step_product(const MatF& A, const MatF& B, MatF& C, const float* bias = nullptr, bool relu = false) {
  C.resize(A.rows(), B.cols());
  step_product(false, false, static_cast<int>(A.rows()), static_cast<int>(B.cols()), static_cast<int>(A.cols()),
               A.data(), static_cast<int>(A.rows()), B.data(), static_cast<int>(B.rows()), C.data(),
               static_cast<int>(C.rows()), bias, relu);
}
}  // namespace

void Gcan::predict(const MatF& feats, const MatF& mask, GcanWorkspace& w) const {
  const int d = cfg_.embed, dk = cfg_.key_dim, H = cfg_.heads;
  if (feats.rows() != cfg_.window + 1 || feats.cols() != n_)
    shape_error("GCAN::predict features", shape_str(cfg_.window + 1, n_), feats.rows(), feats.cols());
  const int n = n_, w1 = cfg_.window - 1;
  if (cfg_.nodes == GcanConfig::Nodes::kTransition) {
    // one embedding of the whole transition, shared by every sender but for its identity
    w.transition.resize(2 * n_);
    w.transition.head(n_) = feats.row(0).transpose();
    w.transition.tail(n_) = feats.row(cfg_.window).transpose();
    w.sent.resize(d);
    step_product(false, false, d, 1, 2 * n, ws_.value.data(), d, w.transition.data(), 2 * n, w.sent.data(), d,
                 bs_.value.data());
    w.h = (id_.value.colwise() + w.sent).cwiseMax(0.0f);
  } else {
    step_product(ws_.value, feats, w.h, bs_.value.data());
    w.h = (w.h + id_.value).cwiseMax(0.0f);
  }
  w.p.resize(d, n_);
  step_product(false, false, d, n, w1, wr_.value.data(), d, feats.data() + 1, static_cast<int>(feats.rows()),
               w.p.data(), d, br_.value.data());
  w.p = (w.p + id_.value).cwiseMax(0.0f);
  const bool from_features = cfg_.queries == GcanConfig::Queries::kFeatures;
  if (!frozen_ || from_features) step_product(wq_.value, from_features ? w.p : id_.value, w.id_plus);  // queries
  const MatF& queries = frozen_ && !from_features ? queries_ : w.id_plus;
  step_product(wk_.value, w.h, w.k);
  w.e.setZero(n_, n_);
  const float inv = 1.0f / std::sqrt(static_cast<float>(dk));
  w.a.resize(n_, n_);
  for (int hh = 0; hh < H; ++hh) {
    step_product(true, false, n, n, dk, queries.data() + hh * dk, static_cast<int>(queries.rows()),
                 w.k.data() + hh * dk, static_cast<int>(w.k.rows()), w.a.data(), n);
    w.e.array() += 1.0f / (1.0f + (-inv * w.a.array()).exp());
  }
  w.e /= static_cast<float>(H);
  if (frozen_)
    w.a = prior_edges_.array() * w.e.array() * mask.array();
  else
    w.a = (1.0f / (1.0f + (-theta_.value.array()).exp())) * w.e.array() * mask.array();
  step_product(wv_.value, w.h, w.v);
  w.zp.resize(2 * d, n_);
  step_product(false, true, d, n, n, w.v.data(), d, w.a.data(), n, w.zp.data(), 2 * d);
  w.zp.bottomRows(d) = w.p;
  const Linear &l1 = const_cast<Mlp&>(out_).layer(0), &l2 = const_cast<Mlp&>(out_).layer(1);
  step_product(l1.weight.value, w.zp, w.hid, l1.bias.value.data(), /*relu=*/true);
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
  {
    // params() hands out the parameters for training, mutable, and thaws the model: the bundle
    // takes them from a copy, which leaves this GCAN (frozen or not) as it is
    Gcan copy = *this;
    b.put(copy.params());
  }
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
  nlohmann::json c = {{"window", cfg_.window},
                      {"embed", cfg_.embed},
                      {"heads", cfg_.heads},
                      {"key_dim", cfg_.key_dim},
                      {"hidden", cfg_.hidden},
                      {"obs_dim", obs_dim_},
                      {"act_dim", act_dim_},
                      {"edge_weight", cfg_.edge_weight},
                      {"false_alarm", cfg_.false_alarm},
                      {"queries", gcan_queries_name(cfg_.queries)},
                      {"detection", gcan_detection_name(cfg_.detection)},
                      {"nodes", gcan_nodes_name(cfg_.nodes)},
                      {"action_check_model", action_check_model_name(cfg_.action_check_model)},
                      {"obs_names", obs_names_}};
  b.metadata["rcfd.gcan.config"] = c.dump();
  if (!action_check.empty()) {
    const ActionCheck& ac = action_check;
    b.tensors["gcan.action_check.s_mean"] = ac.s_mean;
    b.tensors["gcan.action_check.s_std"] = ac.s_std;
    b.tensors["gcan.action_check.d_std"] = ac.d_std;
    if (ac.model == ActionCheck::Model::kMlp) {
      MatF norm(2, act_dim_);
      norm.row(0) = ac.a_mean.transpose();
      norm.row(1) = ac.a_std.transpose();
      b.tensors["gcan.action_check.a_norm"] = norm;
      b.put(const_cast<ActionCheck&>(ac).params());
    } else {
      b.tensors["gcan.action_check.weights"] = ac.weights;
    }
    MatF per(5, act_dim_);
    per.row(0) = ac.a_lo.transpose();
    per.row(1) = ac.a_hi.transpose();
    per.row(2) = ac.median.transpose();
    per.row(3) = ac.threshold.transpose();
    per.row(4) = ac.low.transpose();
    b.tensors["gcan.action_check.channels"] = per;
    b.metadata["rcfd.gcan.action_check"] = nlohmann::json{
        {"model", action_check_model_name(ac.model)},
        {"hidden", ac.model == ActionCheck::Model::kMlp ? ac.nets[0].config().hidden : std::vector<int>{}},
        {"used", ac.used},
        {"check_recall", ac.check_recall},
        {"check_false_alarm", ac.check_false_alarm},
        {"gcan_recall", ac.gcan_recall},
        {"gcan_false_alarm",
         ac.gcan_false_alarm}}.dump();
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
  // bundles written before these options existed used identity queries and the GDN score
  cfg.queries = parse_gcan_queries(c.value("queries", std::string("identity")));
  cfg.detection = parse_gcan_detection(c.value("detection", std::string("score")));
  cfg.nodes = parse_gcan_nodes(c.value("nodes", std::string("channel")));
  cfg.action_check_model = parse_action_check_model(c.value("action_check_model", std::string("quadratic")));
  const int od = c.at("obs_dim").get<int>(), ad = c.at("act_dim").get<int>();
  const int64_t nodes = int64_t{od} + ad + 1;
  b.check_layer_sizes("rcfd.gcan.config embed, hidden", {cfg.window + 1, cfg.embed, cfg.hidden, cfg.embed});
  b.check_layer_sizes("rcfd.gcan.config heads x key_dim", {cfg.embed, int64_t{cfg.heads} * cfg.key_dim});
  b.check_layer_sizes("rcfd.gcan.config obs_dim, act_dim", {nodes, nodes});
  Gcan g(cfg, od, ad, c.at("obs_names").get<std::vector<std::string>>(), 0);
  b.get(g.params());
  auto take = [&](const char* name, MatF& dst, Eigen::Index r, Eigen::Index cc) {
    const MatF& m = b.tensor(name);
    if (m.rows() != r || m.cols() != cc)
      shape_error(std::string("bundle tensor ") + name, shape_str(r, cc), m.rows(), m.cols());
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
  if (b.tensors.count("gcan.action_check.channels")) {
    ActionCheck& ac = g.action_check;
    const int od = g.obs_dim_, ad = g.act_dim_;
    const auto meta = nlohmann::json::parse(b.meta("rcfd.gcan.action_check"));
    // bundles written before the network existed hold the quadratic fit
    try {
      ac.model = parse_action_check_model(meta.value("model", std::string("quadratic")));
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error("bundle metadata rcfd.gcan.action_check: model " + std::string(e.what()));
    }
    take("gcan.action_check.s_mean", tmp, od, 1);
    ac.s_mean = tmp.col(0);
    take("gcan.action_check.s_std", tmp, od, 1);
    ac.s_std = tmp.col(0);
    take("gcan.action_check.d_std", tmp, od, 1);
    ac.d_std = tmp.col(0);
    if (ac.model == ActionCheck::Model::kMlp) {
      const MlpConfig mc = ActionCheck::network_config(od, ad, meta.at("hidden").get<std::vector<int>>());
      std::vector<int64_t> sizes{mc.in};
      for (int h : mc.hidden) sizes.push_back(h);
      sizes.push_back(mc.out);
      b.check_layer_sizes("rcfd.gcan.action_check hidden", sizes);
      for (int k = 0; k < 2; ++k) ac.nets.emplace_back("gcan.action_check.net" + std::to_string(k), mc);
      b.get(ac.params());
      take("gcan.action_check.a_norm", tmp, 2, ad);
      ac.a_mean = tmp.row(0).transpose();
      ac.a_std = tmp.row(1).transpose();
    } else {
      take("gcan.action_check.weights", ac.weights, ActionCheck::feature_count(od), ad);
    }
    take("gcan.action_check.channels", tmp, 5, ad);
    ac.a_lo = tmp.row(0).transpose();
    ac.a_hi = tmp.row(1).transpose();
    ac.median = tmp.row(2).transpose();
    ac.threshold = tmp.row(3).transpose();
    ac.low = tmp.row(4).transpose();
    ac.used = meta.at("used");
    ac.check_recall = meta.at("check_recall");
    ac.check_false_alarm = meta.at("check_false_alarm");
    ac.gcan_recall = meta.at("gcan_recall");
    ac.gcan_false_alarm = meta.at("gcan_false_alarm");
  }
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

float Gcan::element_ratio(int grp, const VecF& scores, float threshold_factor) const {
  const int lo = group_begin(grp), hi = group_end(grp);
  float agg = 0, ch = 0;
  for (int j = lo; j < hi; ++j) {
    agg += std::clamp(scores(j), 0.0f, kScoreClip);
    ch = std::max(ch,
                  scores(j) / (threshold_factor * std::max(stats[static_cast<size_t>(j)].threshold, kThresholdFloor)));
  }
  agg /= static_cast<float>(hi - lo);
  return std::max(agg / (threshold_factor * std::max(group_threshold[grp], kThresholdFloor)), ch);
}

float Gcan::ratio_of(int grp, const GcanWorkspace& w, float threshold_factor) const {
  return element_ratio(grp, w.scores, threshold_factor);
}

float Gcan::misfit(unsigned groups, const GcanWorkspace& w) const {
  float sum = 0;
  for (int grp = 0; grp < 3; ++grp)
    if (groups & (1u << grp))
      for (int j = group_begin(grp); j < group_end(grp); ++j)
        sum += std::clamp(w.scores(j) / std::max(stats[static_cast<size_t>(j)].threshold, kThresholdFloor), 0.0f,
                          kMisfitRatioClip);
  return sum;
}

int Gcan::diagnose_in_better_past(MatF& feats, MatF* alt, const MatF& mask, unsigned groups, GcanWorkspace& ws,
                                  GcanWorkspace& ws_alt, bool* used_alt, float threshold_factor) const {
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
      use_alt = misfit(groups, ws_alt) < misfit(groups, ws);
    }
  }
  if (used_alt) *used_alt = use_alt;
  return use_alt ? diagnose(*alt, mask, groups, ws_alt, /*scored=*/true, threshold_factor)
                 : diagnose(feats, mask, groups, ws, /*scored=*/true, threshold_factor);
}

int Gcan::worst_element(unsigned candidates, const GcanWorkspace& w, float threshold_factor) const {
  int best = -1;
  float best_ratio = 1.0f;
  for (int grp = 0; grp < 3; ++grp) {
    if (!(candidates & (1u << grp))) continue;
    bool forced = false;
    for (int j = group_begin(grp); j < group_end(grp); ++j) forced = forced || w.forced[static_cast<size_t>(j)];
    const float ratio = forced ? std::numeric_limits<float>::max() : element_ratio(grp, w.scores, threshold_factor);
    if (ratio > best_ratio) {
      best_ratio = ratio;
      best = grp;
    }
  }
  return best;
}

int Gcan::repair_element(MatF& feats, const MatF& base_mask, int grp, GcanWorkspace& w) const {
  const int lo = group_begin(grp), hi = group_end(grp), wr = cfg_.window;
  int argmax = lo;
  for (int j = lo; j < hi; ++j) {
    if (w.scores(j) > w.scores(argmax)) argmax = j;
    if (w.scores(j) > stats[static_cast<size_t>(j)].low || w.forced[static_cast<size_t>(j)])
      w.flags[static_cast<size_t>(j)] = 1;
  }
  w.flags[static_cast<size_t>(argmax)] = 1;
  // the whole element is suspect: predicted with its current values hidden (their past stays)
  w.cur.resize(n_);
  for (int j = lo; j < hi; ++j) {
    w.cur(j) = feats(0, j);
    w.known(j) = feats(wr, j);
    feats(0, j) = 0.0f;
    feats(wr, j) = 0.0f;
  }
  predict(feats, base_mask, w);
  int count = 0;
  for (int j = lo; j < hi; ++j) {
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
  return count;
}

int Gcan::diagnose(MatF& feats, const MatF& base_mask, unsigned groups, GcanWorkspace& w, bool scored,
                   float threshold_factor) const {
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
        if (!w.flags[static_cast<size_t>(j)])
          w.scores(j) = channel_score(j, std::abs(w.pred(j) - feats(0, j)), w.dev(j));
    }
    const int best = worst_element(groups & ~flagged_groups, w, threshold_factor);
    if (best < 0) break;
    flagged_groups |= 1u << best;
    count += repair_element(feats, base_mask, best, w);
  }
  return count;
}

}  // namespace rcfd
