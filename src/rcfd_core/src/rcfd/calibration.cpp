// rcfd_core: the GCAN's calibration (see calibration.h).
#include "rcfd_core/rcfd/calibration.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <set>

#include "rcfd_core/rcfd/gcan.h"
#include "rcfd_core/rcfd/robust_stats.h"
#include "rcfd_core/rcfd/transition_graph.h"

namespace rcfd {

void robust_scale(Gcan& g, const Dataset& d, const std::vector<Eigen::Index>& idx) {
  const int n = g.nodes(), od = g.obs_dim(), ad = g.act_dim();
  VecF& mean = g.scale_mean;
  VecF& sd = g.scale_std;
  mean.resize(n);
  sd.resize(n);
  std::vector<float> v;
  v.reserve(idx.size());
  for (int j = 0; j < n; ++j) {
    v.clear();
    for (Eigen::Index i : idx) v.push_back(j < od ? d.obs(j, i) : j < od + ad ? d.act(j - od, i) : d.rew(0, i));
    mean(j) = quantile_of(v, 0.5);
    sd(j) = (quantile_of(v, 0.75) - quantile_of(v, 0.25)) / kIqrPerStd + kScaleFloor;
  }
}

namespace {

using Columns = std::vector<std::vector<float>>;  // per channel, one value per transition

// the prediction errors and edge deviations of the held-out transitions, per channel: all of them,
// and those of the calibration set
struct HeldOut {
  Columns err, dev, clean_err, clean_dev;
};

void fit_edge_mean(Gcan& g, const Dataset& d, const EpisodeIndex& idx, const std::vector<Eigen::Index>& calib) {
  const int n = g.nodes();
  MatF feats(g.config().window + 1, n), full = g.edge_mask();
  GcanWorkspace ws;
  g.edge_mean.setZero();
  for (Eigen::Index i : calib) {
    fill_graph(g, d.next_obs, i, i, d.obs, d.act, d.rew, idx, feats);
    g.predict(feats, full, ws);
    g.edge_mean += ws.e;
  }
  g.edge_mean /= static_cast<float>(calib.size());
}

HeldOut held_out_errors(const Gcan& g, const Dataset& d, const EpisodeIndex& idx,
                        const std::vector<Eigen::Index>& hold_idx, const std::vector<Eigen::Index>& calib) {
  const int n = g.nodes();
  MatF feats(g.config().window + 1, n), full = g.edge_mask();
  GcanWorkspace ws;
  HeldOut h;
  for (Columns* c : {&h.err, &h.dev, &h.clean_err, &h.clean_dev}) c->resize(static_cast<size_t>(n));
  const std::set<Eigen::Index> clean_set(calib.begin(), calib.end());
  for (Eigen::Index i : hold_idx) {
    fill_graph(g, d.next_obs, i, i, d.obs, d.act, d.rew, idx, feats);
    g.predict(feats, full, ws);
    const bool c = clean_set.count(i) > 0;
    for (int j = 0; j < n; ++j) {
      const float e = std::abs(ws.pred(j) - feats(0, j));
      h.err[static_cast<size_t>(j)].push_back(e);
      h.dev[static_cast<size_t>(j)].push_back(ws.dev(j));
      if (c) {
        h.clean_err[static_cast<size_t>(j)].push_back(e);
        h.clean_dev[static_cast<size_t>(j)].push_back(ws.dev(j));
      }
    }
  }
  return h;
}

// GDN's normalisation statistics of each channel (from normal data: the certified transitions if
// any), then the channel scores of the held-out transitions: all (scores) and certified (clean)
void channel_statistics(Gcan& g, const HeldOut& h, bool certified, Columns& scores, Columns& clean) {
  const int n = g.nodes(), od = g.obs_dim();
  scores.assign(static_cast<size_t>(n), {});
  clean.assign(static_cast<size_t>(n), {});
  for (int j = 0; j < n; ++j) {
    const auto u = static_cast<size_t>(j);
    auto& s = g.stats[u];
    const auto& e = certified ? h.clean_err[u] : h.err[u];
    const auto& v = certified ? h.clean_dev[u] : h.dev[u];
    s.err_median = quantile_of(e, 0.5);
    // an uncertifiable channel (action, reward) may hold corrupted values in its upper tail: its
    // spread comes from the lower half (kHalfNormalIqrPerLowerHalf)
    s.err_iqr = j < od && certified ? quantile_of(e, 0.75) - quantile_of(e, 0.25)
                                    : kHalfNormalIqrPerLowerHalf * (s.err_median - quantile_of(e, 0.25));
    s.edge_median = quantile_of(v, 0.5);
    s.edge_iqr = quantile_of(v, 0.75) - quantile_of(v, 0.25);
    for (size_t k = 0; k < h.err[u].size(); ++k) scores[u].push_back(g.channel_score(j, h.err[u][k], h.dev[u][k]));
    for (size_t k = 0; k < h.clean_err[u].size(); ++k)
      clean[u].push_back(g.channel_score(j, h.clean_err[u][k], h.clean_dev[u][k]));
  }
}

// The Gaussian fence at quantile q: scores are shifted absolute errors, |N(0, s)| + c, whose
// median and first quartile sit at 0.674 s and 0.319 s, so s = (Q50 - Q25) / 0.355 and the
// q-quantile of the clean scores is Q50 + s (z_((1+q)/2) - 0.674).
float normal_fence(const std::vector<float>& x, double q) {
  const float med = quantile_of(x, 0.5), s = (med - quantile_of(x, 0.25)) / kHalfNormalLowerHalf;
  return med + s * static_cast<float>(normal_quantile(0.5 * (1 + q)) - kHalfNormalMedian);
}

// the element and channel thresholds at the false-alarm rate (see calibration.h)
void thresholds(Gcan& g, const Columns& scores, const Columns& clean, bool calibration_clean) {
  const int od = g.obs_dim(), ad = g.act_dim();
  const double f = g.config().false_alarm;
  const int gsize[3] = {od, ad, 1};
  for (int grp = 0; grp < 3; ++grp) {
    const int lo = grp == 0 ? 0 : grp == 1 ? od : od + ad, hi = lo + gsize[grp];
    const bool certified = grp == 0 && calibration_clean;
    const Columns& sc = certified ? clean : scores;
    const double q_ch = 1 - kFalseAlarmSplit * f / gsize[grp];
    std::vector<float> agg;
    const size_t rows = sc[static_cast<size_t>(lo)].size();
    for (size_t k = 0; k < rows; ++k) {
      // the empirical quantile takes the decision's clipped mean; the fence needs the raw mean
      // (clipping at 0 would squeeze the spread it reads)
      float m = 0;
      for (int j = lo; j < hi; ++j) {
        const float x = sc[static_cast<size_t>(j)][k];
        m += certified ? std::clamp(x, 0.0f, kScoreClip) : x;
      }
      agg.push_back(m / static_cast<float>(hi - lo));
    }
    const double q_el = 1 - kFalseAlarmSplit * f;
    g.group_threshold[grp] = certified ? quantile_of(agg, q_el) : normal_fence(agg, q_el);
    for (int j = lo; j < hi; ++j) {
      auto& s = g.stats[static_cast<size_t>(j)];
      const auto& x = sc[static_cast<size_t>(j)];
      s.threshold = certified ? quantile_of(x, q_ch) : normal_fence(x, q_ch);
      s.low = certified ? quantile_of(x, kLowQuantile) : normal_fence(x, kLowQuantile);
    }
  }
}

void debug_print(const Gcan& g) {
  if (!std::getenv("RCFD_GCAN_DEBUG")) return;
  for (int j = 0; j < g.nodes(); ++j) {
    const auto& s = g.stats[static_cast<size_t>(j)];
    std::fprintf(stderr, "gcan ch %2d err med %.4f iqr %.4f edge med %.4f iqr %.4f thr %.3f low %.3f\n", j,
                 s.err_median, s.err_iqr, s.edge_median, s.edge_iqr, s.threshold, s.low);
  }
  std::fprintf(stderr, "gcan groups %.3f %.3f %.3f\n", g.group_threshold[0], g.group_threshold[1],
               g.group_threshold[2]);
}

}  // namespace

void calibrate_scores(Gcan& g, const Dataset& d, const EpisodeIndex& idx, const std::vector<Eigen::Index>& hold_idx,
                      const std::vector<Eigen::Index>& calib, bool certified) {
  fit_edge_mean(g, d, idx, calib);
  const HeldOut h = held_out_errors(g, d, idx, hold_idx, calib);
  Columns scores, clean;
  channel_statistics(g, h, certified, scores, clean);
  thresholds(g, scores, clean, certified);
  debug_print(g);
}

void fit_repair_weights(Gcan& g, const Dataset& d, const EpisodeIndex& idx, const std::vector<Eigen::Index>& calib,
                        Rng& rng) {
  const int n = g.nodes(), w = g.config().window;
  MatF feats(w + 1, n), full = g.edge_mask();
  GcanWorkspace ws;
  std::vector<double> num(static_cast<size_t>(n), 0.0), den(static_cast<size_t>(n), 0.0);
  for (Eigen::Index i : calib) {
    fill_graph(g, d.next_obs, i, i, d.obs, d.act, d.rew, idx, feats);
    const VecF clean_now = feats.row(0).transpose();
    std::vector<int> hit;
    for (int j = 0; j < n; ++j)
      if (rng.uniform() < kRepairFitRate) hit.push_back(j);
    if (hit.empty()) hit.push_back(static_cast<int>(rng.index(static_cast<uint64_t>(n))));
    std::vector<float> corrupted(static_cast<size_t>(n));
    for (int j : hit) {
      corrupted[static_cast<size_t>(j)] =
          clip_feature(feats(0, j) + static_cast<float>(rng.uniform(-kRepairFitNoise, kRepairFitNoise)));
      feats(0, j) = 0.0f;  // flagged: predicted with its current value hidden
      feats(w, j) = 0.0f;
    }
    g.predict(feats, full, ws);
    for (int j : hit) {
      const double x = corrupted[static_cast<size_t>(j)];
      const double r = ws.pred(j) - x, c = clean_now(j) - x;
      num[static_cast<size_t>(j)] += r * c;
      den[static_cast<size_t>(j)] += r * r;
    }
  }
  for (int j = 0; j < n; ++j) {
    const auto u = static_cast<size_t>(j);
    g.stats[u].alpha = den[u] > 0 ? static_cast<float>(std::clamp(num[u] / den[u], 0.0, 1.0)) : 1.0f;
  }
}

}  // namespace rcfd
