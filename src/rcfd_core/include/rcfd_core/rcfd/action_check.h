// rcfd_core: the inverse-dynamics check of logged actions (offline repair only; the runtime knows
// its own commands).
//
// The GCAN predicts an action from per-channel embeddings summed over the graph, which cannot form
// the products of state variables that inverse dynamics needs: on the HalfCheetah log its action
// detection reached F1 0.30 where least squares on quadratic features of (s, s' - s) reaches about
// 0.85 (docs/rcfd.md). a_k is predicted by least squares (ridge) on [1, z, upper triangle of z z^T],
// z = ((s_k - mean) / std, (s_{k+1} - s_k) / std_delta), fitted on the training transitions; a
// channel is flagged when |a^ - a| exceeds a fence on the held-out residuals of certified states
// (as the GCAN's, the spread comes from the lower half, which corruption barely moves; with a
// Laplace tail, heavier than a half-normal's), and a flagged transition's channels above `low`
// take a^. Whether it replaces the GCAN's action diagnosis is decided on held-out transitions with
// synthetic random corruption (U[-1, 1] action std per dimension): the detector with the larger
// recall minus false-alarm rate is used.
#pragma once

#include <cstdint>
#include <vector>

#include "rcfd_core/data/dataset.h"

namespace rcfd {

class EpisodeIndex;
class Gcan;

struct ActionCheck {
  VecF s_mean, s_std, d_std;    // per observation channel
  MatF weights;                 // features x act_dim
  VecF a_lo, a_hi;              // per action channel: the log's range (repairs are clipped to it)
  VecF median, threshold, low;  // per action channel, on |a^ - a|
  double check_recall = 0, check_false_alarm = 0, gcan_recall = 0, gcan_false_alarm = 0;  // held-out
  bool used = false;  // replaces the GCAN's action diagnosis offline
  bool empty() const { return weights.size() == 0; }
  int obs_dim() const { return static_cast<int>(s_mean.size()); }
  static int feature_count(int obs_dim) { return 1 + 2 * obs_dim + obs_dim * (2 * obs_dim + 1); }
  /// features of one transition into f (sized feature_count), then the prediction into a_hat
  void predict(const float* s, const float* s_next, VecF& f, VecF& a_hat) const;
  /// Flags (0/1 per action channel) of a transition with logged action a; returns whether any
  /// channel is over its threshold; a_hat and the per-channel repair flags are left for the caller.
  bool check(const float* s, const float* s_next, const float* a, VecF& f, VecF& a_hat,
             std::vector<uint8_t>& repair) const;
};

/// Fits g.action_check on the training transitions fit_idx and calibrates it on the held-out ones,
/// calib_idx (whose states should be certified clean: a corrupted state would make its clean
/// action look inconsistent), then compares it with g's action diagnosis under synthetic
/// corruption (ActionCheck::used). Too little data leaves g.action_check empty (the GCAN alone
/// judges actions). Returns the held-out R^2 of the prediction, the mean over channels (0 when
/// empty).
double fit_action_check(Gcan& g, const Dataset& d, const std::vector<Eigen::Index>& fit_idx,
                        const std::vector<Eigen::Index>& calib_idx, const EpisodeIndex& idx, uint64_t seed);

}  // namespace rcfd
