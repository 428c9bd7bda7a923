// rcfd_core: the data-corruption protocols of RIQL (Yang et al., ICLR 2024), which the RCFD paper
// follows (its Appendix B.1); details in docs/corruption.md.
//
// Random: each transition is selected independently with probability `rate`, separately per
// element (obs -> act -> rew -> dyn). obs/act/dyn: x + lambda . std(x), lambda_j ~ U[-eps, eps],
// std the population std per dimension of that field over the dataset before it is corrupted;
// rew: replaced by U[-30 eps, 30 eps].
// Adversarial: an EDAC attacker pretrained on the clean data; 100 sign-gradient steps of size
// 0.01 eps (Adam's first step, as the reference re-creates its optimiser each iteration) on a
// perturbation p in std units clamped to [-eps, eps], minimising the attacker's mean Q:
// Q(s + p.std, a) for obs, Q(s, a + p.std) for act, Q(s' + p.std, pi(s' + p.std)) for dyn;
// rew: r <- -eps r.
// Protocols: RIQL's (kRiql) corrupts the obs and next_obs fields independently, so a corrupted
// state usually keeps a clean copy in the neighbouring transition (obs[i] is next_obs[i - 1]).
// The sensor-consistent protocol (kSensor) corrupts a reading wherever the log holds it: the
// change made to obs[i] is made to next_obs[i - 1] too (dyn: next_obs[i] and obs[i + 1]), where
// that transition is of the same episode and held the same clean values, as a faulty sensor
// corrupts a robot's own log.
#pragma once

#include <string>
#include <vector>

#include "rcfd_core/data/dataset.h"

namespace rcfd {

class Edac;

enum class CorruptElement { kObs, kAct, kRew, kDyn };
const char* element_name(CorruptElement e);
/// "obs,act,rew,dyn" -> elements (order of application is always obs, act, rew, dyn)
std::vector<CorruptElement> parse_elements(const std::string& list);

enum class CorruptProtocol { kRiql, kSensor };
const char* protocol_name(CorruptProtocol p);
/// "riql" or "sensor"
CorruptProtocol parse_protocol(const std::string& name);

struct CorruptionOptions {
  std::vector<CorruptElement> elements;
  bool adversarial = false;
  CorruptProtocol protocol = CorruptProtocol::kRiql;
  double rate = 0.3;   // probability that a transition is selected, per element
  double scale = 1.0;  // epsilon
  uint64_t seed = 0;
  int pgd_iterations = 100;
  int chunk = 4096;  // transitions per attack batch (memory only)
};

/// Ground truth for one corrupted field of one transition (rcfd_msgs/CorruptionRecord).
struct CorruptionEntry {
  uint32_t index = 0;  // transition index
  std::string field;   // observation, action, reward, next_observation
  std::string mode;    // random, adversarial
  std::vector<uint32_t> dims;
  std::vector<float> clean, corrupted;
};

struct ElementSummary {
  std::string element;
  size_t corrupted = 0;
  size_t twins = 0;                  // sensor protocol: copies in the neighbouring transition changed too
  double mean_abs_delta_std = 0;     // mean |delta_j| / std_j over corrupted entries (obs/act/dyn)
  double q_before = 0, q_after = 0;  // adversarial: attacker's mean Q over the selected transitions
};

struct CorruptionResult {
  Dataset data;
  std::vector<CorruptionEntry> records;
  std::vector<ElementSummary> summary;
};

/// Applies the corruption; `attacker` is required in adversarial mode for obs, act and dyn.
CorruptionResult corrupt_dataset(const Dataset& clean, const CorruptionOptions& opt, Edac* attacker = nullptr);

}  // namespace rcfd
