// Shared fixture of the RCFD tests: logs of a known linear system, so a diagnoser can be checked
// against an exact answer. Two joints (position, velocity): p' = p + dt v, v' = 0.9 v + 0.5 a_j
// plus small process noise; a = tanh(-p - 0.5 v + noise); r = -(p0^2 + p1^2) - 0.1 |a|^2.
#pragma once

#include <rcfd_core/data/dataset.h>

#include <cmath>

namespace rcfd_test {

inline rcfd::Dataset linear_system_log(int episodes, int length, uint64_t seed) {
  rcfd::Rng rng(seed);
  rcfd::Dataset d;
  d.info.env = "linear";
  d.info.observation_names = {"j0/position", "j0/velocity", "j1/position", "j1/velocity"};
  d.info.action_names = {"j0", "j1"};
  d.info.action_low = {-1, -1};
  d.info.action_high = {1, 1};
  const float dt = 0.1f;
  for (int e = 0; e < episodes; ++e) {
    rcfd::VecF s(4), s2(4), a(2);
    for (int k = 0; k < 4; ++k) s(k) = static_cast<float>(rng.uniform(-1, 1));
    for (int t = 0; t < length; ++t) {
      for (int j = 0; j < 2; ++j)
        a(j) = std::tanh(-s(2 * j) - 0.5f * s(2 * j + 1) + static_cast<float>(rng.normal(0, 0.3)));
      for (int j = 0; j < 2; ++j) {
        s2(2 * j) = s(2 * j) + dt * s(2 * j + 1) + static_cast<float>(rng.normal(0, 0.005));
        s2(2 * j + 1) = 0.9f * s(2 * j + 1) + 0.5f * a(j) + static_cast<float>(rng.normal(0, 0.005));
      }
      const float r = -(s(0) * s(0) + s(2) * s(2)) - 0.1f * a.squaredNorm();
      d.push(s, a, r, s2, false, t + 1 == length, static_cast<uint32_t>(e), static_cast<uint32_t>(t));
      s = s2;
    }
  }
  d.shrink();
  return d;
}

}  // namespace rcfd_test
