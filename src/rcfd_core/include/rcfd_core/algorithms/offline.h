// rcfd_core: offline RL algorithms behind one interface, for `rcfd train`.
#pragma once

#include "rcfd_core/algorithms/iql.h"

#include <map>
#include <memory>
#include <string>

namespace rcfd {

class OfflineAlgorithm {
 public:
  virtual ~OfflineAlgorithm() = default;
  virtual const char* name() const = 0;
  /// one gradient step; returns named losses
  virtual std::map<std::string, double> update(const Batch& b) = 0;
  /// deterministic action for a (normalised) observation, allocation-free
  virtual void act(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action) const = 0;
  /// the parameters needed to act (stored in the model bundle)
  virtual ParamList actor_params() = 0;
  /// every tensor of the training state (parameters and targets), for checkpoints
  virtual ParamList state_params() = 0;
  virtual std::vector<Adam*> optimizers() = 0;
  virtual int64_t steps() const = 0;
  virtual void set_steps(int64_t s) = 0;
};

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

 private:
  Rng rng_;
  DeterministicTanhPolicy actor_;
  ParamList params_;
  Adam opt_;
  TapeF tape_;
  int64_t steps_ = 0;
};

/// IQL, or RIQL through IqlConfig's options.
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

 private:
  Iql iql_;
  const char* name_;
};

}  // namespace rcfd
