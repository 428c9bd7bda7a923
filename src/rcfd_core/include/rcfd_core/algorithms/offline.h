// rcfd_core: the interface every offline RL algorithm implements for `rcfd train`.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "rcfd_core/data/dataset.h"
#include "rcfd_core/data/policy_bundle.h"
#include "rcfd_core/optim/optim.h"

namespace rcfd {

/// One minibatch, one transition per column.
struct Batch {
  MatF obs;                         // obs_dim x B
  MatF act;                         // act_dim x B
  MatF rew;                         // 1 x B
  MatF next_obs;                    // obs_dim x B
  MatF done;                        // 1 x B, 1 = MDP terminal (not a time-limit truncation)
  std::vector<Eigen::Index> index;  // each column's transition in the dataset (sample_batch)
  Eigen::Index size() const { return obs.cols(); }
  void resize(int obs_dim, int act_dim, Eigen::Index batch) {
    obs.resize(obs_dim, batch);
    next_obs.resize(obs_dim, batch);
    act.resize(act_dim, batch);
    rew.resize(1, batch);
    done.resize(1, batch);
    index.assign(static_cast<size_t>(batch), 0);
  }
};

/// Fills b with b.size() transitions drawn uniformly (one rng.index per column): observations from
/// obs / next_obs (the dataset's own, or a normalised copy of them), the rest from d.
void sample_batch(const MatF& obs, const MatF& next_obs, const Dataset& d, Rng& rng, Batch& b);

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
  /// the kind of policy its bundle serves: "deterministic_tanh", "tanh_gaussian" or "rcfd"
  virtual const char* policy_kind() const { return "deterministic_tanh"; }
  /// hidden widths of the served actor
  virtual std::vector<int> actor_hidden() const = 0;
  /// whether the served policy diagnoses and repairs its observations (RCFD with a GCAN)
  virtual bool has_diagnoser() const { return false; }
  /// what the algorithm reports about its training besides losses, as a JSON object whose keys
  /// join `rcfd train --json`'s (RDT: {"correction": ...}); empty: nothing
  virtual std::string report_json() const { return ""; }
  /// The bundle that serves the policy; `meta` holds channels, normalisation and producer, its
  /// kind and hidden widths are this algorithm's. By default: the actor and the metadata.
  virtual Bundle make_bundle(const PolicyMeta& meta, const std::map<std::string, std::string>& extra) {
    return make_policy_bundle(meta, actor_params(), extra);
  }
};

}  // namespace rcfd
