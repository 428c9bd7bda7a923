// rcfd_core: the GCAN's input for one transition of a log (see transition_graph.h).
#include "rcfd_core/rcfd/transition_graph.h"

namespace rcfd {

void fill_graph(const Gcan& g, const MatF& now_obs, Eigen::Index now_i, Eigen::Index k, const MatF& obs,
                const MatF& act, const MatF& rew, const EpisodeIndex& idx, Eigen::Ref<MatF> out) {
  const int od = g.obs_dim(), ad = g.act_dim(), n = g.nodes(), w = g.config().window;
  auto put_ar = [&](int r, Eigen::Index c) {
    for (int j = 0; j < ad; ++j) out(r, od + j) = c >= 0 ? feature_of(g, od + j, act(j, c)) : 0.0f;
    out(r, n - 1) = c >= 0 ? feature_of(g, n - 1, rew(0, c)) : 0.0f;
  };
  for (int j = 0; j < od; ++j) out(0, j) = feature_of(g, j, now_obs(j, now_i));
  put_ar(0, k);
  out.row(w).setOnes();                             // every current value known...
  if (k < 0) out.row(w).segment(od, ad).setZero();  // ...but the action before an episode's first state
  Eigen::Index c = k;
  for (int r = 1; r < w; ++r) {
    for (int j = 0; j < od; ++j) out(r, j) = c >= 0 ? feature_of(g, j, obs(j, c)) : 0.0f;
    c = c >= 0 ? idx.prev(c) : -1;
    put_ar(r, c);
  }
}

}  // namespace rcfd
