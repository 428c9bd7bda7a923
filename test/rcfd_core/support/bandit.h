// Shared fixture of the learning tests: a one-step contextual bandit with a known optimum.
// s ~ U(-1, 1), logged a ~ U(-1, 1), r = -(a - 0.5 s)^2, every step terminal: the best
// deterministic policy is a*(s) = 0.5 s.
#pragma once

#include <rcfd_core/algorithms/iql.h>

#include <cmath>

namespace rcfd_test {

inline rcfd::Batch bandit_batch(rcfd::Rng& rng, int B) {
  rcfd::Batch b;
  b.obs.resize(1, B);
  b.act.resize(1, B);
  rng.fill_uniform(b.obs, -1, 1);
  rng.fill_uniform(b.act, -1, 1);
  b.rew = -(b.act - 0.5f * b.obs).array().square().matrix();
  b.next_obs = b.obs;
  b.done = rcfd::MatF::Ones(1, B);
  return b;
}

/// mean |pi(s) - 0.5 s| over `points` states evenly spread on [lo, hi]
template <typename Act>
double bandit_error(const Act& act, float lo = -0.8f, float hi = 0.8f, int points = 11) {
  rcfd::VecF s(1), a(1);
  double err = 0;
  for (int k = 0; k < points; ++k) {
    s(0) = lo + (hi - lo) * static_cast<float>(k) / static_cast<float>(points - 1);
    act(s, a);
    err += std::abs(a(0) - 0.5f * s(0));
  }
  return err / points;
}

}  // namespace rcfd_test
