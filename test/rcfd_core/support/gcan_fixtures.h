// Shared fixtures of the GCAN and runtime tests: the linear system's log with corrupted
// observations and a GCAN trained on it (each built once per test binary), bundle round trips
// and report look-ups.
#pragma once

#include <rcfd_core/data/bundle.h>
#include <rcfd_core/data/corrupt.h>
#include <rcfd_core/rcfd/gcan.h>
#include <rcfd_core/rcfd/gcan_training.h>
#include <rcfd_core/rcfd/repair_metrics.h>
#include <unistd.h>

#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "linear_system.h"

namespace rcfd_test {

/// a path under a per-process temporary directory
inline std::filesystem::path tmp(const std::string& name) {
  namespace fs = std::filesystem;
  fs::path p = fs::temp_directory_path() / ("rcfd_rcfd_test_" + std::to_string(::getpid())) / name;
  fs::create_directories(p.parent_path());
  return p;
}

/// the GCAN of the tests below: trained on and calibrated with the transitions the duplicate
/// copies certify clean (the RIQL protocol's logs, which these tests use)
inline rcfd::GcanConfig small_gcan() {
  rcfd::GcanConfig g;
  g.duplicates = true;
  g.embed = 32;
  g.hidden = 64;
  g.steps = 12000;
  g.batch = 64;
  g.lr = 2e-3;
  g.action_check_hidden = {64, 64};  // the linear system's inverse dynamics are simple
  g.action_check_steps = 1500;
  return g;
}

struct Corrupted {
  rcfd::Dataset clean, data;
  std::vector<rcfd::CorruptionEntry> truth;
};

/// the linear system's log (60 episodes of 100 steps) with observations corrupted at rate 0.3,
/// scale 1
inline const Corrupted& corrupted_obs() {
  static const Corrupted c = [] {
    Corrupted r;
    r.clean = linear_system_log(60, 100, 1);
    rcfd::CorruptionOptions o;
    o.elements = {rcfd::CorruptElement::kObs};
    o.rate = 0.3;
    o.scale = 1.0;
    o.seed = 3;
    auto res = rcfd::corrupt_dataset(r.clean, o);
    r.data = std::move(res.data);
    r.truth = std::move(res.records);
    return r;
  }();
  return c;
}

/// a GCAN trained on corrupted_obs()
inline const rcfd::Gcan& trained_gcan() {
  static const rcfd::Gcan g = [] { return rcfd::train_gcan(corrupted_obs().data, small_gcan(), 5); }();
  return g;
}

/// the linear system's log (60 episodes of 100 steps) with one element randomly corrupted at the
/// paper's rate 0.3 and scale 1
inline rcfd::CorruptionResult corrupted_linear_log(uint64_t log_seed, rcfd::CorruptElement e, uint64_t seed) {
  rcfd::CorruptionOptions o;
  o.elements = {e};
  o.rate = 0.3;
  o.scale = 1.0;
  o.seed = seed;
  return rcfd::corrupt_dataset(linear_system_log(60, 100, log_seed), o);
}

/// g through a bundle file (tmp(file)) and back; the saved bundle into *saved when asked
inline rcfd::Gcan round_trip(const rcfd::Gcan& g, const std::string& file, rcfd::Bundle* saved = nullptr) {
  rcfd::Bundle b;
  g.save(b);
  const auto path = tmp(file);
  b.metadata["rcfd.algo"] = "gcan";
  b.save(path.string());
  if (saved) *saved = b;
  return rcfd::Gcan::load(rcfd::Bundle::load(path.string()));
}

inline const rcfd::DetectionCounts& element(const rcfd::RepairReport& r, const std::string& name) {
  for (const auto& e : r.elements)
    if (e.element == name) return e;
  throw std::runtime_error("no element " + name);
}

}  // namespace rcfd_test
