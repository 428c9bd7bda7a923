// rcfd_core: Implicit Q-Learning (Kostrikov et al., 2022), the CORL/RIQL formulation:
// twin (or N) Q critics with Polyak targets, a value network trained by expectile regression on
// min-target-Q, and a deterministic tanh actor trained by advantage-weighted behaviour cloning.
#pragma once

#include <memory>

#include "rcfd_core/algorithms/offline.h"
#include "rcfd_core/nn/layers.h"
#include "rcfd_core/optim/optim.h"

namespace rcfd {

struct IqlConfig {
  int obs_dim = 0;
  int act_dim = 0;
  std::vector<int> hidden = {256, 256};
  int num_critics = 2;
  double gamma = 0.99;
  double tau = 0.005;         // Polyak rate of the Q target
  double expectile = 0.7;     // tau_IQL
  double beta = 3.0;          // inverse temperature of the advantage weights
  double max_weight = 100.0;  // exp(beta adv) is clamped to this
  double lr = 3e-4;
  int64_t actor_lr_steps = 1000000;  // cosine schedule length of the actor's learning rate
  float max_action = 1.0f;
  // RIQL (Yang et al., ICLR 2024) options; the defaults give plain IQL
  double quantile = 0.0;     // V regresses on this quantile of the target ensemble (0 = min)
  double huber_sigma = 0.0;  // > 0: critic loss huber(d; sigma) = smooth_l1(d, beta = 1/sigma^2)
  bool clip_target = false;  // y = clamp(r + gamma (1 - d) V(s'), -100, 1000)
  bool edac_init = false;    // critic biases 0.1, last layer U(-3e-3, 3e-3)
  bool train_actor = true;   // false: critics and value only (RCFD trains its own actor on the weights)
};

struct IqlLosses {
  double value = 0, q = 0, actor = 0, mean_adv = 0;
};

/// Threads: with Eigen::nbThreads() >= 2 the critic half and the value+actor half of a step run
/// concurrently (two tapes, OpenMP sections, single-threaded products inside), which beats
/// splitting each product over the cores and keeps the step allocation-free. Results do not
/// depend on the thread count.
class Iql {
 public:
  Iql(const IqlConfig& cfg, uint64_t seed);
  /// One gradient step on all three networks, then the Polyak update of the Q target. `beside`
  /// (with `ctx`), where given, runs during the second phase on one thread while the critics'
  /// backward pass runs on the other: after the value step when IQL trains its actor, else beside
  /// the critics and the value step (the advantage weights are computed before the fork). It may
  /// read advantage_weights() and must share no tensor with the critics, the value network or
  /// their tapes (RCFD's representation step). An exception it throws reaches the caller.
  IqlLosses update(const Batch& batch, void (*beside)(void*) = nullptr, void* ctx = nullptr);
  /// Deterministic action for one observation (allocation-free).
  void act(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action) const { actor_.act(obs, action); }
  ParamList params();  // every trainable and target tensor, with unique names
  const IqlConfig& config() const { return cfg_; }
  int64_t steps() const { return steps_; }
  DeterministicTanhPolicy& actor() { return actor_; }
  /// optimisers, for checkpoints: critics, value, actor
  std::vector<Adam*> optimizers() { return {&q_opt_, &v_opt_, &actor_opt_}; }
  void set_steps(int64_t s) { steps_ = s; }
  /// the advantage weights min(exp(beta adv), max_weight) of the last update (1 x B)
  const MatF& advantage_weights() const { return adv_weight_; }
  /// the ensemble's value quantile (cfg.quantile; 0 = min) of Q(s, a) for columns of obs and act,
  /// and V(s): what the value learning has reached (tests, analysis; allocates)
  MatF q_values(const MatF& obs, const MatF& act);
  MatF values(const MatF& obs);

 private:
  void check_batch(const Batch& b) const;
  /// phase 2, critic half: the TD loss against y_ and its backward pass
  Var critic_backward();
  /// phase 2, value and actor half: expectile and advantage-weighted losses, backward, their
  /// optimiser steps; returns the mean advantage
  double value_actor_step(const Batch& b, Var v_pred, Var& loss_v, Var& loss_pi, bool weights_done);
  // adv_weight_ = min(exp(beta (q_min_ - v_pred)), max_weight)
  void advantage_weights_from(const MatF& v_pred);
  IqlConfig cfg_;
  Rng rng_;
  Mlp q_, q_target_, v_;
  DeterministicTanhPolicy actor_;
  ParamList q_params_, q_target_params_, v_params_, actor_params_;
  Adam q_opt_, v_opt_, actor_opt_;
  TapeF tape_q_, tape_va_;  // critics | value + actor: recorded on two threads
  TapeF tape_t_;            // the target critics' forward pass (no gradient), on the value thread
  MatF sa_, q_min_, next_v_, y_, v_weight_, adv_weight_;  // per-step buffers, reused
  int64_t steps_ = 0;
  bool gemm_threads_ready_ = false;  // prepare_gemm_threads done (bf16 products, two threads)
};

/// IQL, or RIQL through IqlConfig's options, for `rcfd train`.
class IqlAlgorithm : public OfflineAlgorithm {
 public:
  IqlAlgorithm(const IqlConfig& cfg, uint64_t seed, const char* name) : iql_(cfg, seed), name_(name) {}
  const char* name() const override { return name_; }
  std::map<std::string, double> update(const Batch& b) override;
  void act(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action) const override { iql_.act(obs, action); }
  ParamList actor_params() override;
  ParamList state_params() override { return iql_.params(); }
  std::vector<Adam*> optimizers() override { return iql_.optimizers(); }
  int64_t steps() const override { return iql_.steps(); }
  void set_steps(int64_t s) override { iql_.set_steps(s); }
  std::vector<int> actor_hidden() const override { return iql_.config().hidden; }

 private:
  Iql iql_;
  const char* name_;
};

}  // namespace rcfd
