// rcfd: the command-line tool's shared pieces. Every subcommand lives in its own file with an
// argument struct, an add_<command>(app, commands) that registers it and its options, and a run
// function; main.cpp parses and runs the one chosen.
#pragma once

#include <rcfd_core/data/corrupt.h>
#include <rcfd_core/data/dataset.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace rcfd {
class RcfdRuntime;
}

namespace rcfd_cli {

namespace fs = std::filesystem;
using nlohmann::json;

/// A mistake in the command line or its inputs: main prints `rcfd: error: <what>` and exits 2.
struct UserError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// A registered (sub)subcommand; main runs `run` of the one whose `app` was parsed, passing the
/// command line (recorded as the producer of what the command writes).
struct Command {
  CLI::App* app;
  std::function<int(const std::string& cmdline)> run;
};
using Commands = std::vector<Command>;

// The subcommands, in the order `rcfd --help` lists them.
void add_bench(CLI::App& app, Commands& commands);  // bench engine, bench runtime, bench env
void add_subsample(CLI::App& app, Commands& commands);
void add_corrupt(CLI::App& app, Commands& commands);
void add_train(CLI::App& app, Commands& commands);
void add_analyze(CLI::App& app, Commands& commands);
void add_inspect(CLI::App& app, Commands& commands);
void add_import(CLI::App& app, Commands& commands);
void add_eval(CLI::App& app, Commands& commands);
void add_collect(CLI::App& app, Commands& commands);
void add_export(CLI::App& app, Commands& commands);
void add_urdf(CLI::App& app, Commands& commands);
void add_render(CLI::App& app, Commands& commands);
void add_sweep(CLI::App& app, Commands& commands);  // sweep plan, exec, run, submit, status, report

/// Set by SIGINT/SIGTERM: long jobs finish cleanly (collect writes what it has, train checkpoints).
extern std::atomic<bool> g_stop;
/// Installs the handlers that set g_stop.
void install_stop_handlers();
/// Started by roslaunch (train.launch): drops the __name:= / __log:= remapping arguments it appends.
void drop_roslaunch_args(int& argc, char** argv);
/// A script of the rcfd_ros package (scripts/<file>) found on ROS_PACKAGE_PATH, else in the source
/// tree this binary was built from.
std::string package_script(const std::string& file);
/// "rcfd <arguments>"
std::string command_line(int argc, char** argv);

/// Adds the `--json` flag every command has.
void add_json_flag(CLI::App* cmd, bool& json);

/// Runs a shell command, returns its stdout (stderr passes through) and exit status.
std::pair<std::string, int> run_capture(const std::string& cmd);
std::string last_line(const std::string& s);
/// "1h05m" or "3m07s"
std::string fmt_duration(double s);

/// Reads a transition bag, refusing one with errors (pointing at `rcfd inspect`).
rcfd::Dataset read_valid_bag(const std::string& path, std::vector<rcfd::CorruptionEntry>* records = nullptr,
                             double* dt = nullptr);

/// The control period to stamp a bag derived from `d` with: a built-in robot's own, else the one
/// the source bag's stamps imply (`bag_dt`, from read_valid_bag); refuses a bag with no period.
double control_period(const rcfd::Dataset& d, double bag_dt, const std::string& path);
/// Refuses a bag whose observation channels are not the model's.
void require_model_channels(const rcfd::Dataset& d, const std::string& bag, const rcfd::RcfdRuntime& rt);
/// Refuses an output path whose directory does not exist (named `--out` in the message).
void require_out_dir(const std::string& out);

}  // namespace rcfd_cli
