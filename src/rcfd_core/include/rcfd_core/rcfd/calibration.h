// rcfd_core: the GCAN's calibration (gcan.h): its per-channel normalisation, then on held-out
// data the clean mean of the attention edges, GDN's per-channel score statistics, the element and
// channel thresholds at the configured false-alarm rate, and the repair weights.
//
// Thresholds: half the false-alarm budget goes to the element score, half to single channels
// (split over the element's channels). Where the held-out states are certified clean by their
// duplicates (EpisodeIndex::certified) the observation's thresholds are empirical quantiles of
// their scores; actions and rewards cannot be certified from the log, and for them (or without
// certified states) a Gaussian fence on the robust spread of all held-out scores is used, read
// from the lower half only, which corruption (always in the upper tail) barely moves.
#pragma once

#include <vector>

#include "rcfd_core/data/dataset.h"

namespace rcfd {

class EpisodeIndex;
class Gcan;

/// robust per-channel scaling into g.scale_mean and g.scale_std: the median and IQR / 1.349
/// (kIqrPerStd) over the transitions idx
void robust_scale(Gcan& g, const Dataset& d, const std::vector<Eigen::Index>& idx);

/// Calibrates g's scores on held-out transitions: g.edge_mean on calib, then each channel's
/// statistics (GcanChannelStats: err and edge median and spread, threshold, low) and
/// g.group_threshold on hold_idx. certified: calib holds the held-out transitions certified clean
/// (their statistics and the observation's thresholds come from them); false: calib is hold_idx.
void calibrate_scores(Gcan& g, const Dataset& d, const EpisodeIndex& idx, const std::vector<Eigen::Index>& hold_idx,
                      const std::vector<Eigen::Index>& calib, bool certified);

/// The repair weights (GcanChannelStats::alpha): synthetic corruption of the clean transitions
/// calib (kRepairFitRate, kRepairFitNoise) drawn from rng, flagged channels predicted with their
/// current values hidden, and alpha_j by least squares per channel, clipped to [0, 1].
void fit_repair_weights(Gcan& g, const Dataset& d, const EpisodeIndex& idx, const std::vector<Eigen::Index>& calib,
                        Rng& rng);

}  // namespace rcfd
