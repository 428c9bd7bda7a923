// rcfd_core: behaviour cloning, the simplest offline baseline.
#pragma once

#include "rcfd_core/algorithms/offline.h"
#include "rcfd_core/nn/layers.h"

namespace rcfd {

/// Behaviour cloning: deterministic tanh actor, mean squared error to the logged actions.
struct BcConfig {
  int obs_dim = 0, act_dim = 0;
  std::vector<int> hidden = {256, 256};
  double lr = 3e-4;
};

class Bc : public OfflineAlgorithm {
 public:
  Bc(const BcConfig& cfg, uint64_t seed);
  const char* name() const override { return "bc"; }
  std::map<std::string, double> update(const Batch& b) override;
  void act(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action) const override { actor_.act(obs, action); }
  ParamList actor_params() override { return params_; }
  ParamList state_params() override { return params_; }
  std::vector<Adam*> optimizers() override { return {&opt_}; }
  int64_t steps() const override { return steps_; }
  void set_steps(int64_t s) override { steps_ = s; }
  std::vector<int> actor_hidden() const override { return hidden_; }

 private:
  Rng rng_;
  std::vector<int> hidden_;
  DeterministicTanhPolicy actor_;
  ParamList params_;
  Adam opt_;
  TapeF tape_;
  int64_t steps_ = 0;
};

}  // namespace rcfd
