// rcfd_core: the GCAN trained inside RCFD's one objective (RcfdConfig::joint, `schedule: joint`),
// section 4.4's J = L_BC + l_cause L_cause + l_contrastive L_contrastive + l_consistency
// L_consistency (+ l_vae L_VAE).
//
// The staged schedule trains the GCAN alone, repairs the log once and then trains the rest on the
// repaired log: the GCAN's parameters see no gradient but L_consistency's, so Adam's per-parameter
// normalisation cancels l_consistency. Here the GCAN is one more part of J:
//  - every step adds l_consistency L_consistency on `gcan_batch` graphs of the training episodes
//    (the regimes of gcan_training.h);
//  - the encoder's input is the batch's state repaired by the current GCAN: for the channels j the
//    latest repair flagged in a state, s_j + alpha_j (x^_j(theta) - s_j), x^ the GCAN's prediction
//    of the state from its unflagged channels and the past (as the offline repair predicts it),
//    differentiable in the GCAN's parameters; so L_BC, L_cause, L_contrastive and L_VAE reach the
//    GCAN, and l_consistency weighs its own fit against what they ask of it;
//  - which channels are flagged, and the values the critics learn from, come from a full
//    calibration and offline repair of the log (gcan_training.h, repair.h) by the current GCAN,
//    first after `gcan_steps` steps (until then nothing is flagged) and then every `repair_every`
//    steps; each repair replaces the previous one.
// The GCAN has its own Adam (its learning rate, gcan_lr) and gradient clip; both optimisers step on
// the gradient of the one J.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "rcfd_core/algorithms/offline.h"
#include "rcfd_core/data/corrupt.h"
#include "rcfd_core/optim/optim.h"
#include "rcfd_core/rcfd/episode_index.h"
#include "rcfd_core/rcfd/gcan.h"
#include "rcfd_core/rcfd/gcan_training.h"

namespace rcfd {

class JointGcan {
 public:
  /// log: the (corrupted) training log; obs_mean/obs_std: the normalisation of the batches'
  /// observations; truth (optional) scores each repair; run_dir (optional) receives repair.json.
  JointGcan(std::shared_ptr<const Dataset> log, const GcanConfig& cfg, uint64_t seed, const VecF& obs_mean,
            const VecF& obs_std, const std::vector<CorruptionEntry>* truth, bool action_check, std::string run_dir);

  Gcan& gcan() { return *g_; }
  std::shared_ptr<Gcan> shared() const { return g_; }
  const ParamList& params() const { return params_; }
  Adam& optimizer() { return opt_; }
  /// L_consistency (without l_consistency) on cfg.batch graphs of the training transitions
  Var consistency(TapeF& t, Rng& rng);
  /// b.obs with the channels the latest repair flagged replaced by s + alpha (x^(theta) - s), in
  /// the batch's normalisation; b.index names the transitions. The gradient of what the input
  /// feeds reaches the GCAN through x^ unless input_gradient is off (then x^ is a constant there,
  /// and only L_consistency trains the GCAN)
  Var repaired_input(TapeF& t, const Batch& b);
  bool input_gradient = true;
  /// the latest repair's observations, next observations, actions and rewards for b's transitions
  /// (normalised like b) into out; b itself when nothing was repaired yet
  void repaired_batch(const Batch& b, Batch& out) const;
  /// calibrates the current GCAN and repairs the log with it (the step names the calibration's
  /// random stream)
  void repair(int64_t step);
  bool has_repair() const { return repaired_ != nullptr; }
  /// calibrates the current GCAN if its parameters moved since the last calibration (before it is
  /// served or saved)
  void ensure_calibrated(int64_t step);
  /// call after the GCAN's parameters changed
  void touched() { calibrated_ = false; }
  const std::string& report_json() const { return report_json_; }
  const GcanTrainReport& calibration_report() const { return rep_; }
  /// transitions of the latest repair with at least one flagged observation channel
  size_t flagged_states() const { return flagged_states_; }
  /// called after each repair with the step, the repair report's JSON and the calibration report
  std::function<void(int64_t, const std::string&, const GcanTrainReport&)> on_repair;

 private:
  void calibrate(int64_t step);
  std::shared_ptr<const Dataset> log_;
  GcanConfig cfg_;
  uint64_t seed_;
  VecF mean_, sd_;
  const std::vector<CorruptionEntry>* truth_;
  bool action_check_;
  std::string run_dir_;
  EpisodeIndex idx_;
  std::vector<Eigen::Index> train_idx_, hold_idx_;
  std::shared_ptr<Gcan> g_;
  ParamList params_;
  Adam opt_;
  VecF chan_scale_, chan_shift_;  // per observation channel: GCAN features to the batches' units
  bool calibrated_ = false;
  GcanTrainReport rep_;
  FittedActionCheck check_;  // the action check, fitted at the first calibration (it does not depend on the GCAN)
  std::string report_json_;
  // the latest repair: its data (normalised observations) and per state the flagged channels
  std::shared_ptr<const Dataset> repaired_;
  MatF rep_obs_n_, rep_next_n_, flags_;
  size_t flagged_states_ = 0;
  // per-step scratch, alive until the tape's backward
  MatF lc_x_, lc_target_, lc_mask_;
  MatF rp_x_, rp_mask_, rp_scale_, rp_shift_, rp_coef_, rp_base_;
  std::vector<int> rp_cols_, rp_order_, rp_scatter_;
};

}  // namespace rcfd
