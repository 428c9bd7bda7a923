// rcfd_core: the graph convolution-attention network (GCAN) of RCFD section 4.3: finds corrupted
// channels of a transition and repairs them from the others.
//
// Graph: one node per channel, obs_dim observation dimensions, then act_dim action dimensions,
// then the reward. Each node j carries its value now and its `window - 1` previous values from the
// same episode (normalised: observations by the dataset's mean/std, rewards by theirs, actions
// as they are), plus a learned identity v_j.
//
//   sender   h_j = relu(W_s [k_j x_j(t), x_j(t-1), ..., k_j] + b_s + v_j), k_j = 1 if x_j(t) is
//            known, 0 when hidden (flagged, or not yet observed); nodes: transition reads the
//            paper's X = W_e [s, a, r] + b literally instead: every sender embeds the whole
//            transition, h_j = relu(W_s [k_1 x_1(t), ..., k_n x_n(t), k_1, ..., k_n] + b_s + v_j)
//   receiver p_i = relu(W_r [x_i(t-1), ...] + b_r + v_i)        (never sees x_i(t))
//   edges    A_ij = A0_ij * mean_h sigmoid(q_i^h . k_j^h / sqrt(d_k)) * mask_ij,
//            k = W_K h (from the data), A0 = sigmoid(theta), q = W_Q v (from the identities; by
//            default) or q = W_Q p (from the receiver features: queries: features)
//   predict  x^_i(t) = MLP([sum_j A_ij W_V h_j ; p_i])
//
// The mask removes self-loops and the reward's edges (the runtime never knows rewards). Training
// hides current values in the regimes of diagnosis and repair (the whole observation, random
// channels, the action at an episode's start), so a flagged channel is predicted from the
// others' current values and everyone's past.
//
// L_consistency = mean smooth_l1(x^ - x) + lambda_dag h(A0) + lambda_sparse mean(A0)
//                 (the mean over the best-fitting 1 - trim of each batch's samples)
//                 + lambda_prior (- mean log Beta(A0; alpha, beta))
//                 + lambda_kl mean KL(Bernoulli(A_ij) || Bernoulli(A0_ij)) (allowed edges, every sample),
// h(A) = tr((I + A.A/m)^m) - m over the edges the mask allows (dag.h). The squared error of the paper becomes
// quadratic-then-linear (smooth L1, beta 1) because the training log itself is corrupted: a reward replaced by U[-30,
// 30] would otherwise dominate the gradient. The prior term is the negative log density of the Beta priors at A0 (a
// MAP form for the point estimate A0); Beta(1, 1) entries contribute nothing. The KL term is the paper's
// D_KL(A || A0) read per edge as Bernoulli divergences between the refined edge A = A0 sigma(q k / sqrt(d_k)) and
// its prior A0: it pulls the attention gates towards 1 (A towards A0) and A0 towards the attended graph.
//
// Detection, per channel j: a_j = (|x^_j - x_j| - median_j) / (IQR_j + 0.01) (GDN's robust
// normalisation, statistics from held-out data) plus edge_weight times the same normalisation of
// the deviation of j's outgoing attention edges from their clean-data mean (detection: edges
// keeps the edge term alone, the paper's delta_ij > tau); flagged when above
// threshold_j, calibrated on held-out data so that a clean observation is flagged with
// probability `false_alarm`. Repair: flagged channels are predicted again from the unflagged
// ones only, and x_j <- x_j + alpha_j (x^_j - x_j), alpha_j fitted by least squares on held-out
// data with synthetic corruption.
//
// The GCAN's other rooms: its calibration (calibration.h), training (gcan_training.h), the
// inverse-dynamics action check (action_check.h), the offline repair of a dataset (repair.h) and
// its metrics (repair_metrics.h), the episode structure of a log (episode_index.h) and the graph
// of one of its transitions (transition_graph.h); the constants in constants.h.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "rcfd_core/nn/layers.h"
#include "rcfd_core/rcfd/action_check.h"
#include "rcfd_core/rcfd/constants.h"

namespace rcfd {

class Bundle;

struct GcanConfig {
  int window = 3;  // values per node: now and window - 1 previous steps
  int embed = 32;  // node embedding size
  int heads = 2;
  int key_dim = 8;
  int hidden = 64;  // hidden units of the output MLP
  double lr = 1e-3;
  int64_t steps = 4000;
  int batch = 128;
  double lambda_consistency = 0.7;  // weight of L_consistency in J (Table A2)
  double lambda_dag = 0.01;
  double lambda_sparse = 1e-3;
  double lambda_prior = 1e-2;
  // weight of KL(A || A0), the paper's pull of the attention-refined edges towards the prior graph
  // (0 = off: measured in docs/results/rcfd.md)
  double lambda_kl = 0.0;
  double prior_alpha = 4.0, prior_beta = 1.0;  // Beta prior on the edges known to exist
  double sender_drop = 0.6;                    // probability that a training sample hides observation senders
  double edge_weight = 0.5;                    // weight of the attention-deviation score
  double false_alarm = 0.02;                   // per observation, on clean held-out data
  double holdout = 0.1;                        // fraction of episodes held out for statistics and calibration
  // train on, and calibrate with, the transitions whose states agree with their duplicate copies
  // in the neighbouring transitions (the RIQL protocol leaves them; a faulty sensor does not)
  bool duplicates = false;
  // trimmed loss (Shen and Sanghavi, "Learning with Bad Training Data via Iterative Trimmed Loss
  // Minimization", ICML 2019): in each batch the prediction loss counts only the 1 - trim
  // fraction of samples that fit best, so corrupted transitions the log holds (unknown to
  // training) do not teach the GCAN that corruption is normal; 0 = every sample. Not applied
  // when the training set is certified clean by duplicates.
  double trim = 0.0;
  // where the attention queries come from: kIdentity, q_i = W_Q v_i (the node's learned identity);
  // kFeatures, q_i = W_Q p_i (the node's receiver features: its past values and identity, as the
  // paper's q_i = W_Q x_i, without the node's current value, which the prediction of x_i must not see)
  enum class Queries { kIdentity, kFeatures } queries = Queries::kIdentity;
  // the channel score detection thresholds: kScore, GDN's prediction-error score plus edge_weight
  // times the attention-edge deviation; kEdges, the attention-edge deviation alone (the paper's
  // delta_ij > tau on channel j's outgoing edges, tau calibrated per channel like the score's)
  enum class Detection { kScore, kEdges } detection = Detection::kScore;
  // what a sender node embeds: kChannel, its own variable's current and past values (the paper's
  // X = W_e [s, a, r] + b read node by node); kTransition, the whole current transition (the
  // formula read literally: every sender then also carries the current value of the channel it
  // helps to predict)
  enum class Nodes { kChannel, kTransition } nodes = Nodes::kChannel;
  // the inverse-dynamics action check's model (action_check.h): a cross-fitted network with a
  // Laplace head (kMlp) or least squares on quadratic features (kQuadratic)
  ActionCheck::Model action_check_model = ActionCheck::Model::kMlp;
  // kMlp: hidden widths and training steps of each of its two networks. 3 x 256 and 4,000 steps were
  // chosen on the medium-replay logs with random action corruption (docs/rcfd.md): the held-out
  // likelihood was best between 2,000 and 4,000 steps on every robot, and longer training overfits
  // the corrupted targets (walker2d: recall at 3 % false alarms 0.45 at 3,000 steps, 0.33 at 6,000)
  std::vector<int> action_check_hidden = {256, 256, 256};
  int action_check_steps = 4000;
};

/// "identity" / "features", "score" / "edges" (for config files and bundles); parse_* throw
/// std::invalid_argument naming the expected values
const char* gcan_queries_name(GcanConfig::Queries q);
GcanConfig::Queries parse_gcan_queries(const std::string& name);
const char* gcan_detection_name(GcanConfig::Detection d);
GcanConfig::Detection parse_gcan_detection(const std::string& name);
/// "channel" / "transition"
const char* gcan_nodes_name(GcanConfig::Nodes n);
GcanConfig::Nodes parse_gcan_nodes(const std::string& name);

/// One channel's calibration.
struct GcanChannelStats {
  float err_median = 0, err_iqr = 1, edge_median = 0, edge_iqr = 1;
  float threshold = 3;  // flags the channel's element on its own
  float low = 1;        // inside a flagged element, the channel is repaired above this
  float alpha = 1;      // repair weight
};

/// Channel groups (elements): observation channels, action channels, the reward.
enum GcanGroup : unsigned { kGroupObs = 1u, kGroupAct = 2u, kGroupRew = 4u };

/// Scratch space for one inference (sized on first use, then reused: no allocation).
struct GcanWorkspace {
  MatF id_plus, h, p, k, v, e, a, zp, hid;
  VecF pred, dev, scores, cur, known;
  VecF transition, sent;  // nodes: transition, the sender input and its embedding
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

  /// The prediction of every channel of a batch of graphs (feats and mask as for loss), 1 x
  /// (B*nodes); a0_out, if given, receives the prior edges sigmoid(theta), and kl_out the mean
  /// KL(Bernoulli(A) || Bernoulli(A0)) over the edges the mask allows.
  Var forward(TapeF& t, const MatF& feats, const MatF& mask, Var* a0_out = nullptr, Var* kl_out = nullptr);

  /// Predicts every channel of one sample (feats: (window + 1) x nodes, mask: nodes x nodes) into
  /// ws.pred, and the per-channel deviation of outgoing edges from edge_mean into ws.dev.
  void predict(const MatF& feats, const MatF& mask, GcanWorkspace& ws) const;
  /// GDN's robust score of channel j for a prediction error and an edge deviation.
  float channel_score(int j, float err, float dev) const {
    const auto& s = stats[static_cast<size_t>(j)];
    const float edge = (dev - s.edge_median) / (s.edge_iqr + kIqrEpsilon);
    if (cfg_.detection == GcanConfig::Detection::kEdges) return edge;
    return (err - s.err_median) / (s.err_iqr + kIqrEpsilon) + static_cast<float>(cfg_.edge_weight) * edge;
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
  /// each clipped to [0, kMisfitRatioClip]; a tie keeps feats. A clean state after a true
  /// corruption is then cleared by the repaired past, one after a false alarm by the received
  /// past, and a corrupted state stays flagged under both. The result lies in (alt, ws_alt) when *used_alt, else in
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

  /// Writes the parameters and the calibration: tensors "gcan.*" and metadata "rcfd.gcan.*".
  /// Leaves the GCAN as it is (a frozen one stays frozen).
  void save(Bundle& b) const;
  static Gcan load(const Bundle& b);

 private:
  void build(uint64_t seed);
  // the channels [group_begin, group_end) of element grp (0 observation, 1 action, 2 reward)
  int group_begin(int grp) const { return grp == 0 ? 0 : grp == 1 ? obs_dim_ : obs_dim_ + act_dim_; }
  int group_end(int grp) const { return grp == 0 ? obs_dim_ : grp == 1 ? obs_dim_ + act_dim_ : n_; }
  // ratio_of for the channel scores `scores`
  float element_ratio(int grp, const VecF& scores, float threshold_factor) const;
  // diagnose_in_better_past's comparison: the sum over the asked elements' channels of
  // score / threshold, each clipped to [0, kMisfitRatioClip]
  float misfit(unsigned groups, const GcanWorkspace& w) const;
  // the element among the candidates (GcanGroup bits) that is furthest over its thresholds (a
  // forced channel puts its element first), or -1 when none is over
  int worst_element(unsigned candidates, const GcanWorkspace& w, float threshold_factor) const;
  // flags element grp's channels of the scores in w and repairs them in feats; returns how many
  int repair_element(MatF& feats, const MatF& base_mask, int grp, GcanWorkspace& w) const;
  GcanConfig cfg_;
  int obs_dim_ = 0, act_dim_ = 0, n_ = 0;
  std::vector<std::string> obs_names_;
  ParamF id_, ws_, bs_, wr_, br_, wq_, wk_, wv_, theta_;
  bool frozen_ = false;
  MatF queries_, prior_edges_;  // when frozen
  Mlp out_;
  MatF tile_, eye_, dag_mask_, prior_am1_, prior_bm1_;  // constants for the batch graph
  MatF transition_;                                     // nodes: transition, each column's whole transition
  MatF trim_keep_;                                      // per column: 1 for the samples the trimmed loss keeps
  std::vector<float> trim_loss_, trim_sorted_;          // per sample; a copy for the selection
};

}  // namespace rcfd
