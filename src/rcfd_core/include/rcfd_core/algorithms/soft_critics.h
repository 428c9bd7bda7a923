// rcfd_core: the critic half of the soft actor-critic family (SAC, CQL, EDAC): an ensemble of
// Q(s, a) networks with Polyak targets and their Adam. The actor half is SoftActor.
#pragma once

#include <vector>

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

}  // namespace rcfd
