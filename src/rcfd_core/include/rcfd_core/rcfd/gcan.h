// rcfd_core: the graph convolution-attention network (GCAN) of RCFD section 4.3: finds corrupted
// channels of a transition and repairs them from the others.
//
// Graph: one node per channel, obs_dim observation dimensions, then act_dim action dimensions,
// then the reward. Each node j carries its value now and its `window - 1` previous values from the
// same episode (normalised: observations by the dataset's mean/std, rewards by theirs, actions
// as they are), plus a learned identity v_j.
//
//   sender   h_j = relu(W_s [k_j x_j(t), x_j(t-1), ..., k_j] + b_s + v_j), k_j = 1 if x_j(t) is
//            known, 0 when hidden (flagged, or not yet observed)
//   receiver p_i = relu(W_r [x_i(t-1), ...] + b_r + v_i)        (never sees x_i(t))
//   edges    A_ij = A0_ij * mean_h sigmoid(q_i^h . k_j^h / sqrt(d_k)) * mask_ij,
//            q = W_Q v (from the identities), k = W_K h (from the data), A0 = sigmoid(theta)
//   predict  x^_i(t) = MLP([sum_j A_ij W_V h_j ; p_i])
//
// The mask removes self-loops and the reward's edges (the runtime never knows rewards). Training
// hides current values in the regimes of diagnosis and repair (the whole observation, random
// channels, the action at an episode's start), so a flagged channel is predicted from the
// others' current values and everyone's past.
//
// L_consistency = mean smooth_l1(x^ - x) + lambda_dag h(A0) + lambda_sparse mean(A0)
//                 + lambda_prior (- mean log Beta(A0; alpha, beta)),
// h(A) = tr((I + A.A/m)^m) - m. The squared error of the paper becomes quadratic-then-linear
// (smooth L1, beta 1) because the training log itself is corrupted: a reward replaced by
// U[-30, 30] would otherwise dominate the gradient. The prior term is the negative log density of
// the Beta priors at A0 (the MAP form of KL(A || A0) for a point estimate); Beta(1, 1) entries
// contribute nothing.
//
// Detection, per channel j: a_j = (|x^_j - x_j| - median_j) / (IQR_j + 0.01) (GDN's robust
// normalisation, statistics from held-out data) plus edge_weight times the same normalisation of
// the deviation of j's outgoing attention edges from their clean-data mean; flagged when above
// threshold_j, calibrated on held-out data so that a clean observation is flagged with
// probability `false_alarm`. Repair: flagged channels are predicted again from the unflagged
// ones only, and x_j <- x_j + alpha_j (x^_j - x_j), alpha_j fitted by least squares on held-out
// data with synthetic corruption.
#pragma once

#include "rcfd_core/data/corrupt.h"
#include "rcfd_core/data/dataset.h"
#include "rcfd_core/nn/layers.h"
#include "rcfd_core/optim/optim.h"

#include <atomic>
#include <functional>
#include <map>
#include <string>

namespace rcfd {

class Bundle;

struct GcanConfig {
  int window = 3;       // values per node: now and window - 1 previous steps
  int embed = 32;       // node embedding size
  int heads = 2;
  int key_dim = 8;
  int hidden = 64;      // hidden units of the output MLP
  double lr = 1e-3;
  int64_t steps = 4000;
  int batch = 128;
  double lambda_consistency = 0.7;  // weight of L_consistency in J (Table A2)
  double lambda_dag = 0.01;
  double lambda_sparse = 1e-3;
  double lambda_prior = 1e-2;
  double prior_alpha = 4.0, prior_beta = 1.0;  // Beta prior on the edges known to exist
  double sender_drop = 0.6;   // probability that a training sample hides observation senders
  double edge_weight = 0.5;   // weight of the attention-deviation score
  double false_alarm = 0.02;  // per observation, on clean held-out data
  double holdout = 0.1;       // fraction of episodes held out for statistics and calibration
};

/// The thresholds were calibrated on states whose past is clean. A past that holds a repair (or
/// the corruption it repaired) predicts the state after it less well: with the shipped Hopper
/// bundle under the paper's random attack, 39 % of the clean states right after a corrupted one
/// were flagged against 0.6 % elsewhere. Such a state is judged with its element and channel
/// thresholds scaled by this factor (the runtime's default, RcfdRuntime::set_after_repair_factor,
/// and the GCAN-alone offline repair); chosen on `rcfd eval --obs-noise` runs (README).
constexpr float kAfterRepairThresholdFactor = 2.0f;

/// One channel's calibration.
struct GcanChannelStats {
  float err_median = 0, err_iqr = 1, edge_median = 0, edge_iqr = 1;
  float threshold = 3;  // flags the channel's element on its own
  float low = 1;        // inside a flagged element, the channel is repaired above this
  float alpha = 1;      // repair weight
};

/// Inverse-dynamics check of logged actions (offline repair only; the runtime knows its own
/// commands). The GCAN predicts an action from per-channel embeddings summed over the graph, which
/// cannot form the products of state variables that inverse dynamics needs: on the HalfCheetah
/// log its action detection reached F1 0.30 where least squares on quadratic features of
/// (s, s' - s) reaches about 0.85 (README). a_k is predicted by least squares (ridge) on
/// [1, z, upper triangle of z z^T], z = ((s_k - mean) / std, (s_{k+1} - s_k) / std_delta), fitted on
/// the training transitions; a channel is flagged when |a^ - a| exceeds a fence on the held-out
/// residuals of certified states (as the GCAN's, the spread comes from the lower half, which
/// corruption barely moves; with a Laplace tail, heavier than a half-normal's), and a
/// flagged transition's channels above `low` take a^. Whether it replaces the GCAN's action
/// diagnosis is decided on held-out transitions with synthetic random corruption (U[-1, 1] action
/// std per dimension): the detector with the larger recall minus false-alarm rate is used.
struct ActionCheck {
  VecF s_mean, s_std, d_std;     // per observation channel
  MatF weights;                  // features x act_dim
  VecF a_lo, a_hi;               // per action channel: the log's range (repairs are clipped to it)
  VecF median, threshold, low;   // per action channel, on |a^ - a|
  double check_recall = 0, check_false_alarm = 0, gcan_recall = 0, gcan_false_alarm = 0;  // held-out
  bool used = false;             // replaces the GCAN's action diagnosis offline
  bool empty() const { return weights.size() == 0; }
  int obs_dim() const { return static_cast<int>(s_mean.size()); }
  static int feature_count(int obs_dim) { return 1 + 2 * obs_dim + obs_dim * (2 * obs_dim + 1); }
  /// features of one transition into f (sized feature_count), then the prediction into a_hat
  void predict(const float* s, const float* s_next, VecF& f, VecF& a_hat) const;
  /// Flags (0/1 per action channel) of a transition with logged action a; returns whether any
  /// channel is over its threshold; a_hat and the per-channel repair flags are left for the caller.
  bool check(const float* s, const float* s_next, const float* a, VecF& f, VecF& a_hat, std::vector<uint8_t>& repair) const;
};

/// Channel groups (elements): observation channels, action channels, the reward.
enum GcanGroup : unsigned { kGroupObs = 1u, kGroupAct = 2u, kGroupRew = 4u };

/// Scratch space for one inference (sized on first use, then reused: no allocation).
struct GcanWorkspace {
  MatF id_plus, h, p, k, v, e, a, zp, hid;
  VecF pred, dev, scores, cur, known;
  MatF mask;
  std::vector<uint8_t> flags;   // per channel, after diagnose()
  std::vector<uint8_t> forced;  // per channel, set by the caller: known bad (e.g. NaN)
};

class Gcan {
 public:
  Gcan() = default;
  Gcan(const GcanConfig& cfg, int obs_dim, int act_dim, const std::vector<std::string>& obs_names, uint64_t seed);

  int nodes() const { return n_; }
  int obs_dim() const { return obs_dim_; }
  int act_dim() const { return act_dim_; }
  const GcanConfig& config() const { return cfg_; }
  /// the parameters, for training; also thaws a frozen GCAN (see freeze)
  ParamList params();
  /// caches predict's input-independent parts (the attention queries of the node identities and
  /// the prior edges sigmoid(theta)) for a GCAN that no longer trains, e.g. the runtime's
  void freeze();

  /// Records L_consistency (without the lambda_consistency factor) for a batch: feats is
  /// (window + 1) x (B*nodes), sample-major (column b*nodes + j): row 0 the current value (0
  /// when hidden), rows 1..window-1 the previous values, row `window` 1 when the current value
  /// is known, 0 when hidden; target
  /// 1 x (B*nodes), mask nodes x (B*nodes) (1 keeps edge j -> i). Returns the loss; pred, if
  /// given, receives the prediction's Var.
  Var loss(TapeF& t, const MatF& feats, const MatF& target, const MatF& mask, Var* pred = nullptr,
           std::map<std::string, Var>* parts = nullptr);

  /// Predicts every channel of one sample (feats: (window + 1) x nodes, mask: nodes x nodes) into
  /// ws.pred, and the per-channel deviation of outgoing edges from edge_mean into ws.dev.
  void predict(const MatF& feats, const MatF& mask, GcanWorkspace& ws) const;
  /// GDN's robust score of channel j for a prediction error and an edge deviation.
  float channel_score(int j, float err, float dev) const {
    const auto& s = stats[static_cast<size_t>(j)];
    return (err - s.err_median) / (s.err_iqr + 0.01f) +
           static_cast<float>(cfg_.edge_weight) * (dev - s.edge_median) / (s.edge_iqr + 0.01f);
  }
  /// Edges kept at diagnosis: no self-loops, and the reward never sends (the runtime does not
  /// know rewards).
  MatF edge_mask() const;
  /// Per-channel anomaly scores of the last predict() into ws.scores.
  void score(const MatF& feats, GcanWorkspace& ws) const;
  /// Diagnoses the "now" row of feats for the groups asked for (GcanGroup bits) and repairs the
  /// flagged channels in place. Greedy attribution: the element that deviates most (its mean
  /// clipped score over its threshold, or one channel over its own) is flagged and stops sending,
  /// then the rest is scored again. Fills ws.flags and ws.scores (scores of the first pass);
  /// returns the number of channels repaired. Allocation-free once ws is sized. scored: ws already
  /// holds the first pass for these feats and base_mask (group_ratio ran on them), which is reused.
  /// threshold_factor scales the element and channel thresholds of the decision (> 1: asks for
  /// more evidence, e.g. while the past holds a repair, kAfterRepairThresholdFactor).
  int diagnose(MatF& feats, const MatF& base_mask, unsigned groups, GcanWorkspace& ws, bool scored = false,
               float threshold_factor = 1.0f) const;
  /// How far one element (0 observation, 1 action, 2 reward) is over its thresholds (> 1 flags);
  /// leaves the first pass (prediction and scores) in ws.
  float group_ratio(const MatF& feats, const MatF& mask, int grp, GcanWorkspace& ws) const;
  /// The same from the first pass already in ws.
  float ratio_of(int grp, const GcanWorkspace& ws, float threshold_factor = 1.0f) const;
  /// diagnose() with a second opinion. A corrupted state also spoils the context of the states
  /// after it: predicted from a corrupted past, a clean state looks inconsistent. When the state
  /// in feats would be flagged (and no channel is forced) and alt holds the same rows with another
  /// past (the repaired one) that differs, it is scored in both, and diagnosed and repaired in the
  /// past it fits better: the lower sum over the asked elements' channels of score / threshold,
  /// each clipped to [0, 10]; a tie keeps feats. A clean state after a true corruption is then
  /// cleared by the repaired past, one after a false alarm by the received past, and a corrupted
  /// state stays flagged under both. The result lies in (alt, ws_alt) when *used_alt, else in
  /// (feats, ws). Allocation-free once both workspaces are sized.
  int diagnose_in_better_past(MatF& feats, MatF* alt, const MatF& mask, unsigned groups, GcanWorkspace& ws,
                              GcanWorkspace& ws_alt, bool* used_alt, float threshold_factor = 1.0f) const;
  /// element thresholds on the mean clipped channel score: observation, action, reward
  float group_threshold[3] = {3, 3, 3};

  // ---- normalisation and calibration (stored in bundles) ----
  VecF scale_mean, scale_std;           // per channel: x_norm = (x - mean) / std
  MatF edge_mean;                       // nodes x nodes, clean-data mean of the attention edges
  std::vector<GcanChannelStats> stats;  // per channel
  MatF prior_a, prior_b;                // Beta(alpha, beta) per edge
  ActionCheck action_check;             // empty in bundles written before it existed

  void save(Bundle& b) const;  // tensors "gcan.*" and metadata "rcfd.gcan.*"
  static Gcan load(const Bundle& b);

 private:
  void build(uint64_t seed);
  GcanConfig cfg_;
  int obs_dim_ = 0, act_dim_ = 0, n_ = 0;
  std::vector<std::string> obs_names_;
  ParamF id_, ws_, bs_, wr_, br_, wq_, wk_, wv_, theta_;
  bool frozen_ = false;
  MatF queries_, prior_edges_;  // when frozen
  Mlp out_;
  MatF tile_, eye_, prior_am1_, prior_bm1_;  // constants for the batch graph
};

/// Per-transition windows of a dataset: prev[i] is the index of the previous transition of the
/// same episode (or -1).
std::vector<int64_t> previous_index(const Dataset& d);

struct GcanTrainReport {
  int64_t steps = 0;
  double seconds = 0, final_loss = 0, final_pred_loss = 0, dag = 0;
  size_t calibration_samples = 0;
  size_t train_certified = 0;  // > 0: trained on this many transitions certified clean by duplicates
  bool calibration_clean = false;  // calibrated on transitions whose two copies of the state agree
  double action_check_r2 = 0;      // held-out R^2 of the inverse-dynamics prediction, mean over channels
  std::vector<std::pair<int64_t, double>> curve;  // (step, loss)
};

/// Trains a GCAN on a dataset (its own robust per-channel normalisation), then computes its
/// held-out statistics, thresholds and repair weights.
Gcan train_gcan(const Dataset& d, const GcanConfig& cfg, uint64_t seed,
                GcanTrainReport* report = nullptr, const std::function<void(int64_t, double)>& progress = {},
                const std::atomic<bool>* stop = nullptr);

/// What a diagnosis pass found and changed, per element.
struct DetectionCounts {
  std::string element;      // observation, next_observation, action, reward
  size_t checked = 0, flagged = 0, channels_repaired = 0;
  // with ground truth
  bool has_truth = false;
  size_t truth = 0, tp = 0, fp = 0, fn = 0;
  double precision = 0, recall = 0, f1 = 0;
  double rmse_before = 0, rmse_after = 0;  // over truly corrupted entries, normalised units
  size_t channel_tp = 0, channel_fp = 0, channel_fn = 0;
  double channel_f1 = 0;
};

struct RepairReport {
  std::vector<DetectionCounts> elements;
  std::string json() const;
};

/// Diagnoses and repairs a dataset in episode order, returning the repaired copy. With `truth`, fills precision/recall/F1 and repair errors.
///
/// duplicates: a transition log stores every state twice, as one transition's next observation
/// and the next transition's observation. Two copies that agree bit for bit are clean (random or
/// adversarial noise would make them differ); when they differ the GCAN decides which one fits
/// the dynamics worse, and that one takes the other's value (or both are repaired when neither
/// fits); the context of each step (its past) then holds the decided states. false: every copy
/// is judged by the GCAN alone, as at runtime, in a context of logged values (the calibration's
/// regime: GCAN repairs are not accurate enough to feed back without one false alarm breeding
/// the next).
///
/// action_check (with duplicates): where g.action_check was chosen over the GCAN's action
/// diagnosis at training (ActionCheck::used), it judges the actions of the transitions whose two
/// states are known exactly (copies that agree, or a corrupted copy replaced by the clean one);
/// the GCAN judges the others. false: the GCAN judges every action.
Dataset repair_dataset(const Gcan& g, const Dataset& d, RepairReport* report,
                       const std::vector<CorruptionEntry>* truth = nullptr, bool duplicates = true,
                       bool action_check = true);

}  // namespace rcfd
