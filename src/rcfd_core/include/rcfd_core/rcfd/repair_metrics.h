// rcfd_core: what an offline repair (repair.h) found and changed, per element of the
// transitions, and with ground truth (the corruption records) its detection precision, recall and
// F1 and its repair error.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "rcfd_core/data/corrupt.h"
#include "rcfd_core/data/dataset.h"

namespace rcfd {

class Gcan;

/// What a diagnosis pass found and changed, per element.
struct DetectionCounts {
  std::string element;  // observation, next_observation, action, reward
  size_t checked = 0, flagged = 0, channels_repaired = 0;
  // with ground truth
  bool has_truth = false;
  size_t truth = 0, tp = 0, fp = 0, fn = 0;
  double precision = 0, recall = 0, f1 = 0;
  double rmse_before = 0, rmse_after = 0;  // over truly corrupted entries, normalised units
  size_t channel_tp = 0, channel_fp = 0, channel_fn = 0;
  double channel_f1 = 0;
};

struct RepairReport {
  std::vector<DetectionCounts> elements;
  std::string json() const;
};

/// The elements of a transition a repair judges, in the report's order.
enum RepairElement : int { kElementObs = 0, kElementAct = 1, kElementRew = 2, kElementNextObs = 3 };

/// Which channels a repair flagged: per element, per transition i and GCAN channel j (observation
/// channels, then action channels, then the reward, as the GCAN's nodes).
class RepairFlags {
 public:
  RepairFlags(Eigen::Index transitions, int nodes)
      : nodes_(nodes),
        flags_(4, std::vector<uint8_t>(static_cast<size_t>(transitions) * static_cast<size_t>(nodes), 0)) {}
  void set(int element, Eigen::Index i, int j) { flags_[static_cast<size_t>(element)][at(i, j)] = 1; }
  bool get(int element, Eigen::Index i, int j) const { return flags_[static_cast<size_t>(element)][at(i, j)] != 0; }

 private:
  size_t at(Eigen::Index i, int j) const {
    return static_cast<size_t>(i) * static_cast<size_t>(nodes_) + static_cast<size_t>(j);
  }
  int nodes_;
  std::vector<std::vector<uint8_t>> flags_;
};

/// The report of a repair of `logged` into `repaired` that flagged `flags`; with `truth`,
/// detection and repair quality (repair errors in g's normalised units).
RepairReport repair_report(const Gcan& g, const Dataset& logged, const Dataset& repaired, const RepairFlags& flags,
                           const std::vector<CorruptionEntry>* truth);

}  // namespace rcfd
