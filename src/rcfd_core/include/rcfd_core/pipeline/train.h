// rcfd_core: offline training from datasets: minibatches, observation normalisation, periodic
// in-process evaluation, a CSV log, checkpoints and exact resume.
#pragma once

#include <atomic>
#include <functional>
#include <limits>
#include <map>
#include <string>

#include "rcfd_core/algorithms/bc.h"
#include "rcfd_core/algorithms/cql.h"
#include "rcfd_core/algorithms/dt.h"
#include "rcfd_core/algorithms/edac.h"
#include "rcfd_core/algorithms/iql.h"
#include "rcfd_core/data/corrupt.h"
#include "rcfd_core/data/dataset.h"
#include "rcfd_core/rcfd/gcan_training.h"
#include "rcfd_core/rcfd/rcfd.h"

namespace rcfd {

/// One cell of RIQL's per-task table (RIQL_config.py::get_config): the values RIQL uses when the
/// log's corruption is `mode` (random, adversarial) on `element` (obs, act, rew, dyn). A value
/// left unset (negative, or 0 critics) keeps the section's.
struct RiqlCorruptionSetting {
  std::string mode, element;
  double huber_sigma = -1, quantile = -1;
  int num_critics = 0;
};

struct TrainOptions {
  std::string algo = "iql";  // a name of the registry (pipeline/registry.h): bc, iql, riql, cql, edac, rcfd, dt, rdt
  // the robot: a built-in name or a robot spec file (the config's `env`, resolved against its
  // folder); empty: the robot the log names (DatasetInfo.env). A spec without a model (a logged
  // real robot) trains without evaluations.
  std::string robot;
  int64_t steps = 100000;
  uint64_t seed = 0;
  int batch = 256;
  bool normalize_obs = false;
  /// rewards times 1000 / (max - min episode return of the log), the IQL paper's locomotion
  /// normalisation (iql, riql, rcfd, cql, edac)
  bool normalize_reward = false;
  int64_t eval_every = 10000;  // 0 = only at the end
  int eval_episodes = 10;
  uint64_t eval_seed = 42;  // every evaluation starts from the same initial states
  int64_t checkpoint_every = 10000;
  int64_t log_every = 1000;
  std::string run_dir;  // resolved config, log.csv, checkpoint.rcfd
  bool resume = false;
  IqlConfig iql;  // iql and riql (obs/act dims filled from the data)
  BcConfig bc;
  EdacConfig edac;
  CqlConfig cql;
  RcfdConfig rcfd;  // rcfd (its iql part is the value learning)
  DtConfig dt;      // dt and rdt (obs/act dims filled from the data)
  /// riql: RIQL's per-corruption settings (riql.per_corruption), the one matching the log's
  /// CorruptionRecords applied over the section's values (riql_setting_for)
  std::vector<RiqlCorruptionSetting> riql_per_corruption;
  /// Ground truth of the corruption (from the bag's CorruptionRecords): rcfd and rdt score their
  /// repair and correction with it; riql picks its per-corruption setting from its fields and
  /// mode, as RIQL's code picks it from its corruption flags. Nothing learns from it.
  const std::vector<CorruptionEntry>* truth = nullptr;
  std::function<void(const std::string&)> message;  // stage notes (GCAN training, repair)
  std::string config_text;                          // the resolved configuration, written to run_dir/config.yaml
  const std::atomic<bool>* stop = nullptr;          // set (e.g. by SIGINT): checkpoint now and return
};

/// The setting of `table` for the corruption `truth` describes: its mode, and the first of obs,
/// act, rew, dyn that it corrupts (RIQL's if-chain order); null when the table has no such cell or
/// there is no truth (a clean or a real log).
const RiqlCorruptionSetting* riql_setting_for(const std::vector<RiqlCorruptionSetting>& table,
                                              const std::vector<CorruptionEntry>* truth);

/// The IQL paper's reward scale for locomotion: 1000 / (max - min) over the returns of the log's
/// episodes (each episode id's rewards summed, an unfinished last one included). Throws, naming
/// the option, when the returns do not spread (fewer than two episodes, or all equal).
double reward_normalization_scale(const Dataset& d, double* min_return = nullptr, double* max_return = nullptr);

/// Reads `config/<robot>.yaml`: the `train` section and the section named after the algorithm.
/// Unknown keys are refused, naming the file and key.
TrainOptions load_train_options(const std::string& yaml_path, const std::string& algo);

struct TrainProgress {
  int64_t step = 0, steps = 0;
  double steps_per_s = 0;
  std::map<std::string, double> losses;
  double last_eval_return = 0, last_eval_normalized = 0;
  bool evaluated = false;
};

struct TrainResult {
  int64_t steps = 0;
  double seconds = 0, steps_per_s = 0;
  double final_return = 0, final_normalized = 0;  // RCFD: as served, through the runtime's repair
  double final_unrepaired_normalized = std::numeric_limits<double>::quiet_NaN();  // RCFD with GCAN: repair off
  std::vector<std::pair<int64_t, double>> eval_curve;                             // (step, normalised score)
  int64_t resumed_from = 0;
  bool interrupted = false;  // stopped early; the checkpoint holds the last step (resume with --resume)
  std::string repair_json;   // rcfd with GCAN: what the offline repair found and changed
  std::string report_json;   // the algorithm's own report (OfflineAlgorithm::report_json; RDT: its correction)
  GcanTrainReport gcan;
};

/// Trains and writes the policy bundle to out_path (atomic). Throws on bad options or data.
/// When opt.stop is set during training, the run checkpoints, writes nothing else and returns
/// with interrupted = true.
TrainResult train_offline(const Dataset& data, const TrainOptions& opt, const std::string& out_path,
                          const std::string& producer, const std::function<void(const TrainProgress&)>& progress = {});

/// Observation mean and std over observations and next observations, std + 1e-3 (as RIQL).
void obs_stats(const Dataset& d, VecF& mean, VecF& std);

}  // namespace rcfd
