// rcfd_core: EDAC (An et al., 2021): SAC with an ensemble of N critics, min-ensemble targets, and
// the ensemble-diversity term eta * mean_batch(sum_{i != j} <g_i, g_j>) / (N - 1), where g_i is the
// unit-normalised action gradient of critic i at the dataset action. The action gradients are
// built on the tape from the critics' weights and ReLU masks, so the diversity term's gradient
// reaches every critic weight (ReLU's second derivative is zero almost everywhere).
#pragma once

#include <memory>

#include "rcfd_core/algorithms/offline.h"
#include "rcfd_core/algorithms/soft_critics.h"

namespace rcfd {

struct EdacConfig {
  int obs_dim = 0, act_dim = 0;
  std::vector<int> hidden = {256, 256};
  int num_critics = 10;
  double eta = 1.0;  // weight of the diversity term
  double gamma = 0.99, tau = 0.005;
  double lr = 3e-4;             // actor, critics and temperature
  double target_entropy = 0.0;  // 0 = -act_dim
};

class Edac : public OfflineSoftActorCritic {
 public:
  Edac(const EdacConfig& cfg, uint64_t seed);
  const char* name() const override { return "edac"; }
  std::map<std::string, double> update(const Batch& b) override;
  /// the actor and the critics: an EDAC bundle can serve as the adversarial attacker
  Bundle make_bundle(const PolicyMeta& meta, const std::map<std::string, std::string>& extra) override;
  /// diversity term alone; with backward, its gradient is left in the critics' Param::grad
  double diversity(const MatF& obs, const MatF& act, bool backward = false);
  Mlp& critics() { return critics_.q; }
  const EdacConfig& config() const { return cfg_; }

 private:
  Var action_gradients(TapeF& t, const std::vector<Var>& pre);
  EdacConfig cfg_;
  TapeF tape_;
  MatF eps_next_, eps_, y_;
  std::vector<MatF> masks_;
  MatF ones_;  // N x B ones: the last layer's weights as columns over the batch
};

/// An EDAC agent (actor and critics) from a bundle written by `rcfd train --algo edac`.
std::unique_ptr<Edac> load_edac(const std::string& path);

}  // namespace rcfd
