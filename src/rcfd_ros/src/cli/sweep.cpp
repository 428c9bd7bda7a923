// rcfd sweep: experiment grids (rcfd_ros/sweep.h holds specs, ids, results and tables).
//   plan    expand a spec: how many runs, which are done, the core-hours left
//   exec    one run by id (the worker every backend calls)
//   run     the whole grid on this machine through GNU parallel
//   submit  the grid's pending runs as Slurm job arrays, one per algorithm
//   status  done / running / failed / pending with a progress bar and an ETA
//   report  the spec's Markdown tables and PNG plots from the results file
#include <fcntl.h>
#include <rcfd_ros/sweep.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <chrono>
#include <csignal>
#include <ctime>
#include <fstream>
#include <iostream>
#include <iterator>
#include <set>
#include <sstream>
#include <thread>

#include "common.h"
#include "rcfd_build_commit.h"

namespace rcfd_cli {

namespace {

using rcfd_sweep::Run;
using rcfd_sweep::Spec;

std::string self_exe() { return fs::read_symlink("/proc/self/exe").string(); }

std::string cpu_model() {
  std::ifstream f("/proc/cpuinfo");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("model name", 0) == 0) {
      const auto c = line.find(':');
      return c == std::string::npos ? line : line.substr(line.find_first_not_of(" \t", c + 1));
    }
  return "unknown";
}

int threads_per_run() {
  const char* t = std::getenv("OMP_NUM_THREADS");
  const int n = t ? std::atoi(t) : 0;
  return n > 0 ? n : static_cast<int>(std::thread::hardware_concurrency());
}

std::string now_iso() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

// the commit of the tree the run is started in (its configs and specs), "-dirty" when tracked
// files other than results and documents (JSON lines, Markdown, PNG) differ from it; "" outside a
// git checkout. The binary's own commit is RCFD_BUILD_COMMIT (recorded beside it)
std::string git_commit() {
  const auto [out, rc] = run_capture("git rev-parse --short=12 HEAD 2>/dev/null");
  if (rc != 0) return "";
  const auto [diff, drc] =
      run_capture("git diff --quiet HEAD -- . ':(exclude)*.jsonl' ':(exclude)*.md' ':(exclude)*.png' 2>/dev/null");
  return last_line(out) + (drc == 1 ? "-dirty" : "");
}

std::string read_file(const std::string& path) {
  std::ifstream f(path);
  std::ostringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::string tail(const std::string& path, size_t lines) {
  const std::string s = read_file(path);
  size_t pos = s.size(), n = 0;
  while (pos > 0 && n <= lines) {
    pos = s.rfind('\n', pos - 1);
    if (pos == std::string::npos) return s;
    ++n;
  }
  return s.substr(pos + 1);
}

// the child the worker waits for; SIGINT/SIGTERM are passed on to it (train then checkpoints)
volatile pid_t g_child = 0;
volatile sig_atomic_t g_signalled = 0;
void forward_signal(int sig) {
  g_signalled = sig;
  if (g_child > 0) ::kill(g_child, sig);
}

// runs argv with stdout to out_file (truncated) and stderr appended to err_file (both inherited
// when out_file is empty); the exit status, 128 + the signal when one ended it
int spawn(const std::vector<std::string>& argv, const std::string& out_file, const std::string& err_file) {
  const pid_t pid = ::fork();
  if (pid < 0) throw UserError(std::string("fork failed: ") + std::strerror(errno));
  if (pid == 0) {
    if (!out_file.empty()) {
      ::prctl(PR_SET_PDEATHSIG, SIGTERM);  // a worker killed outright takes its child along (it checkpoints)
      const int o = ::open(out_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      const int e = ::open(err_file.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
      if (o < 0 || e < 0) _exit(127);
      ::dup2(o, 1);
      ::dup2(e, 2);
    }
    std::vector<char*> args;
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    ::execv(args[0], args.data());
    _exit(127);
  }
  g_child = pid;
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  g_child = 0;
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  return 128 + (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
}

std::string num(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

const Run& find_run(const std::vector<Run>& runs, const std::string& id, const Spec& spec) {
  for (const Run& r : runs)
    if (r.id == id) return r;
  throw UserError("run " + id + " is not in " + spec.path + " (rcfd sweep plan " + spec.path + " lists its runs)");
}

std::set<std::string> done_ids(const Spec& spec) {
  int bad = 0;
  std::string first;
  std::set<std::string> ids;
  for (const json& r : rcfd_sweep::read_results(spec.results, &bad, &first))
    if (r.contains("id") && r["id"].is_string()) ids.insert(r["id"].get<std::string>());
  if (bad > 0)
    std::fprintf(stderr, "[sweep] %s: %d line(s) are not JSON (first: %s)\n", spec.results.c_str(), bad, first.c_str());
  return ids;
}

// ---- the worker ----------------------------------------------------------------------------

// the corrupted log, built once: the first worker builds it under a lock, the others wait
void ensure_log(const Spec& spec, const Run& r) {
  if (r.clean() || fs::exists(r.log)) return;
  rcfd_sweep::FileLock lock;
  lock.lock(r.log + ".lock");
  if (fs::exists(r.log)) return;
  const json& p = r.inputs;
  const std::string tmp =
      (fs::path(r.log).parent_path() / (fs::path(r.log).stem().string() + ".tmp" + std::to_string(::getpid()) + ".bag"))
          .string();
  std::vector<std::string> argv = {self_exe(),   "corrupt",
                                   "--in",       r.source_log,
                                   "--out",      tmp,
                                   "--element",  p["element"].get<std::string>(),
                                   "--mode",     p["mode"].get<std::string>(),
                                   "--protocol", p["protocol"].get<std::string>(),
                                   "--rate",     num(p["rate"]),
                                   "--scale",    num(p["scale"]),
                                   "--seed",     num(p["corruption_seed"]),
                                   "--json"};
  rcfd_sweep::FileLock attacker_lock;
  if (p["mode"] == "adversarial") {
    // one attacker per clean log, shared by every element and sweep that corrupts it
    const std::string attacker =
        (fs::path(spec.shared) / (p["robot"].get<std::string>() + "-" + p["log"].get<std::string>() + "-" +
                                  r.log_checksum.substr(0, 8) + ".edac.rcfd"))
            .string();
    attacker_lock.lock(attacker + ".lock");
    argv.insert(argv.end(), {"--attacker", attacker, "--attacker-steps", num(spec.run.value("attacker_steps", 20000)),
                             "--config", r.robot_config});
  }
  const std::string log = r.log + ".log";
  std::fprintf(stderr, "[sweep] %s: building %s\n", r.id.c_str(), r.log.c_str());
  const int rc = spawn(argv, r.log + ".out", log);
  if (rc != 0 || !fs::exists(tmp)) {
    fs::remove(tmp);
    throw UserError("building the corrupted log " + r.log + " failed (exit " + std::to_string(rc) + "; " + log +
                    "):\n" + tail(log, 8));
  }
  fs::rename(tmp, r.log);
}

// the train JSON's repair list as detection.<element>.{f1, precision, ...}
json detection(const json& train) {
  json d = json::object();
  if (!train.contains("repair")) return d;
  for (const auto& e : train["repair"]) {
    json m = e;
    const std::string el = m.value("element", "?");
    m.erase("element");
    d[el] = m;
  }
  return d;
}

struct ExecArgs {
  std::string spec, id;
};

int fail_run(const Run& r, const std::string& stage, int rc, const std::string& log, const std::string& what = "") {
  const json f = {{"id", r.id},      {"stage", stage}, {"exit", rc},           {"log", log},
                  {"at", now_iso()}, {"error", what},  {"tail", tail(log, 12)}};
  rcfd_sweep::write_atomic(r.run_dir + "/failed.json", f.dump(1) + "\n");
  std::fprintf(stderr, "[sweep] %s: %s failed (exit %d); log %s\n%s", r.id.c_str(), stage.c_str(), rc, log.c_str(),
               tail(log, 12).c_str());
  return 1;
}

// Stops the worker when the local sweep that started it is gone (killed outright): GNU parallel
// may run a job through a shell, so the worker's own parent can outlive the sweep.
class SweepWatch {
 public:
  SweepWatch() {
    const char* p = std::getenv("RCFD_SWEEP_PID");
    const pid_t pid = p ? static_cast<pid_t>(std::atol(p)) : 0;
    if (pid <= 0) return;
    thread_ = std::thread([this, pid] {
      bool gone = false;
      while (!done_) {
        gone = gone || (::kill(pid, 0) != 0 && errno == ESRCH);
        if (gone) forward_signal(SIGTERM);  // again and again: also reaches a child started after
        std::this_thread::sleep_for(std::chrono::milliseconds(200));
      }
    });
  }
  ~SweepWatch() {
    done_ = true;
    if (thread_.joinable()) thread_.join();
  }

 private:
  std::atomic<bool> done_{false};
  std::thread thread_;
};

int run_exec(const ExecArgs& a) {
  // stopped with the backend that started it (GNU parallel, a Slurm step) even when that is killed
  ::prctl(PR_SET_PDEATHSIG, SIGTERM);
  const SweepWatch watch;
  const Spec spec = rcfd_sweep::load_spec(a.spec);
  const std::vector<Run> runs = rcfd_sweep::plan(spec);
  const Run& r = find_run(runs, a.id, spec);
  if (done_ids(spec).count(r.id)) {
    std::printf("[sweep] %s: done already (%s)\n", r.id.c_str(), spec.results.c_str());
    return 0;
  }
  fs::create_directories(r.run_dir);
  rcfd_sweep::FileLock lock;
  if (!lock.try_lock(r.run_dir + "/lock")) {
    std::printf("[sweep] %s: running in another worker\n", r.id.c_str());
    return 75;  // EX_TEMPFAIL: neither done nor failed; GNU parallel's --resume-failed tries it again
  }
  if (done_ids(spec).count(r.id)) return 0;  // finished while this worker waited
  fs::remove(r.run_dir + "/failed.json");
  const std::string commit = git_commit();  // at the start: the tree the binary was started from
  std::signal(SIGINT, forward_signal);
  std::signal(SIGTERM, forward_signal);
  const auto t0 = std::chrono::steady_clock::now();
  try {
    ensure_log(spec, r);
  } catch (const std::exception& e) {
    return fail_run(r, "corrupt", 1, r.log + ".log", e.what());
  }
  if (g_signalled) return 130;
  const json& p = r.inputs;
  std::vector<std::string> argv = {self_exe(),  "train",
                                   "--algo",    p["algo"].get<std::string>(),
                                   "--bag",     r.log,
                                   "--config",  r.config,
                                   "--steps",   num(p["steps"]),
                                   "--seed",    num(p["seed"]),
                                   "--out",     r.run_dir + "/model.rcfd",
                                   "--run-dir", r.run_dir,
                                   "--resume",  "--json"};
  if (p.contains("matmul")) argv.insert(argv.end(), {"--matmul", p["matmul"].get<std::string>()});
  if (spec.run.contains("eval_every")) argv.insert(argv.end(), {"--eval-every", num(spec.run["eval_every"])});
  if (spec.run.contains("eval_episodes")) argv.insert(argv.end(), {"--eval-episodes", num(spec.run["eval_episodes"])});
  const std::string log = r.run_dir + "/train.log";
  std::fprintf(stderr, "[sweep] %s: training (%s)\n", r.id.c_str(), log.c_str());
  int rc = spawn(argv, r.run_dir + "/train.out", log);
  if (rc == 130 || g_signalled) {
    std::fprintf(stderr, "[sweep] %s: stopped; its checkpoint is in %s (the next run of the sweep resumes it)\n",
                 r.id.c_str(), r.run_dir.c_str());
    return 130;
  }
  if (rc != 0) return fail_run(r, "train", rc, log);
  json train;
  try {
    train = json::parse(last_line(read_file(r.run_dir + "/train.out")));
  } catch (const std::exception&) {
    return fail_run(r, "train (no JSON summary)", rc, r.run_dir + "/train.out");
  }
  json analysis;
  if (p["algo"] == "rcfd" && spec.run.contains("analyze")) {
    const json& an = spec.run["analyze"];
    std::vector<std::string> av = {self_exe(), "analyze",      "--model", r.run_dir + "/model.rcfd", "--bag", r.log,
                                   "--seed",   num(p["seed"]), "--json"};
    if (an.is_object() && an.contains("samples")) av.insert(av.end(), {"--samples", num(an["samples"])});
    if (an.is_object() && an.contains("bootstrap")) av.insert(av.end(), {"--bootstrap", num(an["bootstrap"])});
    const std::string alog = r.run_dir + "/analyze.log";
    rc = spawn(av, r.run_dir + "/analyze.out", alog);
    if (g_signalled) return 130;
    if (rc != 0) return fail_run(r, "analyze", rc, alog);
    try {
      analysis = json::parse(last_line(read_file(r.run_dir + "/analyze.out")));
    } catch (const std::exception&) {
      return fail_run(r, "analyze (no JSON summary)", rc, r.run_dir + "/analyze.out");
    }
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  json res = {{"id", r.id},
              {"sweep", spec.name},
              {"inputs", p},
              {"log", r.source_log},
              {"log_checksum", r.log_checksum},
              {"config_hash", r.config_hash},
              {"defaults_hash", r.defaults_hash},
              {"defaults_sections_hash", r.defaults_sections_hash},
              {"code_version", spec.code_version},
              {"commit", commit},
              {"binary_commit", RCFD_BUILD_COMMIT},
              {"cpu", cpu_model()},
              {"threads", threads_per_run()},
              {"wall_s", wall},
              {"finished", now_iso()}};
  for (const char* k : {"final_normalized", "final_return", "final_unrepaired_normalized", "steps_per_s", "seconds",
                        "eval_curve", "resumed_from", "matmul", "matmul_kernel", "transitions", "gcan", "correction",
                        "riql_setting", "reward_normalization"})
    if (train.contains(k)) res[k] = train[k];
  if (train.contains("repair")) res["detection"] = detection(train);
  if (!analysis.is_null()) res["analysis"] = analysis;
  // what the corruption did, per element (adversarial: how far the attack lowered the attacker's Q)
  if (!r.clean() && fs::exists(r.log + ".out")) {
    try {
      const json c = json::parse(last_line(read_file(r.log + ".out")));
      if (c.contains("elements")) res["corruption"] = c["elements"];
    } catch (const std::exception&) {
      // a summary that does not parse is left out; the run's own result stands
    }
  }
  rcfd_sweep::write_atomic(r.run_dir + "/result.json", res.dump(1) + "\n");
  rcfd_sweep::append_line(spec.results, res.dump());
  std::printf("[sweep] %s: done in %s, normalised score %.1f\n", r.id.c_str(), fmt_duration(wall).c_str(),
              res.value("final_normalized", 0.0));
  return 0;
}

// ---- plan and status -----------------------------------------------------------------------

enum class State { kDone, kRunning, kFailed, kPartial, kPending };

State state_of(const Run& r, const std::set<std::string>& done) {
  if (done.count(r.id)) return State::kDone;
  if (rcfd_sweep::FileLock::held(r.run_dir + "/lock")) return State::kRunning;
  if (fs::exists(r.run_dir + "/failed.json")) return State::kFailed;
  if (fs::exists(r.run_dir + "/checkpoint.rcfd")) return State::kPartial;
  return State::kPending;
}

const char* state_name(State s) {
  switch (s) {
    case State::kDone:
      return "done";
    case State::kRunning:
      return "running";
    case State::kFailed:
      return "failed";
    case State::kPartial:
      return "partial";
    default:
      return "pending";
  }
}

// the median of a non-empty list
double median_of(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t m = v.size() / 2;
  return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

// core-seconds of one run, from finished runs of the same algorithm (same robot preferred): its
// steps at their steps/s plus their fixed cost (reading the log, RCFD's GCAN stage, evaluations:
// wall time not spent in gradient steps), times their threads; negative when nothing is measured
double core_seconds(const Run& r, const std::vector<json>& results) {
  // per finished run of the algorithm (the same robot preferred) its core time per gradient step
  // and its fixed cost; the medians over those runs, so that a run slowed by other jobs or paused
  // (SIGSTOP) does not stand for every other. Runs of a few steps say little about a step's cost:
  // only runs of at least a tenth of this run's steps give the step time, when there are any.
  std::vector<double> step_s[2], fixed[2], short_step_s[2];
  const double want = r.inputs["steps"].get<double>();
  for (const json& x : results) {
    if (!x.contains("inputs") || x["inputs"].value("algo", "") != r.inputs["algo"] || !x.contains("steps_per_s") ||
        !x.contains("wall_s"))
      continue;
    const double sps = std::max(1e-9, x["steps_per_s"].get<double>()), threads = x.value("threads", 1);
    const double steps = std::max(1.0, x["inputs"].value("steps", 0.0) - x.value("resumed_from", 0.0));
    for (int k = 0; k < 2; ++k) {
      if (k == 0 && x["inputs"].value("robot", "") != r.inputs["robot"]) continue;
      (steps * 10 >= want ? step_s[k] : short_step_s[k]).push_back(threads / sps);
      fixed[k].push_back(threads * std::max(0.0, x["wall_s"].get<double>() - steps / sps));
    }
  }
  const int k = fixed[0].empty() ? 1 : 0;
  if (fixed[k].empty()) return -1;
  return median_of(step_s[k].empty() ? short_step_s[k] : step_s[k]) * want + median_of(fixed[k]);
}

// this sweep's results, then those of the other sweeps whose results lie beside them (for the
// estimate of algorithms this sweep has not finished yet)
std::vector<json> results_for_estimate(const Spec& spec) {
  std::vector<json> all = rcfd_sweep::read_results(spec.results);
  const fs::path dir = fs::path(spec.results).parent_path();
  std::error_code ec;
  if (!dir.empty() && fs::is_directory(dir))
    for (const auto& e : fs::directory_iterator(dir))
      if (e.path().extension() == ".jsonl" && !fs::equivalent(e.path(), spec.results, ec)) {
        auto more = rcfd_sweep::read_results(e.path().string());
        all.insert(all.end(), more.begin(), more.end());
      }
  return all;
}

struct Counts {
  std::map<State, int> n;
  double core_s = 0;
  int unknown = 0;
};

Counts count(const Spec& spec, const std::vector<Run>& runs, std::vector<State>* states) {
  const std::set<std::string> done = done_ids(spec);
  const std::vector<json> results = results_for_estimate(spec);
  Counts c;
  for (const Run& r : runs) {
    const State s = state_of(r, done);
    if (states) states->push_back(s);
    c.n[s]++;
    if (s == State::kDone) continue;
    const double cs = core_seconds(r, results);
    if (cs < 0)
      ++c.unknown;
    else
      c.core_s += cs;
  }
  return c;
}

struct PlanArgs {
  std::string spec;
  bool json = false, list = false;
  int workers = 0;
  std::vector<std::string> only;  // axis=v1,v2 filters: count that part of the grid
};

void write_manifest(const Spec& spec, const std::vector<Run>& runs) {
  std::string text;
  for (const Run& r : runs)
    text +=
        json{{"id", r.id}, {"inputs", r.inputs}, {"log", r.log}, {"config", r.config}, {"run_dir", r.run_dir}}.dump() +
        "\n";
  rcfd_sweep::write_atomic(spec.work + "/manifest.jsonl", text);
}

std::string estimate(const Counts& c, int workers) {
  std::ostringstream o;
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.2f", c.core_s / 3600.0);
  o << buf << " core-hours left";
  if (c.unknown > 0) o << " (+ " << c.unknown << " runs of algorithms with no measured steps/s yet)";
  if (workers > 0 && c.core_s > 0) o << "; about " << fmt_duration(c.core_s / workers) << " on " << workers << " cores";
  return o.str();
}

int run_plan(const PlanArgs& a, bool status) {
  const Spec spec = rcfd_sweep::load_spec(a.spec);
  const std::vector<Run> all = rcfd_sweep::plan(spec);
  if (!status) write_manifest(spec, all);  // the whole grid's, whatever --only selects
  const std::vector<Run> runs = rcfd_sweep::select_runs(all, a.only);
  const std::string selected = a.only.empty() ? "" : " selected by --only";
  std::vector<State> states;
  const Counts c = count(spec, runs, &states);
  const int workers = a.workers > 0 ? a.workers : static_cast<int>(std::thread::hardware_concurrency());
  if (a.list || status)
    for (size_t i = 0; i < runs.size(); ++i)
      if (a.list || states[i] != State::kDone) std::printf("%-8s %s\n", state_name(states[i]), runs[i].id.c_str());
  const int total = static_cast<int>(runs.size()), done = c.n.count(State::kDone) ? c.n.at(State::kDone) : 0;
  auto n_of = [&](State s) { return c.n.count(s) ? c.n.at(s) : 0; };
  if (status) {
    const int width = 40, fill = total > 0 ? done * width / total : 0;
    std::printf("[%s%s] %d/%d%s done, %d running, %d failed, %d partial, %d pending; %s\n",
                std::string(fill, '#').c_str(), std::string(width - fill, '.').c_str(), done, total, selected.c_str(),
                n_of(State::kRunning), n_of(State::kFailed), n_of(State::kPartial), n_of(State::kPending),
                estimate(c, workers).c_str());
    for (size_t i = 0; i < runs.size(); ++i)
      if (states[i] == State::kFailed)
        std::printf("  failed: %s (see %s/failed.json)\n", runs[i].id.c_str(), runs[i].run_dir.c_str());
  } else {
    std::printf("%s: %d runs%s, %d done, %d to run; %s\nmanifest: %s/manifest.jsonl; results: %s\n", spec.path.c_str(),
                total, selected.c_str(), done, total - done, estimate(c, workers).c_str(), spec.work.c_str(),
                spec.results.c_str());
  }
  const size_t stale = rcfd_sweep::results_with_other_defaults(runs, rcfd_sweep::read_results(spec.results));
  if (stale > 0)
    std::fprintf(stderr,
                 "[sweep] warning: %zu finished runs were made with other defaults than their configs read now "
                 "(the defaults file's env, train and algorithm sections, or the whole file for results that "
                 "record only its hash; the defaults are not part of a run's id): if a changed default matters "
                 "to them, raise code_version in %s to run them again\n",
                 stale, spec.path.c_str());
  if (a.json)
    std::cout << json{{"sweep", spec.name},
                      {"other_defaults", stale},
                      {"runs", total},
                      {"done", done},
                      {"running", n_of(State::kRunning)},
                      {"failed", n_of(State::kFailed)},
                      {"partial", n_of(State::kPartial)},
                      {"pending", n_of(State::kPending)},
                      {"core_hours_left", c.core_s / 3600.0},
                      {"unmeasured", c.unknown}}
                     .dump()
              << std::endl;
  return 0;
}

// ---- backends ------------------------------------------------------------------------------

struct LocalArgs {
  std::string spec;
  int jobs = 0, threads = 1;
  std::vector<std::string> only;  // axis=v1,v2 filters: run that part of the grid
};

constexpr const char* kJoblogHeader = "Seq\tHost\tStarttime\tJobRuntime\tSend\tReceive\tExitval\tSignal\tCommand";

// a joblog record as GNU parallel writes it: Seq (digits), Host, four numbers, Exitval and Signal
// (integers), then the command
bool whole_joblog_record(const std::string& line, long& seq, bool& succeeded) {
  std::vector<std::string> f;
  std::stringstream ss(line);
  for (std::string x; f.size() < 8 && std::getline(ss, x, '\t');) f.push_back(x);
  std::string command;
  std::getline(ss, command);
  if (f.size() != 8 || command.empty() || f[1].empty()) return false;
  const auto digits = [](const std::string& x, bool sign_dot) {
    if (x.empty()) return false;
    for (char c : x)
      if (!std::isdigit(static_cast<unsigned char>(c)) && !(sign_dot && (c == '-' || c == '.' || c == ' ')))
        return false;
    return true;
  };
  if (!digits(f[0], false)) return false;
  for (int k = 2; k < 8; ++k)
    if (!digits(f[static_cast<size_t>(k)], true) ||
        f[static_cast<size_t>(k)].find_first_of("0123456789") == std::string::npos)
      return false;
  seq = std::strtol(f[0].c_str(), nullptr, 10);
  succeeded = std::strtol(f[6].c_str(), nullptr, 10) == 0 && std::strtol(f[7].c_str(), nullptr, 10) == 0;
  return seq >= 1;
}

// The results file, not the joblog, says what is done: a job the joblog records as finished
// (exit 0) whose run has no result (its line was removed, or the file restored from git) is
// dropped from the joblog, so that --resume-failed runs it again. So is a line that is not a
// whole record (a machine stopped mid-write cuts one; GNU parallel refuses such a joblog outright):
// the run it named is retried, and `sweep exec` runs it only if it has no result. A joblog that
// does not end its last line is ended. A missing or empty joblog gets its header: GNU parallel
// appends to a joblog that has one and overwrites one that has none, so without it a second sweep
// on the same grid would write over the first one's records. Under a lock: sweeps started at once
// take turns. (A rewrite while another sweep runs leaves that sweep appending to the old file:
// its records after the rewrite are lost, and their runs retried, which skips each one that has a
// result or is held by a worker.)
// Returns the ids the results file holds (read under the lock, after the joblog).
std::set<std::string> mend_joblog(const std::string& joblog, const std::vector<Run>& runs, const Spec& spec) {
  rcfd_sweep::FileLock lock;
  lock.lock(joblog + ".lock");
  std::string text;
  if (fs::exists(joblog)) {
    std::ifstream in(joblog, std::ios::binary);
    if (!in) throw UserError(joblog + ": cannot read this joblog (GNU parallel's record of the grid's jobs)");
    text.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    if (in.bad()) throw UserError(joblog + ": reading this joblog failed");
  }
  // read after the joblog: a job that finished in between has its result written before it exits,
  // so it is not taken for a finished job without one
  const std::set<std::string> done = done_ids(spec);
  if (text.empty()) {
    rcfd_sweep::write_atomic(joblog, std::string(kJoblogHeader) + "\n");
    return done;
  }
  std::stringstream in(text);
  std::string line, kept;
  std::getline(in, line);
  kept = line + "\n";  // the header, as it is (GNU parallel reads it unchecked)
  size_t unrecorded = 0, malformed = 0;
  while (std::getline(in, line)) {
    long seq = 0;
    bool succeeded = false;
    if (!whole_joblog_record(line, seq, succeeded)) {
      ++malformed;
      continue;
    }
    if (static_cast<size_t>(seq) <= runs.size() && succeeded && !done.count(runs[static_cast<size_t>(seq) - 1].id)) {
      ++unrecorded;
      continue;
    }
    kept += line + "\n";
  }
  if (unrecorded + malformed == 0 && text.back() == '\n') return done;
  rcfd_sweep::write_atomic(joblog, kept);
  if (unrecorded > 0)
    std::printf("[sweep] %s: %zu finished job(s) have no result in the results file; they run again\n", joblog.c_str(),
                unrecorded);
  if (malformed > 0)
    std::printf(
        "[sweep] %s: %zu line(s) were not whole records (cut writes) and were dropped; their runs are "
        "retried, and run only if they have no result\n",
        joblog.c_str(), malformed);
  return done;
}

int run_local(const LocalArgs& a) {
  const Spec spec = rcfd_sweep::load_spec(a.spec);
  const std::vector<Run> all = rcfd_sweep::plan(spec);
  write_manifest(spec, all);
  const std::vector<Run> runs = rcfd_sweep::select_runs(all, a.only);
  if (!fs::exists("/usr/bin/parallel")) throw UserError("GNU parallel is not installed (apt-get install parallel)");
  if (a.threads < 1) throw UserError("--threads must be at least 1");
  const int cores = static_cast<int>(std::thread::hardware_concurrency());
  const int jobs = a.jobs > 0 ? a.jobs : std::max(1, cores / a.threads);
  // the whole grid in a stable order: the joblog's sequence numbers stay valid across calls, so
  // --resume-failed skips what finished and retries what failed or never finished
  std::string ids;
  for (const Run& r : runs) ids += r.id + "\n";
  const std::string tag = rcfd_sweep::hash_hex(ids).substr(0, 12);
  const std::string ids_file = spec.work + "/ids-" + tag + ".txt", joblog = spec.work + "/joblog-" + tag + ".txt";
  rcfd_sweep::write_atomic(ids_file, ids);
  const std::set<std::string> done = mend_joblog(joblog, runs, spec);
  size_t done_here = 0;
  for (const Run& r : runs) done_here += done.count(r.id);
  std::printf("[sweep] %s: %zu runs%s, %zu done; %d workers x %d threads (GNU parallel, joblog %s)\n",
              spec.path.c_str(), runs.size(), a.only.empty() ? "" : " selected by --only", done_here, jobs, a.threads,
              joblog.c_str());
  std::fflush(stdout);
  ::setenv("OMP_NUM_THREADS", std::to_string(a.threads).c_str(), 1);
  ::setenv("OMP_WAIT_POLICY", "passive", 1);
  ::setenv("RCFD_SWEEP_PID", std::to_string(::getpid()).c_str(), 1);  // the workers watch this process
  ::setenv("PARALLEL_SHELL", "/bin/bash", 1);  // bash execs a job's one command: the worker is parallel's child
  const std::vector<std::string> argv = {"/usr/bin/parallel",
                                         "--will-cite",
                                         "--jobs",
                                         std::to_string(jobs),
                                         "--joblog",
                                         joblog,
                                         "--resume-failed",
                                         "--line-buffer",
                                         "--quote",
                                         self_exe(),
                                         "sweep",
                                         "exec",
                                         fs::absolute(a.spec).string(),
                                         "{}",
                                         "::::",
                                         ids_file};
  std::signal(SIGINT, forward_signal);
  std::signal(SIGTERM, forward_signal);
  const int rc = spawn(argv, "", "");  // GNU parallel on this terminal
  PlanArgs pa;
  pa.spec = a.spec;
  pa.workers = jobs * a.threads;
  pa.only = a.only;  // the status of the part that ran
  run_plan(pa, true);
  if (g_signalled) return 130;
  return rc == 0 ? 0 : 1;
}

struct SubmitArgs {
  std::string spec, partition, sbatch = "sbatch";
  int max_parallel = 0;
  bool dry_run = false;
  std::vector<std::string> only;  // axis=v1,v2 filters: submit that part of the grid
};

// a per-algorithm value of the spec's slurm section (cpus: {default: 1, cql: 2} or cpus: 2)
std::string slurm_value(const Spec& spec, const char* key, const std::string& algo, const std::string& def) {
  if (!spec.slurm.contains(key)) return def;
  const json& v = spec.slurm[key];
  if (v.is_object()) {
    if (v.contains(algo)) return v[algo].is_string() ? v[algo].get<std::string>() : num(v[algo]);
    if (v.contains("default")) return v["default"].is_string() ? v["default"].get<std::string>() : num(v["default"]);
    return def;
  }
  return v.is_string() ? v.get<std::string>() : num(v);
}

int run_submit(const SubmitArgs& a) {
  const Spec spec = rcfd_sweep::load_spec(a.spec);
  const std::vector<Run> all = rcfd_sweep::plan(spec);
  write_manifest(spec, all);
  const std::vector<Run> runs = rcfd_sweep::select_runs(all, a.only);
  const std::set<std::string> done = done_ids(spec);
  std::map<std::string, std::vector<std::string>> by_algo;
  for (const Run& r : runs) {
    const State s = state_of(r, done);
    if (s != State::kDone && s != State::kRunning) by_algo[r.inputs["algo"]].push_back(r.id);
  }
  if (by_algo.empty()) {
    std::printf("[sweep] %s: nothing to submit (%zu runs, all done or running)\n", spec.path.c_str(), runs.size());
    return 0;
  }
  const std::string dir = fs::absolute(spec.work + "/slurm").string();
  fs::create_directories(dir + "/logs");
  const std::string partition = a.partition.empty() ? slurm_value(spec, "partition", "", "") : a.partition;
  int submitted = 0;
  for (const auto& [algo, ids] : by_algo) {
    std::string list;
    for (const auto& id : ids) list += id + "\n";
    const std::string tag = algo + "-" + rcfd_sweep::hash_hex(list).substr(0, 12);
    const std::string ids_file = dir + "/" + tag + ".ids", script = dir + "/" + tag + ".sbatch";
    rcfd_sweep::write_atomic(ids_file, list);
    const std::string cpus = slurm_value(spec, "cpus", algo, "1");
    std::ostringstream s;
    s << "#!/bin/bash\n"
      << "#SBATCH --job-name=rcfd-" << spec.name << "-" << algo << "\n"
      << "#SBATCH --array=0-" << ids.size() - 1 << (a.max_parallel > 0 ? "%" + std::to_string(a.max_parallel) : "")
      << "\n"
      << "#SBATCH --cpus-per-task=" << cpus << "\n"
      << "#SBATCH --time=" << slurm_value(spec, "time", algo, "24:00:00") << "\n"
      << "#SBATCH --output=" << dir << "/logs/%A_%a.out\n"
      << "#SBATCH --chdir=" << fs::current_path().string() << "\n";
    const std::string mem = slurm_value(spec, "mem", algo, "");
    if (!mem.empty()) s << "#SBATCH --mem=" << mem << "\n";
    if (!partition.empty()) s << "#SBATCH --partition=" << partition << "\n";
    s << "# one task per run of " << spec.path << " (" << algo << "); written by rcfd sweep submit\n"
      << "set -euo pipefail\n"
      << "id=$(sed -n \"$((SLURM_ARRAY_TASK_ID + 1))p\" '" << ids_file << "')\n"
      << "export OMP_NUM_THREADS=${SLURM_CPUS_PER_TASK:-" << cpus << "} OMP_WAIT_POLICY=passive\n"
      << "exec '" << self_exe() << "' sweep exec '" << fs::absolute(a.spec).string() << "' \"$id\"\n";
    rcfd_sweep::write_atomic(script, s.str());
    if (a.dry_run) {
      std::printf("[sweep] would submit %zu %s runs: %s\n", ids.size(), algo.c_str(), script.c_str());
      continue;
    }
    const auto [out, rc] = run_capture("'" + a.sbatch + "' --parsable '" + script + "' 2>&1");
    if (rc != 0) throw UserError("sbatch " + script + " failed (exit " + std::to_string(rc) + "): " + out);
    const std::string job = last_line(out);
    rcfd_sweep::append_line(dir + "/jobs.jsonl", json{{"job", job},
                                                      {"algo", algo},
                                                      {"runs", ids.size()},
                                                      {"ids", ids_file},
                                                      {"script", script},
                                                      {"submitted", now_iso()}}
                                                     .dump());
    std::printf("[sweep] submitted %zu %s runs as Slurm array job %s (%s cpus each; logs %s/logs)\n", ids.size(),
                algo.c_str(), job.c_str(), cpus.c_str(), dir.c_str());
    submitted += static_cast<int>(ids.size());
  }
  if (!a.dry_run)
    std::printf("[sweep] %d runs submitted; follow with rcfd sweep status %s\n", submitted, a.spec.c_str());
  return 0;
}

// ---- report --------------------------------------------------------------------------------

struct ReportArgs {
  std::vector<std::string> specs;
  std::string spec, out;
  bool no_plots = false;
};

int run_report_one(const ReportArgs& a) {
  const Spec spec = rcfd_sweep::load_spec(a.spec);
  const std::vector<Run> runs = rcfd_sweep::plan(spec);
  std::set<std::string> planned;
  for (const Run& r : runs) planned.insert(r.id);
  int bad = 0;
  std::string first;
  std::vector<json> results;
  std::set<std::string> cpus, commits, seen;
  for (const json& r : rcfd_sweep::read_results(spec.results, &bad, &first)) {
    const std::string id = r.value("id", "");
    if (!planned.count(id) || !seen.insert(id).second) continue;  // another spec's, or a repeat
    results.push_back(r);
    cpus.insert(r.value("cpu", "?"));
    if (!r.value("commit", "").empty()) commits.insert(r.value("commit", ""));
  }
  if (bad > 0)
    std::fprintf(stderr, "[sweep] %s: %d line(s) are not JSON (first: %s)\n", spec.results.c_str(), bad, first.c_str());
  const json& rep = spec.report;
  const std::string out = !a.out.empty() ? a.out : rep.value("out", std::string("docs/results/sweeps"));
  const std::string md = (fs::path(out) / rep.value("markdown", spec.name + ".md")).string();
  std::ostringstream o;
  o << "# " << rep.value("title", spec.name) << "\n\n";
  if (rep.contains("description")) o << rep["description"].get<std::string>() << "\n\n";
  o << "Generated by `rcfd sweep report " << a.spec << "` from `" << spec.results << "`: " << results.size() << " of "
    << runs.size() << " planned runs finished";
  auto join = [](const std::set<std::string>& s) {
    std::string j;
    for (const auto& x : s) j += (j.empty() ? "" : ", ") + x;
    return j.empty() ? std::string("-") : j;
  };
  o << "; CPU: " << join(cpus) << "; commits: " << join(commits) << ". Run the missing ones with `rcfd sweep run "
    << a.spec << "`.\n\n";
  for (const auto& t : rep.value("tables", json::array())) {
    o << rcfd_sweep::markdown_table(results, t, spec.path + ": report.tables") << "\n";
    if (t.contains("note")) o << t["note"].get<std::string>() << "\n\n";
  }
  size_t k = 0;
  for (const auto& c : rep.value("comparisons", json::array())) {
    o << rcfd_sweep::markdown_comparison(results, c, spec.path + ": report.comparisons[" + std::to_string(k++) + "]")
      << "\n";
    if (c.contains("note")) o << c["note"].get<std::string>() << "\n\n";
  }
  bool plotted = true;
  for (const auto& p : rep.value("plots", json::array())) {
    if (!p.contains("file")) throw UserError(spec.path + ": report.plots: every plot needs a `file`");
    const std::string png = (fs::path(out) / p["file"].get<std::string>()).string();
    const json curves = rcfd_sweep::curve_data(results, p);
    if (curves.value("panels", json::array()).empty()) {
      // nothing to draw: say so, and drop an image of earlier results that no longer count
      o << "*" << p.value("title", p["file"].get<std::string>()) << ": no results to plot yet.*\n\n";
      std::error_code ec;
      if (!a.no_plots && fs::remove(png, ec)) std::printf("removed %s (no results to plot)\n", png.c_str());
      continue;
    }
    o << "![" << p.value("title", p["file"].get<std::string>()) << "](" << p["file"].get<std::string>() << ")\n\n";
    if (a.no_plots) continue;
    const std::string data = spec.work + "/plots/" + fs::path(png).stem().string() + ".json";
    rcfd_sweep::write_atomic(data, curves.dump() + "\n");
    fs::create_directories(fs::path(png).parent_path());
    const auto [msg, rc] =
        run_capture("/usr/bin/python3 '" + package_script("plot_sweep.py") + "' '" + data + "' '" + png + "' 2>&1");
    if (rc != 0) {
      std::fprintf(stderr, "[sweep] plot %s failed: %s", png.c_str(), msg.c_str());
      plotted = false;
    } else {
      std::printf("wrote %s\n", png.c_str());
    }
  }
  rcfd_sweep::write_atomic(md, o.str());
  std::printf("wrote %s (%zu of %zu runs)\n", md.c_str(), results.size(), runs.size());
  return plotted ? 0 : 1;
}

// every spec named, each into its own Markdown (and PNGs)
int run_report(const ReportArgs& a) {
  int rc = 0;
  for (const auto& s : a.specs) {
    ReportArgs one = a;
    one.spec = s;
    rc = std::max(rc, run_report_one(one));
  }
  return rc;
}

}  // namespace

void add_sweep(CLI::App& app, Commands& commands) {
  auto* sweep =
      app.add_subcommand("sweep", "experiment grids: plan, run (GNU parallel), submit (Slurm), status, report");
  sweep->require_subcommand(1);
  {
    auto a = std::make_shared<PlanArgs>();
    auto* cmd = sweep->add_subcommand(
        "plan", "expand a sweep spec: runs, which are done, core-hours left; writes the manifest");
    cmd->add_option("spec", a->spec, "sweep spec (YAML), e.g. sweeps/ablation.yaml")->required();
    cmd->add_flag("--list", a->list, "list every run with its state");
    cmd->add_option("--workers", a->workers, "cores the estimate assumes (default: this machine's)");
    cmd->add_option("--only", a->only,
                    "count only the runs whose axis has one of these values (as sweep run); the manifest keeps "
                    "every run");
    add_json_flag(cmd, a->json);
    commands.push_back({cmd, [a](const std::string&) { return run_plan(*a, false); }});
  }
  {
    auto a = std::make_shared<PlanArgs>();
    auto* cmd =
        sweep->add_subcommand("status", "done / running / failed / partial / pending, a progress bar and the ETA");
    cmd->add_option("spec", a->spec, "sweep spec (YAML)")->required();
    cmd->add_flag("--list", a->list, "list every run, done ones too");
    cmd->add_option("--workers", a->workers, "cores the ETA assumes (default: this machine's)");
    cmd->add_option("--only", a->only, "show only the runs whose axis has one of these values (as sweep run)");
    add_json_flag(cmd, a->json);
    commands.push_back({cmd, [a](const std::string&) { return run_plan(*a, true); }});
  }
  {
    auto a = std::make_shared<ExecArgs>();
    auto* cmd = sweep->add_subcommand(
        "exec", "one run of the grid by id: corrupt its log if needed, train (resuming), analyse, record");
    cmd->add_option("spec", a->spec, "sweep spec (YAML)")->required();
    cmd->add_option("id", a->id, "run id (rcfd sweep plan --list)")->required();
    commands.push_back({cmd, [a](const std::string&) { return run_exec(*a); }});
  }
  {
    auto a = std::make_shared<LocalArgs>();
    auto* cmd = sweep->add_subcommand(
        "run", "run the grid here through GNU parallel; stop it any time, run it again to finish");
    cmd->add_option("spec", a->spec, "sweep spec (YAML)")->required();
    cmd->add_option("-j,--jobs", a->jobs, "runs at once (default: cores / threads)");
    cmd->add_option("--threads", a->threads, "threads per run (OMP_NUM_THREADS)")->capture_default_str();
    cmd->add_option("--only", a->only,
                    "run only the runs whose axis has one of these values, e.g. --only algo=iql,riql --only seed=0 "
                    "(repeatable; every filter must match)")
        ->allow_extra_args(false);
    commands.push_back({cmd, [a](const std::string&) { return run_local(*a); }});
  }
  {
    auto a = std::make_shared<SubmitArgs>();
    auto* cmd = sweep->add_subcommand("submit", "submit the pending runs as Slurm job arrays (one per algorithm)");
    cmd->add_option("spec", a->spec, "sweep spec (YAML)")->required();
    cmd->add_option("--partition", a->partition, "Slurm partition (default: the spec's slurm.partition)");
    cmd->add_option("--max-parallel", a->max_parallel, "at most this many tasks of an array at once (%N)");
    cmd->add_option("--sbatch", a->sbatch, "the sbatch program")->capture_default_str();
    cmd->add_flag("--dry-run", a->dry_run, "write the batch scripts, submit nothing");
    cmd->add_option("--only", a->only, "submit only the runs whose axis has one of these values (as sweep run)")
        ->allow_extra_args(false);
    commands.push_back({cmd, [a](const std::string&) { return run_submit(*a); }});
  }
  {
    auto a = std::make_shared<ReportArgs>();
    auto* cmd = sweep->add_subcommand("report", "the specs' Markdown tables and PNG plots from their results files");
    cmd->add_option("spec", a->specs, "sweep specs (YAML), e.g. sweeps/*.yaml")->required();
    cmd->add_option("--out", a->out, "folder of the Markdown and PNGs (default: the spec's report.out)");
    cmd->add_flag("--no-plots", a->no_plots, "tables only");
    commands.push_back({cmd, [a](const std::string&) { return run_report(*a); }});
  }
}

}  // namespace rcfd_cli
