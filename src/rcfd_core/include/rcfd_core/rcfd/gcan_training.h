// rcfd_core: training the GCAN (gcan.h) on a transition log, then calibrating it (calibration.h)
// and fitting its inverse-dynamics action check (action_check.h).
//
// A fraction of the episodes is held out for the statistics and calibration. The network trains
// on the transitions whose states are certified clean by their duplicates (EpisodeIndex) when
// there are enough of them: a model fitted to corrupted inputs learns to hedge and predicts worse
// everywhere. Each training sample hides current values in one of the regimes of diagnosis and
// repair (gcan.h).
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <utility>
#include <vector>

#include "rcfd_core/data/dataset.h"
#include "rcfd_core/rcfd/action_check.h"
#include "rcfd_core/rcfd/episode_index.h"
#include "rcfd_core/rcfd/gcan.h"

namespace rcfd {

struct GcanTrainReport {
  int64_t steps = 0;
  double seconds = 0, final_loss = 0, final_pred_loss = 0, dag = 0;
  size_t calibration_samples = 0;
  size_t train_certified = 0;                     // > 0: trained on this many transitions certified clean by duplicates
  bool calibration_clean = false;                 // calibrated on transitions whose two copies of the state agree
  double action_check_r2 = 0;                     // held-out R^2 of the inverse-dynamics prediction, mean over channels
  std::vector<std::pair<int64_t, double>> curve;  // (step, loss)
};

/// The training and held-out transitions of d: every k-th episode by rank is held out
/// (deterministic, k = 1 / holdout), or with too few episodes every k-th transition.
void split_holdout(const Dataset& d, double holdout, std::vector<Eigen::Index>& train_idx,
                   std::vector<Eigen::Index>& hold_idx);

/// One training sample: the graph of transition i into blk, its target (the current values) and
/// its edge mask, with current values hidden in one of the regimes of diagnosis and repair (their
/// past stays): all known; the whole observation hidden (a flagged observation is predicted from
/// the past and the action); a random subset hidden (single flagged channels); the action hidden
/// (an episode's first state).
void sample_graph(const Gcan& g, const Dataset& d, const EpisodeIndex& idx, Eigen::Index i, Rng& rng,
                  Eigen::Ref<MatF> blk, Eigen::Ref<MatF> target, Eigen::Ref<MatF> mask);

/// The GCAN's training set among train_idx: with cfg.duplicates, the transitions their duplicate
/// copies certify clean when there are enough of them (train_idx becomes those, certified_count
/// their number, and the returned configuration has the trimmed loss off); otherwise train_idx
/// as it is and cfg.
GcanConfig select_training_set(const GcanConfig& cfg, const Dataset& d, const EpisodeIndex& idx,
                               std::vector<Eigen::Index>& train_idx, size_t& certified_count);

/// Everything after a GCAN's network is trained: its scores calibrated on held-out transitions
/// (with duplicates, those certified clean when there are enough), its repair weights, and its
/// inverse-dynamics action check; fills rep's calibration fields. With `check`, the action check
/// is fitted once and reused by later calls on the same log (fit_action_check's cache).
void calibrate_gcan(Gcan& g, const Dataset& d, const EpisodeIndex& idx, const std::vector<Eigen::Index>& train_idx,
                    const std::vector<Eigen::Index>& hold_idx, bool duplicates, Rng& rng, uint64_t seed,
                    GcanTrainReport& rep, FittedActionCheck* check = nullptr);

/// Trains a GCAN on a dataset (its own robust per-channel normalisation), then computes its
/// held-out statistics, thresholds and repair weights. progress(step, loss) is called every 100
/// steps and at the last; a set *stop ends training early (the calibration still runs).
Gcan train_gcan(const Dataset& d, const GcanConfig& cfg, uint64_t seed, GcanTrainReport* report = nullptr,
                const std::function<void(int64_t, double)>& progress = {}, const std::atomic<bool>* stop = nullptr);

}  // namespace rcfd
