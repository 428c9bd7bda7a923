// rcfd_core: the GCAN inside RCFD's joint objective (see joint.h).
#include "rcfd_core/rcfd/joint.h"

#include <filesystem>
#include <stdexcept>

#include "rcfd_core/autodiff/seed.h"
#include "rcfd_core/data/bundle.h"
#include "rcfd_core/rcfd/calibration.h"
#include "rcfd_core/rcfd/repair.h"
#include "rcfd_core/rcfd/transition_graph.h"

namespace fs = std::filesystem;

namespace rcfd {

JointGcan::JointGcan(std::shared_ptr<const Dataset> log, const GcanConfig& cfg, uint64_t seed, const VecF& obs_mean,
                     const VecF& obs_std, const std::vector<CorruptionEntry>* truth, bool action_check,
                     std::string run_dir)
    : log_(std::move(log)),
      cfg_(cfg),
      seed_(seed),
      mean_(obs_mean),
      sd_(obs_std),
      truth_(truth),
      action_check_(action_check),
      run_dir_(std::move(run_dir)),
      idx_(*log_) {
  const Dataset& d = *log_;
  if (d.size() < 10) throw std::invalid_argument("GCAN: the dataset has fewer than 10 transitions");
  if (cfg.holdout <= 0 || cfg.holdout >= 1) throw std::invalid_argument("GCAN: holdout must be in (0, 1)");
  if (mean_.size() != d.obs_dim() || sd_.size() != d.obs_dim())
    shape_error("joint GCAN observation normalisation", std::to_string(d.obs_dim()) + " channels", mean_.size(),
                sd_.size());
  split_holdout(d, cfg.holdout, train_idx_, hold_idx_);
  const std::vector<Eigen::Index> all_train = train_idx_;
  const GcanConfig gc = select_training_set(cfg, d, idx_, train_idx_, rep_.train_certified);
  g_ = std::make_shared<Gcan>(gc, d.obs_dim(), d.act_dim(), d.info.observation_names, seed);
  robust_scale(*g_, d, all_train);
  params_ = g_->params();
  opt_ = Adam(params_, AdamConfig{cfg.lr});
  // the GCAN's features into the batches' normalisation: x = (v std_g + mean_g - mean) / sd
  chan_scale_.resize(d.obs_dim());
  chan_shift_.resize(d.obs_dim());
  for (int j = 0; j < d.obs_dim(); ++j) {
    chan_scale_(j) = g_->scale_std(j) / sd_(j);
    chan_shift_(j) = (g_->scale_mean(j) - mean_(j)) / sd_(j);
  }
}

Var JointGcan::consistency(TapeF& t, Rng& rng) {
  const int n = g_->nodes(), w = cfg_.window, B = cfg_.batch;
  const Eigen::Index cols = static_cast<Eigen::Index>(B) * n;
  lc_x_.resize(w + 1, cols);
  lc_target_.resize(1, cols);
  lc_mask_.setOnes(n, cols);
  for (int b = 0; b < B; ++b) {
    const Eigen::Index i = train_idx_[rng.index(train_idx_.size())];
    const Eigen::Index c0 = static_cast<Eigen::Index>(b) * n;
    sample_graph(*g_, *log_, idx_, i, rng, lc_x_.middleCols(c0, n), lc_target_.middleCols(c0, n),
                 lc_mask_.middleCols(c0, n));
  }
  return g_->loss(t, lc_x_, lc_target_, lc_mask_);
}

Var JointGcan::repaired_input(TapeF& t, const Batch& b) {
  const Eigen::Index B = b.size();
  Var s = t.constant(b.obs);
  if (!repaired_) return s;
  if (static_cast<Eigen::Index>(b.index.size()) != B)
    throw std::invalid_argument("joint GCAN: the batch does not name its transitions (Batch::index)");
  const Dataset& d = *log_;
  const int n = g_->nodes(), od = g_->obs_dim(), w = cfg_.window;
  // the batch's states with a flagged channel
  rp_cols_.clear();
  for (Eigen::Index c = 0; c < B; ++c)
    if ((flags_.col(b.index[static_cast<size_t>(c)]).array() != 0.0f).any()) rp_cols_.push_back(static_cast<int>(c));
  const auto K = static_cast<Eigen::Index>(rp_cols_.size());
  if (K == 0) return s;
  // each one's graph as the offline repair predicts a flagged observation: the state's current
  // values hidden (their past stays), the logged past and previous action as context
  rp_x_.resize(w + 1, K * n);
  rp_mask_.resize(n, K * n);
  const MatF base = g_->edge_mask();
  for (Eigen::Index k = 0; k < K; ++k) {
    const auto i = b.index[static_cast<size_t>(rp_cols_[static_cast<size_t>(k)])];
    auto blk = rp_x_.middleCols(k * n, n);
    fill_graph(*g_, d.obs, i, idx_.prev(i), d.obs, d.act, d.rew, idx_, blk);
    for (int j = 0; j < od; ++j) {
      blk(0, j) = 0.0f;
      blk(w, j) = 0.0f;
    }
    rp_mask_.middleCols(k * n, n) = base;
  }
  Var pred = g_->forward(t, rp_x_, rp_mask_);  // 1 x (K n), sample-major
  if (!input_gradient) pred = t.stop_gradient(pred);
  // observation channels, channel-major, then od x K
  rp_order_.resize(static_cast<size_t>(od * K));
  for (int j = 0; j < od; ++j)
    for (Eigen::Index k = 0; k < K; ++k) rp_order_[static_cast<size_t>(j * K + k)] = static_cast<int>(k * n + j);
  Var pc = t.gather_cols(pred, rp_order_);
  std::vector<Var> rows;
  rows.reserve(static_cast<size_t>(od));
  for (int j = 0; j < od; ++j) rows.push_back(t.slice_cols(pc, static_cast<int>(j * K), static_cast<int>(K)));
  Var xh = t.concat_rows(rows);  // GCAN feature units
  // into the batch's normalisation
  rp_scale_ = chan_scale_.replicate(1, K);
  rp_shift_ = chan_shift_.replicate(1, K);
  rp_coef_.resize(od, K);
  rp_base_.resize(od, K);
  for (Eigen::Index k = 0; k < K; ++k) {
    const auto c = rp_cols_[static_cast<size_t>(k)];
    const auto i = b.index[static_cast<size_t>(c)];
    for (int j = 0; j < od; ++j) rp_coef_(j, k) = flags_(j, i) ? g_->stats[static_cast<size_t>(j)].alpha : 0.0f;
    rp_base_.col(k) = b.obs.col(c);
  }
  Var xn = t.add(t.mul(xh, t.constant(rp_scale_)), t.constant(rp_shift_));
  // alpha F (x^ - s), then a zero column for the states nothing flagged
  Var corr = t.mul(t.sub(xn, t.constant(rp_base_)), t.constant(rp_coef_));
  Var padded = t.concat_cols({corr, t.input(MatF::Zero(od, 1))});
  rp_scatter_.assign(static_cast<size_t>(B), static_cast<int>(K));
  for (Eigen::Index k = 0; k < K; ++k)
    rp_scatter_[static_cast<size_t>(rp_cols_[static_cast<size_t>(k)])] = static_cast<int>(k);
  return t.add(s, t.gather_cols(padded, rp_scatter_));
}

void JointGcan::repaired_batch(const Batch& b, Batch& out) const {
  out = b;
  if (!repaired_) return;
  for (Eigen::Index c = 0; c < b.size(); ++c) {
    const auto i = b.index[static_cast<size_t>(c)];
    out.obs.col(c) = rep_obs_n_.col(i);
    out.next_obs.col(c) = rep_next_n_.col(i);
    out.act.col(c) = repaired_->act.col(i);
    out.rew(0, c) = repaired_->rew(0, i);
  }
}

void JointGcan::calibrate(int64_t step) {
  Rng rng(derive_seed(seed_, SeedPurpose::kGcanTraining) + static_cast<uint64_t>(step));
  GcanTrainReport rep = rep_;
  calibrate_gcan(*g_, *log_, idx_, train_idx_, hold_idx_, cfg_.duplicates, rng, seed_, rep, &check_);
  rep.steps = step;
  rep_ = rep;
  calibrated_ = true;
}

void JointGcan::ensure_calibrated(int64_t step) {
  if (!calibrated_) calibrate(step);
}

void JointGcan::repair(int64_t step) {
  calibrate(step);
  const Dataset& d = *log_;
  RepairReport rr;
  auto out = std::make_shared<Dataset>(repair_dataset(*g_, d, &rr, truth_, cfg_.duplicates, action_check_));
  flags_.resize(d.obs_dim(), d.size());
  flagged_states_ = 0;
  for (Eigen::Index i = 0; i < d.size(); ++i) {
    for (int j = 0; j < d.obs_dim(); ++j) flags_(j, i) = out->obs(j, i) != d.obs(j, i) ? 1.0f : 0.0f;
    if ((flags_.col(i).array() != 0.0f).any()) ++flagged_states_;
  }
  rep_obs_n_ = (out->obs.colwise() - mean_).array().colwise() / sd_.array();
  rep_next_n_ = (out->next_obs.colwise() - mean_).array().colwise() / sd_.array();
  repaired_ = std::move(out);
  report_json_ = rr.json();
  if (!run_dir_.empty()) write_file_atomic((fs::path(run_dir_) / "repair.json").string(), report_json_ + "\n");
  if (on_repair) on_repair(step, report_json_, rep_);
}

}  // namespace rcfd
