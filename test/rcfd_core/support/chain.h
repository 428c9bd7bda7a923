// Shared fixture of the bootstrapping learning tests: a chain MDP whose values are known.
//
// States k = 0, 1, 2 and the goal 3, observed one-hot (4 wide). The logged action a ~ U(-1, 1):
// a > 0 moves right (reward -kStepCost, or +1 on reaching the goal, which ends the episode),
// a <= 0 moves left (k - 1, staying at 0; reward 0, never terminal). With gamma = 0.7 moving
// right is optimal everywhere, V*(2) = 1, V*(1) = 0.65, V*(0) = 0.405; a learner that does not
// bootstrap (gamma = 0, or values not carried through non-terminal steps) prefers left at
// states 0 and 1, where the only immediate reward of moving right is the cost.
#pragma once

#include <rcfd_core/algorithms/offline.h>

#include <algorithm>
#include <array>

namespace rcfd_test {

constexpr int kChainStates = 3;  // non-terminal; the goal is state 3
constexpr int kChainObs = kChainStates + 1;
constexpr float kStepCost = 0.05f;
constexpr float kChainRight = 0.6f, kChainLeft = -0.6f;  // the actions at which Q is read

inline rcfd::MatF chain_obs(int k) {
  rcfd::MatF o = rcfd::MatF::Zero(kChainObs, 1);
  o(k, 0) = 1;
  return o;
}

inline rcfd::Batch chain_batch(rcfd::Rng& rng, int B) {
  rcfd::Batch b;
  b.obs = rcfd::MatF::Zero(kChainObs, B);
  b.next_obs = rcfd::MatF::Zero(kChainObs, B);
  b.act.resize(1, B);
  b.rew.resize(1, B);
  b.done.resize(1, B);
  rng.fill_uniform(b.act, -1, 1);
  for (int j = 0; j < B; ++j) {
    const int k = static_cast<int>(rng.index(kChainStates));
    const bool right = b.act(0, j) > 0;
    const int next = right ? k + 1 : std::max(k - 1, 0);
    b.obs(k, j) = 1;
    b.next_obs(next, j) = 1;
    b.rew(0, j) = right ? (next == kChainStates ? 1.0f : -kStepCost) : 0.0f;
    b.done(0, j) = next == kChainStates ? 1.0f : 0.0f;
  }
  return b;
}

struct ChainValues {
  std::array<double, kChainStates> q_right{}, q_left{}, v{};
};

/// The fixed point of Q(k, a) = r + gamma (1 - done) V(k'), V(k) = the expectile-`tau` of Q(k, a)
/// over the logged actions (half move right, half left): tau = 1 gives the optimal values, tau
/// below 1 IQL's in-sample values.
inline ChainValues chain_values(double gamma, double tau) {
  ChainValues c;
  for (int it = 0; it < 1000; ++it) {
    for (int k = 0; k < kChainStates; ++k) {
      c.q_right[k] = k + 1 == kChainStates ? 1.0 : -kStepCost + gamma * c.v[k + 1];
      c.q_left[k] = gamma * c.v[std::max(k - 1, 0)];
    }
    for (int k = 0; k < kChainStates; ++k) {
      // the tau-expectile of two equally likely values: tau hi + (1 - tau) lo
      const double hi = std::max(c.q_right[k], c.q_left[k]), lo = std::min(c.q_right[k], c.q_left[k]);
      c.v[k] = tau * hi + (1 - tau) * lo;
    }
  }
  return c;
}

}  // namespace rcfd_test
