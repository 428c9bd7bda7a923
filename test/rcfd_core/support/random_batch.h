// Shared by the engine tests: a random minibatch of the given sizes (one done flag at column 3).
#pragma once

#include <rcfd_core/algorithms/iql.h>

namespace rcfd_test {

inline rcfd::Batch make_batch(int obs, int act, int B, uint64_t seed) {
  rcfd::Rng rng(seed);
  rcfd::Batch b;
  b.obs.resize(obs, B);
  b.act.resize(act, B);
  b.next_obs.resize(obs, B);
  b.rew.resize(1, B);
  b.done = rcfd::MatF::Zero(1, B);
  rng.fill_normal(b.obs);
  rng.fill_uniform(b.act, -1, 1);
  rng.fill_normal(b.next_obs);
  rng.fill_normal(b.rew);
  b.done(0, 3) = 1;
  return b;
}

}  // namespace rcfd_test
