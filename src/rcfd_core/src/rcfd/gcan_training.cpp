// rcfd_core: training the GCAN (see gcan_training.h).
#include "rcfd_core/rcfd/gcan_training.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <set>
#include <stdexcept>
#include <string>

#include "rcfd_core/autodiff/seed.h"
#include "rcfd_core/optim/optim.h"
#include "rcfd_core/rcfd/calibration.h"
#include "rcfd_core/rcfd/episode_index.h"
#include "rcfd_core/rcfd/transition_graph.h"

namespace rcfd {

namespace {
constexpr int64_t kCurveEvery = 100;  // steps between points of the loss curve (and progress calls)
}  // namespace

void split_holdout(const Dataset& d, double holdout, std::vector<Eigen::Index>& train_idx,
                   std::vector<Eigen::Index>& hold_idx) {
  std::vector<uint32_t> eps(d.episode.begin(), d.episode.end());
  std::sort(eps.begin(), eps.end());
  eps.erase(std::unique(eps.begin(), eps.end()), eps.end());
  std::set<uint32_t> held;
  for (size_t r = 0; r < eps.size(); ++r)
    if (std::floor((r + 1) * holdout) > std::floor(r * holdout)) held.insert(eps[r]);
  for (Eigen::Index i = 0; i < d.size(); ++i)
    (held.count(d.episode[static_cast<size_t>(i)]) ? hold_idx : train_idx).push_back(i);
  if (train_idx.empty() || hold_idx.empty()) {  // too few episodes: split transitions instead
    train_idx.clear();
    hold_idx.clear();
    for (Eigen::Index i = 0; i < d.size(); ++i)
      (i % static_cast<Eigen::Index>(std::lround(1.0 / holdout)) == 0 ? hold_idx : train_idx).push_back(i);
  }
}

void sample_graph(const Gcan& g, const Dataset& d, const EpisodeIndex& idx, Eigen::Index i, Rng& rng,
                  Eigen::Ref<MatF> blk, Eigen::Ref<MatF> target, Eigen::Ref<MatF> mask) {
  const GcanConfig& cfg = g.config();
  const int n = g.nodes(), od = g.obs_dim(), w = cfg.window;
  fill_graph(g, d.next_obs, i, i, d.obs, d.act, d.rew, idx, blk);
  target = blk.row(0);
  mask.diagonal().setZero();
  mask.col(n - 1).setZero();  // the reward never sends (the runtime does not know it)
  const double u = rng.uniform();
  auto hide = [&](int j) {
    blk(0, j) = 0.0f;
    blk(w, j) = 0.0f;
  };
  if (u < cfg.sender_drop * kWholeObservationShare) {
    for (int j = 0; j < od; ++j) hide(j);
  } else if (u < cfg.sender_drop) {
    for (int j = 0; j < od; ++j)
      if (rng.uniform() < kHideChannelRate) hide(j);
  }
  if (rng.uniform() < kHideActionRate)
    for (int j = od; j < n - 1; ++j) hide(j);
}

namespace {

// minimises L_consistency on random batches of train_idx for cfg.steps steps (or until *stop)
void fit_network(Gcan& g, const Dataset& d, const EpisodeIndex& idx, const std::vector<Eigen::Index>& train_idx,
                 Rng& rng, GcanTrainReport& rep, const std::function<void(int64_t, double)>& progress,
                 const std::atomic<bool>* stop) {
  const GcanConfig& cfg = g.config();
  const int n = g.nodes(), w = cfg.window;
  ParamList params = g.params();
  Adam opt(params, AdamConfig{cfg.lr});
  TapeF t;
  const int B = cfg.batch;
  const Eigen::Index cols = static_cast<Eigen::Index>(B) * n;
  MatF X(w + 1, cols), target(1, cols), mask(n, cols);
  for (int64_t step = 1; step <= cfg.steps; ++step) {
    mask.setOnes();
    for (int b = 0; b < B; ++b) {
      const Eigen::Index i = train_idx[rng.index(train_idx.size())];
      const Eigen::Index c0 = static_cast<Eigen::Index>(b) * n;
      sample_graph(g, d, idx, i, rng, X.middleCols(c0, n), target.middleCols(c0, n), mask.middleCols(c0, n));
    }
    t.reset();
    std::map<std::string, Var> parts;
    Var l = g.loss(t, X, target, mask, nullptr, &parts);
    t.backward(t.scale(l, static_cast<Real>(cfg.lambda_consistency)));
    clip_grad_norm(params, kGcanGradClip);
    opt.step();
    rep.final_loss = t.scalar(l);
    rep.final_pred_loss = t.scalar(parts["gcan_pred"]);
    rep.dag = t.scalar(parts["gcan_dag"]);
    if (!std::isfinite(rep.final_loss))
      throw std::runtime_error("GCAN: the loss became non-finite at step " + std::to_string(step));
    if (step % kCurveEvery == 0 || step == cfg.steps) {
      rep.curve.emplace_back(step, rep.final_loss);
      if (progress) progress(step, rep.final_loss);
    }
    rep.steps = step;
    if (stop && stop->load()) break;
  }
}

}  // namespace

GcanConfig select_training_set(const GcanConfig& cfg, const Dataset& d, const EpisodeIndex& idx,
                               std::vector<Eigen::Index>& train_idx, size_t& certified_count) {
  // the trimmed loss is for a training set nothing certified (on certified clean data it would
  // only drop the hard, legitimate samples: the regimes that hide channels)
  GcanConfig gc = cfg;
  certified_count = 0;
  if (cfg.duplicates) {
    std::vector<Eigen::Index> certified = idx.certified_among(d, train_idx);
    if (certified.size() * kCertifiedShareDivisor >= train_idx.size()) {
      certified_count = certified.size();
      train_idx = std::move(certified);
      gc.trim = 0;
    }
  }
  return gc;
}

void calibrate_gcan(Gcan& g, const Dataset& d, const EpisodeIndex& idx, const std::vector<Eigen::Index>& train_idx,
                    const std::vector<Eigen::Index>& hold_idx, bool duplicates, Rng& rng, uint64_t seed,
                    GcanTrainReport& rep, FittedActionCheck* check) {
  // calibration on the held-out transitions whose whole context is certified clean, when
  // duplicates and there are enough of them; else on all held-out transitions
  const std::vector<Eigen::Index> clean = duplicates ? idx.certified_among(d, hold_idx) : std::vector<Eigen::Index>{};
  rep.calibration_clean = duplicates && clean.size() >= kMinCleanCalibration;
  const std::vector<Eigen::Index>& calib = rep.calibration_clean ? clean : hold_idx;
  rep.calibration_samples = calib.size();
  calibrate_scores(g, d, idx, hold_idx, calib, rep.calibration_clean);
  fit_repair_weights(g, d, idx, calib, rng);  // the training's generator, continued
  // calibrated where the held-out states are certified clean (a corrupted state would make its
  // clean action look inconsistent)
  rep.action_check_r2 = check ? fit_action_check(g, d, train_idx, calib, idx, seed, *check)
                              : fit_action_check(g, d, train_idx, calib, idx, seed);
}

Gcan train_gcan(const Dataset& d, const GcanConfig& cfg, uint64_t seed, GcanTrainReport* report,
                const std::function<void(int64_t, double)>& progress, const std::atomic<bool>* stop) {
  if (d.size() < 10) throw std::invalid_argument("GCAN: the dataset has fewer than 10 transitions");
  if (cfg.holdout <= 0 || cfg.holdout >= 1) throw std::invalid_argument("GCAN: holdout must be in (0, 1)");
  const EpisodeIndex idx(d);
  std::vector<Eigen::Index> train_idx, hold_idx;
  split_holdout(d, cfg.holdout, train_idx, hold_idx);
  GcanTrainReport rep;
  // the channels' scale from every training transition
  const std::vector<Eigen::Index> all_train = train_idx;
  const GcanConfig gc = select_training_set(cfg, d, idx, train_idx, rep.train_certified);
  Gcan g(gc, d.obs_dim(), d.act_dim(), d.info.observation_names, seed);
  robust_scale(g, d, all_train);
  Rng rng(derive_seed(seed, SeedPurpose::kGcanTraining));
  const auto t0 = std::chrono::steady_clock::now();
  fit_network(g, d, idx, train_idx, rng, rep, progress, stop);
  calibrate_gcan(g, d, idx, train_idx, hold_idx, cfg.duplicates, rng, seed, rep);
  rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (report) *report = rep;
  return g;
}

}  // namespace rcfd
