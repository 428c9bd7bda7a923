// rcfd_core: the GCAN's input for one transition of a log (the graph of gcan.h: the "now" row,
// the window's past rows and the row of known values), normalised by the GCAN's scale and
// clipped to kFeatureClip.
#pragma once

#include <algorithm>

#include "rcfd_core/rcfd/episode_index.h"
#include "rcfd_core/rcfd/gcan.h"

namespace rcfd {

/// v clipped to the GCAN's feature range
inline float clip_feature(float v) { return std::clamp(v, -kFeatureClip, kFeatureClip); }

/// channel j's raw value as a GCAN feature: normalised by g's scale and clipped
inline float feature_of(const Gcan& g, int j, float raw) {
  return clip_feature((raw - g.scale_mean(j)) / g.scale_std(j));
}

/// channel j's feature value back in raw units
inline float raw_of(const Gcan& g, int j, float v) { return v * g.scale_std(j) + g.scale_mean(j); }

/// The graph of a transition k into out ((window + 1) x nodes): "now" holds the state that follows
/// it (now_obs column now_i) and its action and reward (column k of act/rew; zeros when k < 0); past
/// row r holds the state before (obs column c_{r-1}) and the action and reward before that (column
/// c_r), c_0 = k, c_r = idx.prev(c_{r-1}); the last row marks every current value known but the
/// action before an episode's first state (k < 0).
void fill_graph(const Gcan& g, const MatF& now_obs, Eigen::Index now_i, Eigen::Index k, const MatF& obs,
                const MatF& act, const MatF& rew, const EpisodeIndex& idx, Eigen::Ref<MatF> out);

}  // namespace rcfd
