// rcfd_core: the algorithms `rcfd train` knows, by name. Each entry says what the generic training
// loop needs: the defaults that differ from the plain config, how to read its config section, and
// how to build it (with an optional data stage, RCFD's diagnosis and repair of the log).
#pragma once

#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "rcfd_core/algorithms/offline.h"
#include "rcfd_core/data/dataset.h"

namespace rcfd {

struct TrainOptions;
struct TrainResult;
class ConfigSection;

/// An algorithm ready to train, and the data it learns from.
struct AlgorithmSetup {
  std::unique_ptr<OfflineAlgorithm> algo;
  /// the data to train on when the algorithm's data stage changed it (RCFD: the repaired log);
  /// null: the log itself
  std::shared_ptr<const Dataset> train_data;
  /// what the set-up chose, for the run's report.json (RIQL: its per-corruption setting); null: nothing
  nlohmann::json report = nullptr;
};

struct AlgorithmEntry {
  std::string name;
  /// defaults that differ from the plain configuration (e.g. RIQL's value learning)
  void (*defaults)(TrainOptions& o);
  /// reads the keys of the algorithm's config section (the section named after it)
  void (*read_section)(ConfigSection& s, TrainOptions& o);
  /// builds the algorithm for a log: runs its data stage (writing what it made into o.run_dir and
  /// its reports into res) and makes the algorithm
  AlgorithmSetup (*make)(const Dataset& log, const TrainOptions& o, TrainResult& res);
};

/// The entry for `name`; throws std::invalid_argument listing the known names.
const AlgorithmEntry& find_algorithm(const std::string& name);
/// Every registered name, in the order of the table.
std::vector<std::string> algorithm_names();

}  // namespace rcfd
