// rcfd sweep: experiment grids. A sweep spec (YAML) names the axes of a grid (robot, log,
// corruption, algorithm, seed, steps, named config variants); planning expands it into runs with
// stable ids (a hash of everything that decides a run's result); a worker runs one id
// (corrupting the log once for every run that shares it, training with resume, analysing) and
// appends one JSON line to the sweep's results file; the report turns that file into the docs'
// tables and plots. The backends (GNU parallel, Slurm job arrays) only call the worker.
#pragma once

#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace rcfd_sweep {

using nlohmann::json;

/// A mistake in a spec or in the sweep's files; the message names the file and the key.
struct SweepError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// The axes a grid may name, in the order ids and tables list them.
const std::vector<std::string>& axis_names();

struct Spec {
  std::string path;     // the spec file
  std::string name;     // the sweep's name (results lines carry it)
  std::string results;  // the results file (JSON lines; committed)
  std::string work;     // run folders, resolved configs, manifests, logs (not committed)
  std::string shared;   // corrupted logs and attackers, shared by every sweep that names the folder
  std::string log_path = "bags/{robot}-{log}.bag";  // where a (clean) log is, from the axes
  std::string config_path = "config/{robot}.yaml";  // the robot's configuration, from the axes
  std::string code_version;                         // part of every id: change it to rerun a grid
  json run;                              // eval_every, eval_episodes, analyze {samples, bootstrap}, attacker_steps
  json slurm;                            // partition, cpus / time / mem per algorithm (key "default" for the rest)
  json report;                           // tables and plots (see docs/sweeps.md)
  std::map<std::string, json> variants;  // name -> config overrides (merged over the robot's file)
  std::vector<json> points;              // the grid, one object per run: every axis' value
};

/// Reads and checks a spec; relative paths in it are taken from the current directory.
Spec load_spec(const std::string& path);

/// One run of the grid, resolved.
struct Run {
  std::string id;             // "<algo>-<robot>-<log>-<corruption>-<variant>-s<seed>-<hash>"
  json inputs;                // the point: every axis' value
  std::string source_log;     // the clean log
  std::string log;            // the log the run trains on (source_log when clean, else in shared/)
  std::string log_checksum;   // of source_log
  std::string corruption;     // "" when clean, else "<element>-<mode>-<protocol>-r<rate>-e<scale>-c<seed>"
  std::string robot_config;   // the robot's configuration (config_path), without the variant
  std::string config;         // resolved config file (work/configs/<hash>.yaml)
  std::string config_hash;    // of the robot's file with the variant merged in (parsed)
  std::string defaults_hash;  // of the defaults file that file names (parsed; not part of the id); "" if none
  // of the sections of that defaults file the run reads (env, train, its algorithm's); "" if none
  std::string defaults_sections_hash;
  std::string run_dir;  // work/runs/<id>
  bool clean() const { return corruption.empty(); }
};

/// Expands the spec: resolves every run's config (written to work/configs, atomically),
/// checksums its logs and computes the ids. Order: the spec's grid order, duplicates dropped.
std::vector<Run> plan(const Spec& spec);

/// The runs whose inputs match every filter "axis=v1,v2,..." (a run matches a filter when its
/// value of the axis is one of the listed ones; numbers compare as written in the inputs), in
/// their order. Throws SweepError naming the filter when it is malformed, names an axis no run
/// has, or when nothing matches.
std::vector<Run> select_runs(const std::vector<Run>& runs, const std::vector<std::string>& filters);

/// How many of the runs have a result (in `results`) made with other defaults than the run would
/// read now: the sections it reads (`defaults_sections_hash`) where the result records them, else
/// the whole defaults file (`defaults_hash`); results that record neither do not count. The
/// defaults are not part of a run's id, so such results count as done although a default changed.
size_t results_with_other_defaults(const std::vector<Run>& runs, const std::vector<json>& results);

/// 128-bit FNV-1a of the bytes, as 32 hex digits.
std::string hash_hex(const std::string& bytes);
/// hash_hex of a file's bytes (throws SweepError naming the file if it cannot be read).
std::string file_hash(const std::string& path);

/// Appends one line (a newline is added) under an exclusive lock, in one write, then fsyncs:
/// concurrent writers on one machine or over NFS with working locks lose and tear no lines.
void append_line(const std::string& path, const std::string& line);
/// Writes a file atomically (temporary file in the same folder, then rename).
void write_atomic(const std::string& path, const std::string& text);

/// Every parseable line of a results file (a missing file is empty). Lines that are not JSON
/// objects are counted in *bad (with the file and line number in *first_bad).
std::vector<json> read_results(const std::string& path, int* bad = nullptr, std::string* first_bad = nullptr);

/// Holds an flock on a file for its lifetime. try_lock: false when another process holds it.
class FileLock {
 public:
  FileLock() = default;
  ~FileLock();
  FileLock(const FileLock&) = delete;
  FileLock& operator=(const FileLock&) = delete;
  bool try_lock(const std::string& path);  // non-blocking
  void lock(const std::string& path);      // blocking
  void unlock();
  /// true when some process holds a lock on path (the file is not created)
  static bool held(const std::string& path);

 private:
  int fd_ = -1;
};

/// A value in a results line by dotted path ("final_normalized", "detection.observation.f1",
/// "inputs.seed", "analysis.mutual_information.ci95.0" for an array's element, "eval_curve.tail.3"
/// for the mean score of a curve's last 3 [step, score] points); nullopt when absent, not a number,
/// or a curve shorter than its tail.
std::optional<double> metric(const json& result, const std::string& path);

/// The Markdown of one table of the report (see docs/sweeps.md for its keys): rows are the
/// distinct values of `rows` axes, columns the values of `columns`, each cell the mean ± std of
/// `metric` over the results that share them (seeds), with n when it differs between cells.
std::string markdown_table(const std::vector<json>& results, const json& table, const std::string& where);

/// The Markdown of one comparison of the report (`comparisons:`, see docs/sweeps.md): `method`
/// against each of `against` (values of the `by` axis, default algo) over the cells of the
/// `cells` axes where every one of them has results: each method's mean over cells (of its mean
/// over seeds), and the difference from `method` to each other one and to the best of them with a
/// bootstrap 95 % interval (`bootstrap` resamples, default 10,000: cells drawn with replacement,
/// then each method's seeds within each drawn cell) and the share of resamples above 0.
std::string markdown_comparison(const std::vector<json>& results, const json& cmp, const std::string& where);

/// Learning curves for a plot: for every distinct value of the `panels` axes and the `series`
/// axis, the mean and std over seeds of the evaluation curve at each step.
json curve_data(const std::vector<json>& results, const json& plot);

}  // namespace rcfd_sweep
