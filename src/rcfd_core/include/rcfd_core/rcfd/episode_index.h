// rcfd_core: the episode structure of a transition log, for the GCAN's windows and the
// duplicate-state checks: each transition's previous and next transition in the same episode, and
// whether the two logged copies of a state agree.
//
// A transition log stores every state twice: as one transition's next observation and as the
// next transition's observation. Independent corruption (random or adversarial noise) makes the
// two copies differ, so copies that agree bit for bit certify the state clean.
#pragma once

#include <cstdint>
#include <vector>

#include "rcfd_core/data/dataset.h"

namespace rcfd {

/// prev[i]: the index of the previous transition of the same episode (the same episode id and
/// the step before), or -1.
std::vector<int64_t> previous_index(const Dataset& d);

/// Whether column i of a and column k of b are the same state, bit for bit.
bool same_state(const MatF& a, Eigen::Index i, const MatF& b, Eigen::Index k);

class EpisodeIndex {
 public:
  explicit EpisodeIndex(const Dataset& d);
  /// the transition before i in its episode, or -1
  int64_t prev(int64_t i) const { return prev_[static_cast<size_t>(i)]; }
  /// the transition after i in its episode, or -1
  int64_t next(int64_t i) const { return next_[static_cast<size_t>(i)]; }
  /// Whether both states of transition i agree with their duplicates: its observation with the
  /// previous transition's next observation (none at an episode's start), and its next
  /// observation with the next transition's observation (which must exist).
  bool certified(const Dataset& d, Eigen::Index i) const;
  /// the transitions among idx that are certified(), in their order
  std::vector<Eigen::Index> certified_among(const Dataset& d, const std::vector<Eigen::Index>& idx) const;

 private:
  std::vector<int64_t> prev_, next_;
};

}  // namespace rcfd
