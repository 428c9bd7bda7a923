// rcfd_core: what every offline algorithm's training shares.
#include "rcfd_core/algorithms/offline.h"

namespace rcfd {

void sample_batch(const MatF& obs, const MatF& next_obs, const Dataset& d, Rng& rng, Batch& b) {
  const auto n = static_cast<uint64_t>(d.size());
  for (Eigen::Index j = 0; j < b.size(); ++j) {
    const auto i = static_cast<Eigen::Index>(rng.index(n));
    b.obs.col(j) = obs.col(i);
    b.next_obs.col(j) = next_obs.col(i);
    b.act.col(j) = d.act.col(i);
    b.rew(0, j) = d.rew(0, i);
    b.done(0, j) = d.terminal[static_cast<size_t>(i)] ? 1.0f : 0.0f;
    b.index[static_cast<size_t>(j)] = i;
  }
}

}  // namespace rcfd
