// rcfd_core: the episode structure of a transition log (see episode_index.h).
#include "rcfd_core/rcfd/episode_index.h"

namespace rcfd {

std::vector<int64_t> previous_index(const Dataset& d) {
  std::vector<int64_t> prev(static_cast<size_t>(d.size()), -1);
  for (Eigen::Index i = 1; i < d.size(); ++i) {
    const auto u = static_cast<size_t>(i);
    if (d.episode[u - 1] == d.episode[u] && d.step[u - 1] + 1 == d.step[u]) prev[u] = i - 1;
  }
  return prev;
}

bool same_state(const MatF& a, Eigen::Index i, const MatF& b, Eigen::Index k) {
  return (a.col(i).array() == b.col(k).array()).all();
}

EpisodeIndex::EpisodeIndex(const Dataset& d) : prev_(previous_index(d)), next_(static_cast<size_t>(d.size()), -1) {
  for (Eigen::Index i = 0; i < d.size(); ++i)
    if (prev_[static_cast<size_t>(i)] >= 0) next_[static_cast<size_t>(prev_[static_cast<size_t>(i)])] = i;
}

bool EpisodeIndex::certified(const Dataset& d, Eigen::Index i) const {
  const int64_t p = prev(i), q = next(i);
  const bool in_ok = p < 0 || same_state(d.obs, i, d.next_obs, p);
  const bool out_ok = q >= 0 && same_state(d.next_obs, i, d.obs, q);
  return in_ok && out_ok;
}

std::vector<Eigen::Index> EpisodeIndex::certified_among(const Dataset& d, const std::vector<Eigen::Index>& idx) const {
  std::vector<Eigen::Index> out;
  for (Eigen::Index i : idx)
    if (certified(d, i)) out.push_back(i);
  return out;
}

}  // namespace rcfd
