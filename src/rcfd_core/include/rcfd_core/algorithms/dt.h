// rcfd_core: Decision Transformer (Chen et al. 2021) and Robust Decision Transformer (Xu et al.
// 2024, "Towards Robust Decision Transformer"): return-conditioned sequence models trained by
// supervised learning on windows of K steps of the log.
//
// RDT adds to DT (every default from its public code, RDT.py; docs/training.md names each):
// embedding dropout; Gaussian-weighted learning, each token's action (and reward) loss weighted by
// a detached exp(-c * mean(err^2)); a reward head on the action token; and iterative data
// correction: after a warm-up, a logged action (reward) whose prediction error is an outlier of
// the running error statistics by z-score is replaced by the prediction in the training data.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "rcfd_core/algorithms/offline.h"
#include "rcfd_core/data/corrupt.h"
#include "rcfd_core/nn/transformer.h"

namespace rcfd {

struct DtConfig {
  DecisionTransformerConfig net;
  bool robust = false;  // rdt: the name, and a default set of RDT's options (see registry)
  double lr = 1e-4;
  double weight_decay = 1e-4;  // AdamW, every parameter (as CORL and RDT)
  double beta1 = 0.9, beta2 = 0.999;
  int64_t warmup_steps = 10000;  // linear warm-up of the learning rate, then constant
  double clip_grad = 0.25;       // global gradient-norm clip
  double reward_scale = 0.001;   // rewards and returns-to-go are multiplied by it
  double target_return = 0;      // the return the served policy is conditioned on (raw units)
  // RDT
  double action_weight_coef = 0;  // Gaussian-weighted action loss: w = exp(-c mean(err^2)); 0: plain MSE
  double reward_weight_coef = 0;  // the same for the reward loss
  double reward_loss = 0;         // coefficient of the reward loss (needs net.reward_head)
  double correct_actions_z = 0;   // > 0: replace logged actions whose error z-score exceeds it
  double correct_rewards_z = 0;   // > 0: the same for rewards (returns-to-go follow)
  int64_t correct_start = 50000;  // corrections begin after this many steps
  int64_t correct_every = 1;      // and run every this many steps
};

/// The running mean and variance of a stream of values, OpenAI baselines' RunningMeanStd as RDT
/// uses it (count starts at 1e-4, batches merged exactly).
struct RunningMoments {
  double mean = 0, var = 1, count = 1e-4;
  void update(const std::vector<double>& xs);
};

/// How well the correction found the corrupted entries of one field (distinct transitions over
/// the whole run; the truth from the bag's CorruptionRecords, never used in training).
struct CorrectionStats {
  int64_t flagged = 0;          // token corrections made (a transition may be corrected again)
  int64_t transitions = 0;      // distinct transitions corrected
  int64_t true_positives = -1;  // of them, corrupted in the log (-1: no truth)
  int64_t corrupted = -1;       // corrupted transitions of the field in the log (-1: no truth)
  double precision() const { return transitions > 0 && true_positives >= 0 ? double(true_positives) / transitions : 0; }
  double recall() const { return corrupted > 0 ? double(true_positives) / corrupted : 0; }
};

/// The bundle of a Decision Transformer policy (kind decision_transformer): the network's
/// parameters, its sizes, the reward scale and the target return under rcfd.dt.*.
Bundle make_dt_bundle(const PolicyMeta& meta, const DtConfig& cfg, const ParamList& net_params,
                      const std::map<std::string, std::string>& extra = {});

class DecisionTransformer : public OfflineAlgorithm {
 public:
  /// `log` is the training data (kept by reference: it must outlive the algorithm); states enter
  /// the network as (obs - obs_mean) / obs_std; `truth` (optional) scores the correction.
  DecisionTransformer(const DtConfig& cfg, const Dataset& log, const VecF& obs_mean, const VecF& obs_std, uint64_t seed,
                      const std::vector<CorruptionEntry>* truth = nullptr);
  const char* name() const override { return cfg_.robust ? "rdt" : "dt"; }
  /// one step on the windows of K steps that start at the batch's transitions (b.index): a
  /// trajectory drawn in proportion to its length, the start uniform in it, short tails padded
  std::map<std::string, double> update(const Batch& b) override;
  /// the action for one normalised observation with a context of that observation alone,
  /// conditioned on the target return (the served policy keeps the whole context)
  void act(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action) const override;
  ParamList actor_params() override { return params_; }
  ParamList state_params() override;
  std::vector<Adam*> optimizers() override { return {&opt_}; }
  int64_t steps() const override { return steps_; }
  void set_steps(int64_t s) override { steps_ = s; }
  const char* policy_kind() const override { return "decision_transformer"; }
  std::vector<int> actor_hidden() const override { return {}; }
  Bundle make_bundle(const PolicyMeta& meta, const std::map<std::string, std::string>& extra) override;
  std::string report_json() const override;

  const DtConfig& config() const { return cfg_; }
  DecisionTransformerNet& net() { return net_; }
  /// the training data as corrected so far (actions act_dim x N, rewards 1 x N, raw units)
  const MatF& actions() const { return acts_.value; }
  const MatF& rewards() const { return rews_.value; }
  CorrectionStats action_correction() const { return stats(kActions); }
  CorrectionStats reward_correction() const { return stats(kRewards); }

 private:
  void fill_windows(const Batch& b);
  void recompute_returns(int64_t transition);
  enum Field : int { kActions = 0, kRewards = 1 };  // a corrected field (its row of moments_)
  // one field's test and correction on this step's predictions of it
  void correct(Field f, const MatF& pred, double z, bool test);
  CorrectionStats stats(Field f) const;

  DtConfig cfg_;
  const Dataset& log_;
  uint64_t seed_;
  mutable DecisionTransformerNet net_;  // mutable: act() records on its own tape
  ParamList params_;
  Adam opt_;
  mutable TapeF tape_;
  int64_t steps_ = 0;
  // the trajectory view of the log, built once
  MatF obs_n_;                        // normalised observations
  std::vector<int64_t> next_, head_;  // next transition of the episode (-1: last), first transition
  std::vector<float> rtg_;            // returns-to-go from each transition (raw units)
  ParamF acts_, rews_;                // the training actions and rewards (RDT corrects them; checkpointed)
  // per field (row 0 actions, row 1 rewards): the error statistics' mean, var and count, and the
  // number of token corrections, held as float so a checkpoint holds them exactly
  ParamF moments_;
  ParamF act_done_, rew_done_;                  // 1 x N: 1 where a transition was corrected at least once
  std::vector<uint8_t> act_truth_, rew_truth_;  // corrupted in the log (empty: no truth)
  // one step's windows
  MatF s_, a_, r_, g_, mask_, wa_, wr_;
  std::vector<int> t_;
  std::vector<int64_t> src_;  // each column's transition (-1: padding)
};

}  // namespace rcfd
