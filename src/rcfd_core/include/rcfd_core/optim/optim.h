// rcfd_core: optimisers, gradient clipping, learning-rate schedules and target-network updates.
#pragma once

#include <vector>

#include "rcfd_core/nn/layers.h"

namespace rcfd {

struct AdamConfig {
  double lr = 3e-4;
  double beta1 = 0.9;
  double beta2 = 0.999;
  double eps = 1e-8;
  double weight_decay = 0.0;  // Adam: L2 added to the gradient; AdamW: decoupled decay
  bool decoupled = false;     // true = AdamW (Loshchilov & Hutter)
};

/// Adam / AdamW over a fixed list of parameters, PyTorch's update rule (bias-corrected moments).
class Adam {
 public:
  Adam() = default;
  Adam(ParamList params, const AdamConfig& cfg);
  /// one update from the current gradients; lr overrides cfg.lr for this step when >= 0
  void step(double lr = -1.0);
  /// The same update in parts, for two threads: begin_step once, then update(part, parts) for
  /// every part (each updates its share of every parameter's elements; any order, any thread).
  /// The result is the same whatever the split.
  void begin_step(double lr = -1.0);
  void update(int part, int parts);
  int64_t steps() const { return t_; }
  const AdamConfig& config() const { return cfg_; }
  const ParamList& params() const { return params_; }
  /// moment buffers, for checkpoints (m then v for each parameter)
  std::vector<MatF*> state();
  void set_steps(int64_t t) { t_ = t; }

 private:
  ParamList params_;
  AdamConfig cfg_;
  std::vector<MatF> m_, v_;
  int64_t t_ = 0;
  // this step's coefficients (begin_step)
  Real step_size_ = 0, inv_sqrt_bc2_ = 0, decay_ = 1;
};

/// Scales all gradients so their global L2 norm is at most max_norm; returns the norm before.
double clip_grad_norm(const ParamList& params, double max_norm);

/// PyTorch CosineAnnealingLR: lr(t) = eta_min + (base - eta_min) (1 + cos(pi t / T)) / 2, t <= T.
double cosine_lr(double base_lr, int64_t step, int64_t total_steps, double eta_min = 0.0);

/// target <- tau * source + (1 - tau) * target, parameter by parameter; with part/parts only that
/// share of every parameter's elements (the same values whatever the split).
void polyak_update(const ParamList& target, const ParamList& source, double tau, int part = 0, int parts = 1);
/// target <- source
void hard_update(const ParamList& target, const ParamList& source);

}  // namespace rcfd
