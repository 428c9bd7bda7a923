// rcfd_core: the critic half of the soft actor-critic family (SAC, CQL, EDAC): an ensemble of
// Q(s, a) networks with Polyak targets and their Adam. The actor half is SoftActor.
#pragma once

#include <vector>

#include "rcfd_core/algorithms/offline.h"
#include "rcfd_core/algorithms/soft_actor.h"
#include "rcfd_core/nn/layers.h"
#include "rcfd_core/optim/optim.h"

namespace rcfd {

struct SoftCritics {
  /// `members` critics on concat(s, a), each with the given hidden widths and one output
  SoftCritics(int obs_dim, int act_dim, const std::vector<int>& hidden, int members);
  /// initialises the critics (PyTorch's default, or EDAC's: biases 0.1, last layer U(-3e-3, 3e-3)),
  /// copies them into the targets and sets up Adam
  void init(Rng& rng, double lr, bool edac_init = false);
  void polyak(double tau) { polyak_update(target_params, params, tau); }

  Mlp q, q_target;
  ParamList params, target_params;
  Adam opt;
};

/// What a soft actor-critic checkpoints: the actor, the critics, their targets and the temperature.
ParamList soft_actor_critic_state(SoftActor& actor, SoftCritics& critics);

/// The offline soft actor-critics (CQL, EDAC): a SoftActor and SoftCritics drawing from one
/// generator, served as a tanh-Gaussian policy acting with tanh(mean). The derived class
/// initialises the critics (critics_.init) in its constructor and writes update().
class OfflineSoftActorCritic : public OfflineAlgorithm {
 public:
  struct Shape {
    int obs_dim, act_dim;
    std::vector<int> hidden;
    int critics;
    double actor_lr, alpha_lr, target_entropy;
  };
  OfflineSoftActorCritic(const Shape& s, uint64_t seed)
      : rng_(seed),
        actor_(s.obs_dim, s.act_dim, s.hidden, s.actor_lr, s.alpha_lr, s.target_entropy, 0.0, rng_),
        critics_(s.obs_dim, s.act_dim, s.hidden, s.critics),
        hidden_(s.hidden) {}
  /// deterministic action tanh(mean)
  void act(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action) const override { actor_.act(obs, action); }
  ParamList actor_params() override { return actor_.params(); }
  ParamList state_params() override { return soft_actor_critic_state(actor_, critics_); }
  std::vector<Adam*> optimizers() override { return {&critics_.opt, actor_.actor_opt(), actor_.alpha_opt()}; }
  int64_t steps() const override { return steps_; }
  void set_steps(int64_t s) override { steps_ = s; }
  const char* policy_kind() const override { return "tanh_gaussian"; }
  std::vector<int> actor_hidden() const override { return hidden_; }
  SoftActor& actor() { return actor_; }

 protected:
  Rng rng_;
  SoftActor actor_;
  SoftCritics critics_;
  std::vector<int> hidden_;
  int64_t steps_ = 0;
};

}  // namespace rcfd
