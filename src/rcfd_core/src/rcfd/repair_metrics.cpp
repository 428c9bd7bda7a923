// rcfd_core: the metrics of an offline repair (see repair_metrics.h).
#include "rcfd_core/rcfd/repair_metrics.h"

#include <cmath>
#include <memory>
#include <nlohmann/json.hpp>

#include "rcfd_core/rcfd/gcan.h"

namespace rcfd {

namespace {

const char* const kElementNames[4] = {"observation", "action", "reward", "next_observation"};

// the corrupted channels of the records and their clean values, indexed as RepairFlags
struct Truth {
  Truth(Eigen::Index transitions, int nodes) : hit(transitions, nodes), nodes(nodes) {
    for (auto& v : clean) v.assign(static_cast<size_t>(transitions) * static_cast<size_t>(nodes), 0.0f);
  }
  float clean_value(int e, Eigen::Index i, int j) const {
    return clean[static_cast<size_t>(e)][static_cast<size_t>(i) * static_cast<size_t>(nodes) + static_cast<size_t>(j)];
  }
  RepairFlags hit;
  int nodes;
  std::vector<float> clean[4];
};

Truth truth_table(const Gcan& g, const Dataset& d, const std::vector<CorruptionEntry>& records) {
  const int n = g.nodes(), od = g.obs_dim(), ad = g.act_dim();
  Truth t(d.size(), n);
  for (const auto& r : records) {
    int e = -1, off = 0;
    if (r.field == "observation")
      e = kElementObs;
    else if (r.field == "action")
      e = kElementAct, off = od;
    else if (r.field == "reward")
      e = kElementRew, off = od + ad;
    else if (r.field == "next_observation")
      e = kElementNextObs;
    if (e < 0 || r.index >= d.size()) continue;
    for (size_t k = 0; k < r.dims.size(); ++k) {
      const int j = off + static_cast<int>(r.dims[k]);
      t.hit.set(e, r.index, j);
      t.clean[static_cast<size_t>(e)][static_cast<size_t>(r.index) * static_cast<size_t>(n) + static_cast<size_t>(j)] =
          k < r.clean.size() ? r.clean[k] : 0.0f;
    }
  }
  return t;
}

// value k of element e of transition i
float element_value(const Dataset& d, int e, int k, Eigen::Index i) {
  return e == kElementObs   ? d.obs(k, i)
         : e == kElementAct ? d.act(k, i)
         : e == kElementRew ? d.rew(0, i)
                            : d.next_obs(k, i);
}

double f1_of(double precision, double recall) {
  return precision + recall > 0 ? 2 * precision * recall / (precision + recall) : 0.0;
}

DetectionCounts count_element(const Gcan& g, const Dataset& d, const Dataset& out, const RepairFlags& flags,
                              const Truth* truth, int e) {
  const int od = g.obs_dim(), ad = g.act_dim(), n = g.nodes();
  const int lo = e == kElementAct ? od : e == kElementRew ? od + ad : 0;
  const int hi = e == kElementAct ? od + ad : e == kElementRew ? n : od;
  DetectionCounts c;
  c.element = kElementNames[e];
  c.checked = static_cast<size_t>(d.size());
  c.has_truth = truth != nullptr;
  double sb = 0, sa = 0;
  size_t cnt = 0;
  for (Eigen::Index i = 0; i < d.size(); ++i) {
    bool f = false, tr = false;
    for (int j = lo; j < hi; ++j) {
      const bool fj = flags.get(e, i, j);
      f = f || fj;
      c.channels_repaired += fj;
      if (!truth) continue;
      const bool tj = truth->hit.get(e, i, j);
      tr = tr || tj;
      c.channel_tp += fj && tj;
      c.channel_fp += fj && !tj;
      c.channel_fn += !fj && tj;
      if (tj) {
        const float cv = truth->clean_value(e, i, j);
        const float before = element_value(d, e, j - lo, i), after = element_value(out, e, j - lo, i);
        const double s = g.scale_std(j);
        sb += (before - cv) * (before - cv) / (s * s);
        sa += (after - cv) * (after - cv) / (s * s);
        ++cnt;
      }
    }
    c.flagged += f;
    if (truth) {
      c.truth += tr;
      c.tp += f && tr;
      c.fp += f && !tr;
      c.fn += !f && tr;
    }
  }
  if (truth) {
    c.precision = c.tp + c.fp ? double(c.tp) / double(c.tp + c.fp) : 0.0;
    c.recall = c.tp + c.fn ? double(c.tp) / double(c.tp + c.fn) : 0.0;
    c.f1 = f1_of(c.precision, c.recall);
    const double cp = c.channel_tp + c.channel_fp ? double(c.channel_tp) / double(c.channel_tp + c.channel_fp) : 0.0;
    const double cr = c.channel_tp + c.channel_fn ? double(c.channel_tp) / double(c.channel_tp + c.channel_fn) : 0.0;
    c.channel_f1 = f1_of(cp, cr);
    c.rmse_before = cnt ? std::sqrt(sb / double(cnt)) : 0.0;
    c.rmse_after = cnt ? std::sqrt(sa / double(cnt)) : 0.0;
  }
  return c;
}

}  // namespace

RepairReport repair_report(const Gcan& g, const Dataset& logged, const Dataset& repaired, const RepairFlags& flags,
                           const std::vector<CorruptionEntry>* truth) {
  RepairReport report;
  std::unique_ptr<Truth> t;
  if (truth) t = std::make_unique<Truth>(truth_table(g, logged, *truth));
  for (int e = 0; e < 4; ++e) report.elements.push_back(count_element(g, logged, repaired, flags, t.get(), e));
  return report;
}

std::string RepairReport::json() const {
  nlohmann::json j = nlohmann::json::array();
  for (const auto& c : elements) {
    nlohmann::json e = {{"element", c.element},
                        {"checked", c.checked},
                        {"flagged", c.flagged},
                        {"channels_repaired", c.channels_repaired}};
    if (c.has_truth) {
      e["corrupted"] = c.truth;
      e["precision"] = c.precision;
      e["recall"] = c.recall;
      e["f1"] = c.f1;
      e["channel_f1"] = c.channel_f1;
      e["repair_rmse_before"] = c.rmse_before;
      e["repair_rmse_after"] = c.rmse_after;
    }
    j.push_back(e);
  }
  return j.dump();
}

}  // namespace rcfd
