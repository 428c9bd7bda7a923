// rcfd_core: the inverse-dynamics check of logged actions (offline repair only; the runtime knows
// its own commands).
//
// The GCAN predicts an action from per-channel embeddings summed over the graph, which cannot form
// the products of state variables that inverse dynamics needs. The check predicts a from
// z = ((s - mean) / std, (s' - s) / std_delta), fitted on the training transitions, with one of two
// models (GcanConfig::action_check_model):
// - kMlp (the default): a network with a Laplace head, mu and log b per action channel in units of
//   the action's spread, trained by the Laplace negative log-likelihood. Where a state change says
//   little about the action (a joint at its limit, a foot in contact) the network widens b there, so
//   the score of a transition, sum_j |a_j - mu_j| / b_j, is comparable across the log; a fixed fence on
//   |a^ - a| flagged those clean transitions first. Two networks are cross-fitted: each trains on
//   the transitions of one parity of their index and scores the others, so that no transition is
//   judged by a network that saw its own (possibly corrupted) action. Validation on the held-out
//   transitions picks the best of the training's checkpoints.
// - kQuadratic: least squares (ridge) on [1, z, upper triangle of z z^T], a channel judged by
//   |a^ - a| alone.
// A transition is flagged when its score exceeds a fence set on the held-out residuals of certified
// states (as the GCAN's, the spread comes from the lower half, which corruption barely moves; with a
// Laplace tail, heavier than a half-normal's), and a flagged transition's channels above `low`
// take a^. Whether it replaces the GCAN's action diagnosis is decided on held-out transitions with
// synthetic random corruption (U[-1, 1] action std per dimension): the detector with the larger
// recall minus false-alarm rate is used. Measurements: docs/rcfd.md.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "rcfd_core/data/dataset.h"
#include "rcfd_core/nn/layers.h"

namespace rcfd {

class EpisodeIndex;
class Gcan;

struct ActionCheck {
  enum class Model { kQuadratic, kMlp };
  /// buffers of one judgement (no allocation after the first)
  struct Work {
    VecF f, out, a_hat, scale;  // features, network output, prediction, per-channel scale (mlp: b)
    VecF term;                  // kMlp: each channel's term of the transition's score
  };
  Model model = Model::kMlp;
  VecF s_mean, s_std, d_std;  // per observation channel
  MatF weights;               // kQuadratic: features x act_dim
  std::vector<Mlp> nets;      // kMlp: the two cross-fitted networks (z -> mu, log b)
  VecF a_mean, a_std;         // kMlp: the actions' normalisation
  VecF a_lo, a_hi;            // per action channel: the log's range (repairs are clipped to it)
  // per action channel. kQuadratic: median, fence and repair level of |a^ - a|. kMlp: median = the
  // Laplace scale of |a - mu| / b on held-out data (1 if the network's b were exact), threshold = the
  // fence on the transition's score sum_j |a_j - mu_j| / (b_j median_j) (the same in every entry),
  // low = the repair level of a channel's term of that sum
  VecF median, threshold, low;
  double check_recall = 0, check_false_alarm = 0, gcan_recall = 0, gcan_false_alarm = 0;  // held-out
  bool used = false;  // replaces the GCAN's action diagnosis offline
  bool empty() const { return model == Model::kMlp ? nets.empty() : weights.size() == 0; }
  int obs_dim() const { return static_cast<int>(s_mean.size()); }
  static int feature_count(int obs_dim) { return 1 + 2 * obs_dim + obs_dim * (2 * obs_dim + 1); }
  /// kMlp: the network that judges transition `row` of a log (trained on the rows of the other
  /// parity; on a log it was not fitted on, either network is out of sample)
  static int net_for(Eigen::Index row) { return static_cast<int>((row + 1) % 2); }
  /// kMlp: the shape of each network, z (2 obs_dim) -> (mu, log b) (2 act_dim)
  static MlpConfig network_config(int obs_dim, int act_dim, const std::vector<int>& hidden);
  /// the prediction for one transition (row: its index in the log) into w.a_hat (action units)
  /// and w.scale (kMlp: b in action units; kQuadratic: 1)
  void predict(const float* s, const float* s_next, Eigen::Index row, Work& w) const;
  /// Flags (0/1 per action channel) of a transition with logged action a; returns whether the
  /// transition is over its fence; w.a_hat and the per-channel repair flags are left for the caller.
  bool check(const float* s, const float* s_next, const float* a, Eigen::Index row, Work& w,
             std::vector<uint8_t>& repair) const;
  /// the parameters of the networks (kMlp), for bundles
  ParamList params();
};

const char* action_check_model_name(ActionCheck::Model m);
/// "mlp" / "quadratic"; throws std::invalid_argument naming the expected values
ActionCheck::Model parse_action_check_model(const std::string& name);

/// Fits g.action_check on the training transitions fit_idx and calibrates it on the held-out ones,
/// calib_idx (whose states should be certified clean: a corrupted state would make its clean
/// action look inconsistent), then compares it with g's action diagnosis under synthetic
/// corruption (ActionCheck::used). Too little data leaves g.action_check empty (the GCAN alone
/// judges actions). Returns the held-out R^2 of the prediction, the mean over channels (0 when
/// empty).
double fit_action_check(Gcan& g, const Dataset& d, const std::vector<Eigen::Index>& fit_idx,
                        const std::vector<Eigen::Index>& calib_idx, const EpisodeIndex& idx, uint64_t seed);

/// A check fitted once, for a GCAN that is calibrated again and again on the same log (the joint
/// schedule): the fit and its fences read the log and the seed only, never the GCAN, so a second
/// fit would give the same check.
struct FittedActionCheck {
  bool valid = false;
  ActionCheck check;
  double r2 = 0;
  // what it was fitted on: a call with another seed or other index sets fits anew
  uint64_t seed = 0;
  size_t fit_rows = 0, calib_rows = 0;
};

/// fit_action_check with `fitted` as a cache: the first call fits and fills it; later calls (the
/// same d, fit_idx, calib_idx and seed) take the cached check and only compare it again with g's
/// current action diagnosis (ActionCheck::used); a cache of another seed or other index sets is
/// fitted anew. The result is the same as fit_action_check's.
double fit_action_check(Gcan& g, const Dataset& d, const std::vector<Eigen::Index>& fit_idx,
                        const std::vector<Eigen::Index>& calib_idx, const EpisodeIndex& idx, uint64_t seed,
                        FittedActionCheck& fitted);

}  // namespace rcfd
