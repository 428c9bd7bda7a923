// rcfd_core: the inverse-dynamics action check (see action_check.h).
#include "rcfd_core/rcfd/action_check.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <stdexcept>

#include "rcfd_core/autodiff/seed.h"
#include "rcfd_core/optim/optim.h"
#include "rcfd_core/rcfd/gcan.h"
#include "rcfd_core/rcfd/robust_stats.h"
#include "rcfd_core/rcfd/transition_graph.h"
#include "rcfd_core/util/names.h"

namespace rcfd {

namespace {
constexpr NamedValue<ActionCheck::Model> kModelNames[] = {{ActionCheck::Model::kMlp, "mlp"},
                                                          {ActionCheck::Model::kQuadratic, "quadratic"}};
}  // namespace

const char* action_check_model_name(ActionCheck::Model m) { return name_in(kModelNames, m); }
ActionCheck::Model parse_action_check_model(const std::string& name) { return value_named(kModelNames, name); }

MlpConfig ActionCheck::network_config(int obs_dim, int act_dim, const std::vector<int>& hidden) {
  MlpConfig mc;
  mc.in = 2 * obs_dim;
  mc.hidden = hidden;
  mc.out = 2 * act_dim;
  return mc;
}

ParamList ActionCheck::params() {
  ParamList p;
  for (Mlp& n : nets) n.collect(p);
  return p;
}

void ActionCheck::predict(const float* s, const float* s_next, Eigen::Index row, Work& w) const {
  const int od = obs_dim(), m = 2 * od;
  if (model == Model::kMlp) {
    const int ad = static_cast<int>(a_mean.size());
    w.f.resize(m);
    for (int j = 0; j < od; ++j) {
      w.f(j) = (s[j] - s_mean(j)) / s_std(j);
      w.f(od + j) = (s_next[j] - s[j]) / d_std(j);
    }
    w.out.resize(2 * ad);
    nets[static_cast<size_t>(net_for(row))].infer(w.f, w.out);
    w.a_hat.resize(ad);
    w.scale.resize(ad);
    for (int j = 0; j < ad; ++j) {
      w.a_hat(j) = a_mean(j) + a_std(j) * w.out(j);
      w.scale(j) = a_std(j) * std::exp(std::clamp(w.out(ad + j), kActionCheckLogScaleMin, kActionCheckLogScaleMax));
    }
    return;
  }
  VecF& f = w.f;
  f.resize(feature_count(od));
  f(0) = 1.0f;
  for (int j = 0; j < od; ++j) {
    f(1 + j) = (s[j] - s_mean(j)) / s_std(j);
    f(1 + od + j) = (s_next[j] - s[j]) / d_std(j);
  }
  int k = 1 + m;
  for (int i = 0; i < m; ++i)
    for (int j = i; j < m; ++j) f(k++) = f(1 + i) * f(1 + j);
  w.a_hat.noalias() = weights.transpose() * f;
  w.scale = VecF::Ones(w.a_hat.size());
}

bool ActionCheck::check(const float* s, const float* s_next, const float* a, Eigen::Index row, Work& w,
                        std::vector<uint8_t>& repair) const {
  predict(s, s_next, row, w);
  const int ad = static_cast<int>(w.a_hat.size());
  repair.assign(static_cast<size_t>(ad), 0);
  if (model == Model::kMlp) {
    w.term.resize(ad);
    float score = 0;
    for (int j = 0; j < ad; ++j) score += w.term(j) = std::abs(w.a_hat(j) - a[j]) / (w.scale(j) * median(j));
    if (!(score > threshold(0))) return false;
    for (int j = 0; j < ad; ++j) repair[static_cast<size_t>(j)] = w.term(j) > low(j);
    return true;
  }
  bool any = false;
  for (int j = 0; j < ad; ++j) any = any || std::abs(w.a_hat(j) - a[j]) > threshold(j);
  if (any)
    for (int j = 0; j < ad; ++j) repair[static_cast<size_t>(j)] = std::abs(w.a_hat(j) - a[j]) > low(j);
  return any;
}

namespace {

// the normalisation of the state and of its change over one step, on the training transitions,
// and the log's action range
void fit_normalisation(ActionCheck& ac, const Dataset& d, const std::vector<Eigen::Index>& fit_idx) {
  const int od = d.obs_dim();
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
  ac.s_std = (s2 / cnt - ac.s_mean.cwiseProduct(ac.s_mean)).cwiseMax(0.0f).cwiseSqrt().cwiseMax(kActionCheckStdFloor);
  dm /= cnt;
  ac.d_std = (d2 / cnt - dm.cwiseProduct(dm)).cwiseMax(0.0f).cwiseSqrt().cwiseMax(kActionCheckStdFloor);
  ac.a_lo = d.act.rowwise().minCoeff();
  ac.a_hi = d.act.rowwise().maxCoeff();
}

// ridge least squares through the normal equations, accumulated in blocks
void fit_weights(ActionCheck& ac, const Dataset& d, const std::vector<Eigen::Index>& idx) {
  const int ad = d.act_dim(), nf = ActionCheck::feature_count(d.obs_dim());
  ActionCheck::Work w;
  MatD gram = MatD::Zero(nf, nf), rhs = MatD::Zero(nf, ad);
  constexpr Eigen::Index kBlock = 2048;
  MatD fb(nf, kBlock), ab(ad, kBlock);
  for (size_t start = 0; start < idx.size(); start += kBlock) {
    const Eigen::Index len = static_cast<Eigen::Index>(std::min<size_t>(kBlock, idx.size() - start));
    for (Eigen::Index c = 0; c < len; ++c) {
      const Eigen::Index i = idx[start + static_cast<size_t>(c)];
      ac.predict(d.obs.col(i).data(), d.next_obs.col(i).data(), i, w);
      fb.col(c) = w.f.cast<double>();
      ab.col(c) = d.act.col(i).cast<double>();
    }
    gram.selfadjointView<Eigen::Lower>().rankUpdate(fb.leftCols(len));
    rhs.noalias() += fb.leftCols(len) * ab.leftCols(len).transpose();
  }
  gram.triangularView<Eigen::StrictlyUpper>() = gram.transpose();
  gram.diagonal().array() += kActionCheckRidge * gram.diagonal().mean();
  ac.weights = gram.ldlt().solve(rhs).cast<float>();
}

// the Laplace negative log-likelihood of targets y under a network's output (mu; log b), mean
// over channels and batch
Var laplace_nll(TapeF& t, Var out, Var y, int ad) {
  Var log_b = t.clamp(t.slice_rows(out, ad, ad), kActionCheckLogScaleMin, kActionCheckLogScaleMax);
  return t.mean(t.add(t.mul(t.abs(t.sub(t.slice_rows(out, 0, ad), y)), t.exp(t.scale(log_b, -1.0f))), log_b));
}

// the two cross-fitted networks of the kMlp check: network k trains on the rows of fit_idx whose
// index has parity k, and keeps the checkpoint with the best held-out (calib_idx) likelihood
void fit_networks(ActionCheck& ac, const Dataset& d, const std::vector<Eigen::Index>& fit_idx,
                  const std::vector<Eigen::Index>& calib_idx, const GcanConfig& cfg, uint64_t seed) {
  const int od = d.obs_dim(), ad = d.act_dim();
  VecF am = VecF::Zero(ad), a2 = VecF::Zero(ad);
  for (Eigen::Index i : fit_idx) {
    am += d.act.col(i);
    a2 += d.act.col(i).cwiseAbs2();
  }
  am /= static_cast<float>(fit_idx.size());
  ac.a_mean = am;
  ac.a_std = (a2 / static_cast<float>(fit_idx.size()) - am.cwiseAbs2())
                 .cwiseMax(0.0f)
                 .cwiseSqrt()
                 .cwiseMax(kActionCheckStdFloor);
  const auto inputs = [&](const std::vector<Eigen::Index>& rows, MatF& z, MatF& y) {
    z.resize(2 * od, static_cast<Eigen::Index>(rows.size()));
    y.resize(ad, z.cols());
    for (Eigen::Index c = 0; c < z.cols(); ++c) {
      const Eigen::Index i = rows[static_cast<size_t>(c)];
      z.col(c).head(od) = (d.obs.col(i) - ac.s_mean).cwiseQuotient(ac.s_std);
      z.col(c).tail(od) = (d.next_obs.col(i) - d.obs.col(i)).cwiseQuotient(ac.d_std);
      y.col(c) = (d.act.col(i) - ac.a_mean).cwiseQuotient(ac.a_std);
    }
  };
  MatF zv, yv;
  inputs(calib_idx, zv, yv);
  Rng rng(derive_seed(seed, SeedPurpose::kActionCheckModel));
  const MlpConfig mc = ActionCheck::network_config(od, ad, cfg.action_check_hidden);
  ac.nets.clear();
  TapeF t;
  for (int k = 0; k < 2; ++k) {
    std::vector<Eigen::Index> rows;
    for (Eigen::Index i : fit_idx)
      if (i % 2 == k) rows.push_back(i);
    MatF z, y;
    inputs(rows, z, y);
    Mlp net("gcan.action_check.net" + std::to_string(k), mc);
    net.init(rng);
    ParamList p;
    net.collect(p);
    Adam opt(p, AdamConfig{kActionCheckLr});
    MatF xb(z.rows(), kActionCheckBatch), yb(ad, kActionCheckBatch);
    double best = std::numeric_limits<double>::infinity();
    std::vector<MatF> kept;
    for (int step = 1; step <= cfg.action_check_steps; ++step) {
      for (int c = 0; c < kActionCheckBatch; ++c) {
        const auto r = static_cast<Eigen::Index>(rng.index(static_cast<uint64_t>(z.cols())));
        xb.col(c) = z.col(r);
        yb.col(c) = y.col(r);
      }
      t.reset();
      t.backward(laplace_nll(t, net.forward(t, t.constant(xb)), t.constant(yb), ad));
      opt.step();
      if (step % kActionCheckValidateEvery != 0 && step != cfg.action_check_steps) continue;
      t.reset();
      const double v = t.scalar(laplace_nll(t, net.forward(t, t.constant(zv), /*frozen=*/true), t.constant(yv), ad));
      if (v < best) {
        best = v;
        kept.clear();
        for (const ParamF* q : p) kept.push_back(q->value);
      }
    }
    for (size_t q = 0; q < p.size(); ++q) p[q]->value = kept[q];
    ac.nets.push_back(std::move(net));
  }
}

VecF mean_action(const Dataset& d, const std::vector<Eigen::Index>& idx) {
  VecF amean = VecF::Zero(d.act_dim());
  for (Eigen::Index i : idx) amean += d.act.col(i);
  amean /= static_cast<float>(idx.size());
  return amean;
}

// The fences on the held-out residuals (their actions may be corrupted: the fence reads the
// spread from the lower half); returns the held-out R^2, the mean over channels.
double calibrate_fences(ActionCheck& ac, const Dataset& d, const std::vector<Eigen::Index>& calib_idx,
                        const VecF& amean, double f_alarm) {
  const int ad = d.act_dim();
  const bool mlp = ac.model == ActionCheck::Model::kMlp;
  ActionCheck::Work w;
  std::vector<std::vector<float>> res(static_cast<size_t>(ad));
  std::vector<double> sse(static_cast<size_t>(ad), 0.0), sst(static_cast<size_t>(ad), 0.0);
  for (Eigen::Index i : calib_idx) {
    ac.predict(d.obs.col(i).data(), d.next_obs.col(i).data(), i, w);
    for (int j = 0; j < ad; ++j) {
      const float r = w.a_hat(j) - d.act(j, i);
      res[static_cast<size_t>(j)].push_back(std::abs(r) / w.scale(j));
      sse[static_cast<size_t>(j)] += double(r) * r;
      sst[static_cast<size_t>(j)] += double(d.act(j, i) - amean(j)) * (d.act(j, i) - amean(j));
    }
  }
  ac.median = VecF::Zero(ad);
  ac.threshold = VecF::Zero(ad);
  ac.low = VecF::Zero(ad);
  double r2 = 0;
  for (int j = 0; j < ad; ++j) {
    auto& x = res[static_cast<size_t>(j)];
    const float med = quantile_of(x, 0.5);
    ac.median(j) = med;
    // contacts give the residuals a heavier tail than a half-normal's (on the HalfCheetah log a
    // Gaussian fence flagged 25 % of the clean held-out actions): a Laplace fence, |r| ~ Exp(b),
    // Q50 - Q25 = b ln(3/2), q-quantile -b ln(1 - q)
    const float b = (med - quantile_of(x, 0.25)) / static_cast<float>(std::log(kLaplaceQuartileRatio));
    if (mlp) {
      // |a - mu| / b_net over b (the spread the network's b leaves, 1 if b were exact) is Exp(1) on
      // clean transitions; the transition's score sums ad of them: a Gamma(ad, 1) fence
      ac.median(j) = std::max(b, kActionCheckStdFloor);
      ac.threshold(j) = static_cast<float>(erlang_upper_quantile(ad, kFalseAlarmSplit * f_alarm));
      ac.low(j) = -static_cast<float>(std::log(kActionCheckLowTail));
    } else {
      ac.threshold(j) = -b * static_cast<float>(std::log(kFalseAlarmSplit * f_alarm / ad));
      ac.low(j) = -b * static_cast<float>(std::log(kActionCheckLowTail));
    }
    r2 += (sst[static_cast<size_t>(j)] > 0 ? 1 - sse[static_cast<size_t>(j)] / sst[static_cast<size_t>(j)] : 0) / ad;
  }
  return r2;
}

// the two detectors on the held-out transitions, as logged and with synthetic corruption: fills
// the check's and the GCAN's held-out recall and false-alarm rates and decides ActionCheck::used
void compare_with_gcan(Gcan& g, const Dataset& d, const std::vector<Eigen::Index>& calib_idx, const VecF& amean,
                       const EpisodeIndex& idx, uint64_t seed) {
  ActionCheck& ac = g.action_check;
  const int od = d.obs_dim(), ad = d.act_dim();
  VecF astd = VecF::Zero(ad);
  for (Eigen::Index i : calib_idx) astd += (d.act.col(i) - amean).cwiseAbs2();
  astd = (astd / static_cast<float>(calib_idx.size())).cwiseSqrt();
  Rng rng(derive_seed(seed, SeedPurpose::kActionCheck));
  const int n = g.nodes(), w = g.config().window;
  MatF feats(w + 1, n), full = g.edge_mask(), act = d.act;
  GcanWorkspace ws;
  ActionCheck::Work acw;
  std::vector<uint8_t> rep_flags;
  size_t cf = 0, cr = 0, gf = 0, gr = 0;
  for (Eigen::Index i : calib_idx) {
    for (int pass = 0; pass < 2; ++pass) {
      if (pass == 1)
        for (int j = 0; j < ad; ++j)
          act(j, i) = d.act(j, i) + static_cast<float>(rng.uniform(-kActionCheckNoise, kActionCheckNoise)) * astd(j);
      const bool c = ac.check(d.obs.col(i).data(), d.next_obs.col(i).data(), act.col(i).data(), i, acw, rep_flags);
      fill_graph(g, d.next_obs, i, i, d.obs, act, d.rew, idx, feats);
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
}

// RCFD_GCAN_DEBUG: the check's fit and its comparison with the GCAN, on stderr
void debug_print(const ActionCheck& ac, double r2) {
  if (!std::getenv("RCFD_GCAN_DEBUG")) return;
  std::fprintf(stderr,
               "action check (%s): R2 %.3f, held-out recall %.3f false alarms %.3f; GCAN recall %.3f false alarms "
               "%.3f; used %d\n",
               action_check_model_name(ac.model), r2, ac.check_recall, ac.check_false_alarm, ac.gcan_recall,
               ac.gcan_false_alarm, ac.used);
  for (Eigen::Index j = 0; j < ac.median.size(); ++j)
    std::fprintf(stderr, "  action %d median %.4f threshold %.4f low %.4f\n", static_cast<int>(j), ac.median(j),
                 ac.threshold(j), ac.low(j));
}

}  // namespace

double fit_action_check(Gcan& g, const Dataset& d, const std::vector<Eigen::Index>& fit_idx,
                        const std::vector<Eigen::Index>& calib_idx, const EpisodeIndex& idx, uint64_t seed) {
  ActionCheck& ac = g.action_check;
  const int nf = ActionCheck::feature_count(d.obs_dim());
  ac = ActionCheck{};
  ac.model = g.config().action_check_model;
  if (fit_idx.size() < kActionCheckSamplesPerFeature * static_cast<size_t>(nf) ||
      calib_idx.size() < kActionCheckMinCalibration) {
    ac = ActionCheck{};  // too little data for the fit: the GCAN alone judges actions
    ac.model = g.config().action_check_model;
    return 0.0;
  }
  fit_normalisation(ac, d, fit_idx);
  // (a second fit without the transitions the first one flags found more corrupted actions, F1
  // 0.851 -> 0.881 on the HalfCheetah action log, but its tighter bulk left the contact tail further
  // out: clean actions flagged 4,450 -> 6,052 on the observation log, 3,864 -> 7,286 on Hopper's)
  if (ac.model == ActionCheck::Model::kMlp)
    fit_networks(ac, d, fit_idx, calib_idx, g.config(), seed);
  else
    fit_weights(ac, d, fit_idx);
  const VecF amean = mean_action(d, calib_idx);
  const double r2 = calibrate_fences(ac, d, calib_idx, amean, g.config().false_alarm);
  compare_with_gcan(g, d, calib_idx, amean, idx, seed);
  debug_print(ac, r2);
  return r2;
}

double fit_action_check(Gcan& g, const Dataset& d, const std::vector<Eigen::Index>& fit_idx,
                        const std::vector<Eigen::Index>& calib_idx, const EpisodeIndex& idx, uint64_t seed,
                        FittedActionCheck& fitted) {
  if (!fitted.valid || fitted.seed != seed || fitted.fit_rows != fit_idx.size() ||
      fitted.calib_rows != calib_idx.size()) {
    fitted.r2 = fit_action_check(g, d, fit_idx, calib_idx, idx, seed);
    fitted.check = g.action_check;
    fitted.seed = seed;
    fitted.fit_rows = fit_idx.size();
    fitted.calib_rows = calib_idx.size();
    fitted.valid = true;
    return fitted.r2;
  }
  g.action_check = fitted.check;
  if (!g.action_check.empty()) {
    compare_with_gcan(g, d, calib_idx, mean_action(d, calib_idx), idx, seed);
    debug_print(g.action_check, fitted.r2);
  }
  return fitted.r2;
}

}  // namespace rcfd
