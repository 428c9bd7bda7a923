// rcfd: the command-line tool. One binary, one subcommand per job (`rcfd <command> --help`).
// Every command validates its inputs before work starts, exits non-zero with a message naming
// the file/field and what was expected, and with --json prints a one-line JSON summary last.
#include <rcfd_core/analysis/bench.h>
#include <rcfd_core/autodiff/seed.h>
#include <rcfd_core/data/bundle.h>
#include <rcfd_core/pipeline/collect.h>
#include <rcfd_core/data/corrupt.h>
#include <rcfd_core/algorithms/edac.h>
#include <rcfd_core/env/eval.h>
#include <rcfd_core/autodiff/gemm.h>
#include <rcfd_core/pipeline/train.h>
#include <rcfd_core/rcfd/runtime.h>
#include <rcfd_core/rcfd/gcan.h>
#include <rcfd_core/analysis/analysis.h>
#include <rcfd_ros/bag_io.h>

#include <algorithm>
#include <chrono>
#include <atomic>
#include <cmath>
#include <csignal>
#include <cstring>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <string>

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// SIGINT/SIGTERM: long jobs finish cleanly (collect writes what it has, train checkpoints)
std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }

struct UserError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// runs a command, returns its stdout (stderr passes through) and exit status
std::pair<std::string, int> run_capture(const std::string& cmd) {
  std::string out;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return {"", -1};
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  const int status = ::pclose(p);
  return {out, WIFEXITED(status) ? WEXITSTATUS(status) : -1};
}

std::string last_line(const std::string& s) {
  auto end = s.find_last_not_of("\n");
  if (end == std::string::npos) return "";
  auto begin = s.rfind('\n', end);
  return s.substr(begin == std::string::npos ? 0 : begin + 1, end - (begin == std::string::npos ? 0 : begin + 1) + 1);
}

std::string fmt_duration(double s) {
  char buf[32];
  if (s >= 3600) std::snprintf(buf, sizeof buf, "%dh%02dm", int(s / 3600), int(std::fmod(s, 3600) / 60));
  else std::snprintf(buf, sizeof buf, "%dm%02ds", int(s / 60), int(std::fmod(s, 60)));
  return buf;
}

std::string command_line(int argc, char** argv) {
  std::string s = "rcfd";
  for (int i = 1; i < argc; ++i) s += std::string(" ") + argv[i];
  return s;
}

// ---- rcfd bench engine ----
struct BenchEngineArgs {
  int steps = 200;
  bool torch = true;
  std::string torch_script = std::string(RCFD_WORKSPACE_DIR) + "/bench/torch_iql_step.py";
  std::string python = "/usr/bin/python3";
  bool bf16 = true;
  bool json = false;
};

int bench_engine(const BenchEngineArgs& a) {
  if (a.steps <= 0) throw UserError("--steps must be positive, got " + std::to_string(a.steps));
  if (a.torch && !fs::exists(a.torch_script))
    throw UserError("--torch-script " + a.torch_script + ": no such file (or pass --no-torch)");
  rcfd::EngineBenchOptions opt;
  opt.steps = a.steps;
  opt.bf16 = a.bf16;
  std::cerr << "[bench engine] IQL update step, Hopper sizes (obs 11, act 3, hidden 256x256, batch 256), "
            << opt.steps << " steps per thread setting, fp32"
            << (a.bf16 && rcfd::amx_bf16_available() ? " and bf16 (AMX)" : "") << " products...\n";
  if (a.bf16 && !rcfd::amx_bf16_available())
    std::printf("bf16 products: not timed (this CPU or kernel offers no AMX-BF16)\n");
  const rcfd::EngineBenchResult r = rcfd::bench_engine(opt);
  json j;
  for (const auto& [th, ms] : r.iql_step_ms_by_threads) {
    std::printf("rcfd  IQL step, fp32 products, %d thread(s): %.3f ms\n", th, ms);
    j["iql_step_ms_by_threads"][std::to_string(th)] = ms;
  }
  for (const auto& [th, ms] : r.iql_step_ms_bf16_by_threads) {
    std::printf("rcfd  IQL step, bf16 products, %d thread(s): %.3f ms\n", th, ms);
    j["iql_step_ms_bf16_by_threads"][std::to_string(th)] = ms;
  }
  const char* prec = rcfd::matmul_precision_name(r.best_precision);
  std::printf("rcfd  IQL step best (%s, %d threads): %.3f ms, %.3f GFLOP per step, %.1f GFLOP/s achieved\n", prec,
              r.best_threads, r.iql_step_ms, r.iql_step_gflop, r.iql_step_gflops);
  std::printf("rcfd  policy inference 11-256-256-3, single sample: %.3f us\n", r.policy_infer_us);
  j["iql_step_ms"] = r.iql_step_ms;
  j["iql_best_threads"] = r.best_threads;
  j["iql_best_precision"] = prec;
  j["iql_step_ms_fp32"] = r.iql_step_ms_fp32;
  j["iql_step_gflop"] = r.iql_step_gflop;
  j["iql_step_gflops"] = r.iql_step_gflops;
  j["policy_infer_us"] = r.policy_infer_us;
  j["torch_iql_step_ms"] = nullptr;
  j["torch_policy_infer_us"] = nullptr;
  if (a.torch) {
    std::cerr << "[bench engine] PyTorch reference (" << a.torch_script << ")...\n";
    const auto [out, rc] = run_capture(a.python + " " + a.torch_script + " --json");
    json tj;
    bool ok = rc == 0;
    if (ok) {
      try {
        tj = json::parse(last_line(out));
      } catch (const std::exception&) {
        ok = false;
      }
    }
    if (!ok) {
      std::printf("torch reference failed (exit %d): install it with `RCFD_BENCH_DEPS=1 bash scripts/deps.sh`\n", rc);
    } else {
      std::fputs(out.substr(0, out.size() - last_line(out).size() - 1).c_str(), stdout);
      std::fputs("\n", stdout);
      for (auto it = tj.begin(); it != tj.end(); ++it) j[it.key()] = it.value();
      // both sides at their best setting (threads, and precision where each offers bf16)
      const double ratio = tj["torch_iql_step_ms"].get<double>() / r.iql_step_ms;
      const double ratio32 = tj["torch_iql_step_ms"].get<double>() / r.iql_step_ms_fp32;
      const double iratio = tj["torch_policy_infer_us"].get<double>() / r.policy_infer_us;
      j["iql_speedup_vs_torch"] = ratio;
      j["iql_speedup_vs_torch_fp32_products"] = ratio32;
      j["infer_speedup_vs_torch"] = iratio;
      std::printf("speed-up over PyTorch's best setting: IQL step %.2fx (rcfd %s; %.2fx with fp32 products), policy "
                  "inference %.1fx\n",
                  ratio, prec, ratio32, iratio);
    }
  }
  if (a.json) std::cout << j.dump() << std::endl;
  return 0;
}

// ---- rcfd bench env ----
struct BenchEnvArgs {
  std::string env = "all";
  int steps = 20000;
  int sac_updates = 200;
  int bag_transitions = 50000;
  bool json = false;
};

int bench_env_cmd(const BenchEnvArgs& a) {
  if (a.steps <= 0 || a.sac_updates < 0 || a.bag_transitions <= 0) throw UserError("--steps and --bag-transitions must be positive");
  std::vector<std::string> envs = a.env == "all" ? rcfd::MujocoEnv::names() : std::vector<std::string>{a.env};
  json j;
  for (const auto& e : envs) {
    const rcfd::EnvBenchResult r = rcfd::bench_env(e, a.steps, a.sac_updates);
    std::printf("%-12s env %8.0f steps/s | bare mj_step loop %8.0f steps/s | wrapper overhead %5.1f %% | SAC %6.1f updates/s\n",
                r.env.c_str(), r.env_steps_per_s, r.bare_steps_per_s, 100 * r.wrapper_overhead, r.sac_updates_per_s);
    j["envs"][r.env] = {{"env_steps_per_s", r.env_steps_per_s}, {"bare_steps_per_s", r.bare_steps_per_s},
                        {"wrapper_overhead", r.wrapper_overhead}, {"sac_updates_per_s", r.sac_updates_per_s}};
  }
  // bag read throughput: a random-policy hopper log written with each compression, read back
  rcfd::MujocoEnv env("hopper");
  rcfd::Dataset d;
  d.info.env = env.name();
  d.info.observation_names = env.obs_names();
  d.info.action_names = env.act_names();
  auto policy = rcfd::random_policy(env.act_dim(), 0);
  rcfd::VecD obs = env.reset(0), next(env.obs_dim()), act;
  uint32_t ep = 0, st = 0;
  for (int i = 0; i < a.bag_transitions; ++i) {
    policy(obs, act);
    const auto s = env.step(act, next);
    d.push(obs.cast<float>(), act.cast<float>(), static_cast<float>(s.reward), next.cast<float>(), s.terminated, s.truncated, ep, st++);
    obs = next;
    if (s.terminated || s.truncated) {
      obs = env.reset(++ep);
      st = 0;
    }
  }
  d.shrink();
  const fs::path dir = fs::temp_directory_path() / ("rcfd_bench_bag_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  for (const std::string c : {"none", "lz4", "bz2"}) {
    const std::string p = (dir / (c + ".bag")).string();
    auto t0 = std::chrono::steady_clock::now();
    rcfd_ros::write_transition_bag(p, d, env.dt(), c);
    const double w = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    t0 = std::chrono::steady_clock::now();
    const rcfd::Dataset back = rcfd_ros::read_transition_bag(p);
    const double rd = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (back.size() != d.size()) throw std::runtime_error("bench: bag round trip lost transitions");
    const double mb = static_cast<double>(fs::file_size(p)) / 1e6;
    std::printf("bag %-4s %d transitions, %.1f MB: write %8.0f transitions/s, read %8.0f transitions/s (%.1f MB/s)\n",
                c.c_str(), a.bag_transitions, mb, a.bag_transitions / w, a.bag_transitions / rd, mb / rd);
    j["bag"][c] = {{"mb", mb}, {"write_per_s", a.bag_transitions / w}, {"read_per_s", a.bag_transitions / rd}};
  }
  fs::remove_all(dir);
  if (a.json) std::cout << j.dump() << std::endl;
  return 0;
}

// ---- rcfd bench runtime ----
struct BenchRuntimeArgs {
  std::string model, bag;
  int passes = 5, max_obs = 5000;
  bool json = false;
};

int bench_runtime_cmd(const BenchRuntimeArgs& a) {
  if (!fs::exists(a.model)) throw UserError("--model " + a.model + ": no such file");
  if (a.passes < 1) throw UserError("--passes must be positive");
  const rcfd::RcfdRuntime rt(a.model);
  const std::string bag = a.bag.empty() ? "bags/" + rt.meta().env + "-medium-replay.bag" : a.bag;
  if (!fs::exists(bag)) throw UserError("--bag " + bag + ": no such file");
  rcfd_ros::BagReport rep;
  const rcfd::Dataset d = rcfd_ros::read_transition_bag(bag, &rep);
  if (!rep.ok()) throw UserError(bag + ": the bag has errors (see rcfd inspect " + bag + ")");
  if (d.info.observation_names != rt.meta().obs_names)
    throw UserError(bag + ": observation channels differ from the model's (" + rt.meta().env + ")");
  const Eigen::Index n = std::min<Eigen::Index>(d.size(), a.max_obs);
  const auto prev = rcfd::previous_index(d);
  std::vector<uint8_t> starts(static_cast<size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) starts[static_cast<size_t>(i)] = prev[static_cast<size_t>(i)] < 0;
  std::fprintf(stderr, "[bench] RCFD runtime on %lld observations of %s, %d passes\n", static_cast<long long>(n), bag.c_str(), a.passes);
  const auto r = rcfd::bench_runtime(rt, d.obs.leftCols(n), d.act.leftCols(n), starts, a.passes);
  std::printf("runtime step (diagnose, repair, disentangle, act): p50 %.2f us, p99 %.2f us, mean %.2f us, max %.1f us over %zu calls\n",
              r.p50_us, r.p99_us, r.mean_us, r.max_us, r.calls);
  std::printf("baseline (encoder + policy only):                  p50 %.2f us, p99 %.2f us\n", r.policy_p50_us, r.policy_p99_us);
  std::printf("calls that flagged a channel: %.2f %%\n", 100.0 * r.flagged_fraction);
  if (a.json) {
    json j = {{"model", a.model}, {"bag", bag}, {"calls", r.calls}, {"runtime_p50_us", r.p50_us},
              {"runtime_p99_us", r.p99_us}, {"runtime_mean_us", r.mean_us}, {"runtime_max_us", r.max_us},
              {"policy_p50_us", r.policy_p50_us}, {"policy_p99_us", r.policy_p99_us},
              {"flagged_fraction", r.flagged_fraction}};
    std::cout << j.dump() << std::endl;
  }
  return 0;
}

// ---- rcfd analyze ----
struct AnalyzeArgs {
  std::string model, bag, tsne_out, plot;
  int samples = 100, bootstrap = 500, tsne_points = 500;
  uint64_t seed = 0;
  bool json = false;
};

int analyze_cmd(const AnalyzeArgs& a) {
  if (!fs::exists(a.model)) throw UserError("--model " + a.model + ": no such file");
  if (!fs::exists(a.bag)) throw UserError("--bag " + a.bag + ": no such file");
  if (a.samples < 10) throw UserError("--samples must be at least 10");
  const rcfd::RcfdRuntime rt(a.model);
  if (!rt.disentangled()) throw UserError(a.model + ": trained without disentanglement (disentangle: false): no c and n to analyse");
  rcfd_ros::BagReport rep;
  std::vector<rcfd::CorruptionEntry> records;
  const rcfd::Dataset d = rcfd_ros::read_transition_bag(a.bag, &rep, &records);
  if (!rep.ok()) throw UserError(a.bag + ": the bag has errors (see rcfd inspect " + a.bag + ")");
  if (d.info.observation_names != rt.meta().obs_names)
    throw UserError(a.bag + ": observation channels differ from the model's (" + rt.meta().env + ")");
  json j = {{"model", a.model}, {"bag", a.bag}, {"transitions", d.size()}, {"corruption_records", records.size()}};
  // features of randomly chosen states (normalised as the policy sees them)
  const int m = rt.latent(), od = d.obs_dim();
  auto features = [&](int count, uint64_t seed, rcfd::MatD& c, rcfd::MatD& n) {
    rcfd::Rng rng(seed);
    c.resize(m, count);
    n.resize(m, count);
    rcfd::VecF s(od), cf(m), nf(m);
    for (int k = 0; k < count; ++k) {
      const auto i = static_cast<Eigen::Index>(rng.index(static_cast<uint64_t>(d.size())));
      s = ((d.obs.col(i) - rt.meta().obs_mean).array() / rt.meta().obs_std.array()).matrix();
      rt.vae().features(s, cf, nf);
      c.col(k) = cf.cast<double>();
      n.col(k) = nf.cast<double>();
    }
  };
  rcfd::MatD c, n;
  features(a.samples, rcfd::derive_seed(a.seed, rcfd::SeedPurpose::kAnalyzeStates), c, n);
  const rcfd::MiResult mi = rcfd::kde_mutual_information(c, n, a.bootstrap, rcfd::derive_seed(a.seed, rcfd::SeedPurpose::kAnalyzeBootstrap));
  std::printf("mutual information I(c; n): %.3f nats, 95%% CI [%.3f, %.3f], bootstrap sd %.3f (%d state pairs, %d resamples; "
              "bandwidths joint %.3f, c %.3f, n %.3f)\n",
              mi.mi, mi.ci_low, mi.ci_high, mi.boot_sd, mi.samples, mi.bootstrap, mi.h_joint, mi.h_c, mi.h_n);
  j["mutual_information"] = {{"nats", mi.mi}, {"ci95", {mi.ci_low, mi.ci_high}}, {"bootstrap_sd", mi.boot_sd},
                             {"samples", mi.samples}, {"bootstrap", mi.bootstrap},
                             {"bandwidth", {{"joint", mi.h_joint}, {"c", mi.h_c}, {"n", mi.h_n}}}};
  if (rt.has_gcan()) {
    const rcfd::ActionCheck& ac = rt.gcan().action_check;
    if (!ac.empty()) {
      std::printf("inverse-dynamics action check (held-out synthetic corruption): recall %.3f, false alarms %.3f; GCAN %.3f, "
                  "%.3f: %s\n",
                  ac.check_recall, ac.check_false_alarm, ac.gcan_recall, ac.gcan_false_alarm,
                  ac.used ? "the check judges the actions in training's repair" : "the GCAN judges the actions");
      j["action_check"] = {{"used", ac.used}, {"check_recall", ac.check_recall}, {"check_false_alarm", ac.check_false_alarm},
                           {"gcan_recall", ac.gcan_recall}, {"gcan_false_alarm", ac.gcan_false_alarm}};
    }
    // GCAN alone (the runtime's regime); with the duplicate-state check; and with both checks, as
    // training repairs (where the action check was chosen)
    for (int pass = 0; pass < (ac.used ? 3 : 2); ++pass) {
      const bool dup = pass > 0, check = pass == 2;
      rcfd::RepairReport rr;
      rcfd::repair_dataset(rt.gcan(), d, &rr, records.empty() ? nullptr : &records, dup, check);
      const char* key = check ? "detection_with_duplicates_and_action_check" : dup ? "detection_with_duplicates" : "detection_gcan_only";
      j[key] = json::parse(rr.json());
      std::printf("%s:\n", check ? "diagnosis with the duplicate-state and action checks (training's repair)"
                            : dup ? "diagnosis with the duplicate-state check"
                                  : "diagnosis by the GCAN alone");
      for (const auto& e : rr.elements) {
        if (e.has_truth && e.truth > 0)
          std::printf("  %-17s flagged %6zu of %zu, corrupted %6zu: precision %.3f recall %.3f F1 %.3f, repair RMSE %.3f -> %.3f\n",
                      e.element.c_str(), e.flagged, e.checked, e.truth, e.precision, e.recall, e.f1, e.rmse_before, e.rmse_after);
        else
          std::printf("  %-17s flagged %6zu of %zu%s\n", e.element.c_str(), e.flagged, e.checked,
                      e.has_truth ? " (none corrupted)" : "");
      }
    }
  }
  if (!a.tsne_out.empty()) {
    rcfd::MatD tc, tn;
    features(a.tsne_points, rcfd::derive_seed(a.seed, rcfd::SeedPurpose::kAnalyzeTsne), tc, tn);
    std::string csv = "kind,index";
    for (int k = 0; k < m; ++k) csv += ",f" + std::to_string(k);
    csv += "\n";
    char buf[32];
    for (int which = 0; which < 2; ++which)
      for (Eigen::Index i = 0; i < tc.cols(); ++i) {
        csv += std::string(which == 0 ? "causal" : "non_causal") + "," + std::to_string(i);
        for (int k = 0; k < m; ++k) {
          std::snprintf(buf, sizeof buf, ",%.6g", which == 0 ? tc(k, i) : tn(k, i));
          csv += buf;
        }
        csv += "\n";
      }
    rcfd::write_file_atomic(a.tsne_out, csv);
    std::printf("wrote %s (%lld causal and %lld non-causal feature vectors)\n", a.tsne_out.c_str(),
                static_cast<long long>(tc.cols()), static_cast<long long>(tc.cols()));
    j["tsne_export"] = a.tsne_out;
    if (!a.plot.empty()) {
      const std::string cmd = "/usr/bin/python3 scripts/plot_tsne.py '" + a.tsne_out + "' '" + a.plot + "'";
      const int rc = std::system(cmd.c_str());
      if (rc != 0) throw UserError("t-SNE plot failed (" + cmd + "); needs python3-sklearn and python3-matplotlib");
      j["tsne_plot"] = a.plot;
    }
  }
  if (a.json) std::cout << j.dump() << std::endl;
  return 0;
}

// ---- rcfd train ----
struct TrainArgs {
  std::string algo, config, out, run_dir;
  std::string matmul = "fp32";
  std::vector<std::string> bags;
  int64_t steps = 100000, eval_every = -1;
  int eval_episodes = -1;
  uint64_t seed = 0;
  bool resume = false, json = false;
};

int train_cmd(const TrainArgs& a, const std::string& cmdline) {
  if (a.bags.empty()) throw UserError("--bag is required (one or more transition bags)");
  if (!fs::exists(a.config)) throw UserError("--config " + a.config + ": no such file");
  if (a.steps <= 0) throw UserError("--steps must be positive");
  for (const auto& b : a.bags)
    if (!fs::exists(b)) throw UserError("--bag " + b + ": no such file");
  const fs::path out_dir = fs::absolute(a.out).parent_path();
  if (!fs::is_directory(out_dir)) throw UserError("--out " + a.out + ": directory " + out_dir.string() + " does not exist");
  rcfd::MatmulPrecision matmul;
  try {
    matmul = rcfd::parse_matmul_precision(a.matmul);
  } catch (const std::invalid_argument& e) {
    throw UserError(std::string("--matmul: ") + e.what());
  }
  if (matmul == rcfd::MatmulPrecision::kBf16 && !rcfd::amx_bf16_available())
    throw UserError("--matmul bf16: this CPU or kernel offers no AMX-BF16 tile unit (use --matmul fp32)");
  rcfd::set_matmul_precision(matmul);
  rcfd::TrainOptions opt = rcfd::load_train_options(a.config, a.algo);
  opt.steps = a.steps;
  opt.seed = a.seed;
  opt.resume = a.resume;
  if (a.eval_every >= 0) opt.eval_every = a.eval_every;
  if (a.eval_episodes > 0) opt.eval_episodes = a.eval_episodes;
  opt.run_dir = a.run_dir.empty() ? (fs::path("runs") / fs::path(a.out).stem()).string() : a.run_dir;
  opt.stop = &g_stop;
  // all bags are read and validated before training starts
  rcfd::Dataset data;
  std::vector<rcfd::CorruptionEntry> truth;
  for (const auto& path : a.bags) {
    rcfd_ros::BagReport rep;
    std::vector<rcfd::CorruptionEntry> recs;
    rcfd::Dataset d = rcfd_ros::read_transition_bag(path, &rep, &recs);
    if (!rep.ok()) throw UserError(path + ": the bag has errors (see rcfd inspect " + path + ")");
    for (auto& r : recs) {
      r.index += static_cast<uint32_t>(data.size());
      truth.push_back(std::move(r));
    }
    if (data.size() == 0) {
      data = std::move(d);
      continue;
    }
    if (d.info.env != data.info.env || d.info.observation_names != data.info.observation_names)
      throw UserError(path + ": environment or observation channels differ from " + a.bags[0]);
    const uint32_t ep0 = data.episode.back() + 1;
    for (Eigen::Index i = 0; i < d.size(); ++i) {
      const auto k = static_cast<size_t>(i);
      data.push(d.obs.col(i), d.act.col(i), d.rew(0, i), d.next_obs.col(i), d.terminal[k], d.timeout[k], ep0 + d.episode[k], d.step[k]);
    }
    data.shrink();
  }
  std::fprintf(stderr, "[train] %s on %lld transitions (%s), %lld steps, seed %llu, %s products, run folder %s%s\n",
               a.algo.c_str(), static_cast<long long>(data.size()), data.info.env.c_str(), static_cast<long long>(a.steps),
               static_cast<unsigned long long>(a.seed), a.matmul.c_str(), opt.run_dir.c_str(), a.resume ? " (resume)" : "");
  const bool tty = ::isatty(2);
  // CorruptionRecords only score the offline repair (rcfd); training never reads them
  if (!truth.empty()) opt.truth = &truth;
  opt.message = [](const std::string& m) { std::fprintf(stderr, "[train] %s\n", m.c_str()); };
  const rcfd::TrainResult r = rcfd::train_offline(data, opt, a.out, cmdline, [&](const rcfd::TrainProgress& p) {
    std::string losses;
    char buf[64];
    for (const auto& [k, v] : p.losses) {
      std::snprintf(buf, sizeof buf, " %s %.4g", k.c_str(), v);
      losses += buf;
    }
    const double eta = p.steps_per_s > 0 ? (p.steps - p.step) / p.steps_per_s : 0;
    std::fprintf(stderr, "%s[train] step %lld/%lld |%s | eval %.1f | %.0f steps/s | ETA %s%s", tty ? "\r" : "",
                 static_cast<long long>(p.step), static_cast<long long>(p.steps), losses.c_str(), p.last_eval_normalized,
                 p.steps_per_s, fmt_duration(eta).c_str(), tty ? "   " : "\n");
  });
  if (tty) std::fprintf(stderr, "\n");
  if (r.interrupted) {
    std::printf("interrupted at step %lld: checkpoint in %s; continue with the same command and --resume\n",
                static_cast<long long>(r.steps), opt.run_dir.c_str());
    return 130;
  }
  std::printf("trained %s for %lld steps in %.0f s (%.0f steps/s); final evaluation return %.1f, normalised %.1f\n",
              a.algo.c_str(), static_cast<long long>(r.steps), r.seconds, r.steps_per_s, r.final_return, r.final_normalized);
  if (!std::isnan(r.final_unrepaired_normalized))
    std::printf("  (RCFD as served, with the runtime's repair; with repair off: normalised %.1f)\n", r.final_unrepaired_normalized);
  std::printf("wrote %s; run folder %s\n", a.out.c_str(), opt.run_dir.c_str());
  if (a.json) {
    json j = {{"algo", a.algo}, {"out", a.out}, {"run_dir", opt.run_dir}, {"steps", r.steps}, {"seconds", r.seconds},
              {"steps_per_s", r.steps_per_s}, {"final_return", r.final_return}, {"final_normalized", r.final_normalized},
              {"resumed_from", r.resumed_from}, {"transitions", data.size()}, {"seed", a.seed}, {"matmul", a.matmul}};
    for (const auto& [st, sc] : r.eval_curve) j["eval_curve"].push_back({st, sc});
    if (!std::isnan(r.final_unrepaired_normalized)) j["final_unrepaired_normalized"] = r.final_unrepaired_normalized;
    if (!r.repair_json.empty()) {
      j["repair"] = json::parse(r.repair_json);
      j["gcan"] = {{"steps", r.gcan.steps}, {"seconds", r.gcan.seconds}, {"final_loss", r.gcan.final_loss},
                   {"final_pred_loss", r.gcan.final_pred_loss}, {"dag", r.gcan.dag},
                   {"calibration_samples", r.gcan.calibration_samples}, {"calibration_clean", r.gcan.calibration_clean},
                   {"train_certified", r.gcan.train_certified}, {"action_check_r2", r.gcan.action_check_r2}};
    }
    std::cout << j.dump() << std::endl;
  }
  return 0;
}

// ---- rcfd eval ----
struct EvalArgs {
  std::string env, model;
  std::string policy = "random";
  int episodes = 10;
  uint64_t seed = 0;
  bool json = false;
  double obs_noise = 0, obs_noise_scale = 1.0;  // live random observation corruption
  bool no_repair = false;
  int max_repaired = -1;  // RCFD: more flagged channels -> the safe command (policy_node's ~max_repaired); -1 = never
  std::string trace;      // RCFD: per-step CSV of the runtime's diagnosis
};

int eval_cmd(const EvalArgs& a) {
  if (a.episodes <= 0) throw UserError("--episodes must be positive, got " + std::to_string(a.episodes));
  if (a.model.empty() && a.policy != "random") throw UserError("--policy '" + a.policy + "': expected 'random' (or pass --model)");
  rcfd::MujocoEnv env(a.env);
  rcfd::PolicyFn policy;
  std::unique_ptr<rcfd::LoadedPolicy> loaded;
  if (a.obs_noise < 0 || a.obs_noise > 1) throw UserError("--obs-noise must be in [0, 1]");
  if (a.obs_noise > 0 && a.model.empty()) throw UserError("--obs-noise needs --model");
  // --trace: one row per step (episode, step, corrupted, flagged count, action, then per channel
  // the true value, the value received, the value acted on, its score and threshold)
  std::string trace;
  int trace_episode = 0, trace_step = 0;
  rcfd::Rng noise_rng(rcfd::derive_seed(a.seed, rcfd::SeedPurpose::kEvalObservationNoise));
  size_t det_tp = 0, det_fp = 0, det_fn = 0, det_steps = 0;
  size_t det_flagged = 0, det_clean = 0, det_false = 0;  // RCFD: steps flagged; uncorrupted steps, of them flagged
  std::string what = a.policy;
  if (!a.model.empty()) {
    if (!fs::exists(a.model)) throw UserError("--model " + a.model + ": no such file");
    loaded = std::make_unique<rcfd::LoadedPolicy>(a.model, env.obs_names());
    what = a.model + " (" + loaded->meta().algo + ")";
    if (a.no_repair) loaded->set_repair(false);
    if (!a.trace.empty()) {
      if (!loaded->rcfd_output()) throw UserError("--trace " + a.trace + ": needs an RCFD model, " + a.model + " is " + loaded->meta().kind);
      trace = "episode,step,corrupted,flagged";
      for (const auto& n : loaded->meta().act_names) trace += ",action:" + n;
      for (const auto& n : loaded->meta().obs_names)
        trace += ",true:" + n + ",received:" + n + ",used:" + n + ",score:" + n + ",threshold:" + n;
      trace += "\n";
    }
    policy = [&, of = rcfd::VecF(env.obs_dim()), af = rcfd::VecF(env.act_dim())](const rcfd::VecD& x, rcfd::VecD& y) mutable {
      of = x.cast<float>();
      // live corruption: with probability obs_noise, every channel + U[-eps, eps] std (the
      // paper's random observation attack, std from the model's normalisation)
      bool hit = false;
      if (a.obs_noise > 0 && noise_rng.uniform() < a.obs_noise) {
        hit = true;
        for (Eigen::Index j = 0; j < of.size(); ++j)
          of(j) += static_cast<float>(noise_rng.uniform(-a.obs_noise_scale, a.obs_noise_scale)) * loaded->meta().obs_std(j);
      }
      loaded->act(of, af);
      // what policy_node sends: the clipped action, or the safe command past ~max_repaired; the
      // diagnoser's next step expects the command actually sent
      const rcfd::RuntimeOutput* out = loaded->rcfd_output();
      if (out && a.max_repaired >= 0 && out->flagged > a.max_repaired) af.setZero();
      af = af.cwiseMax(-1.0f).cwiseMin(1.0f);
      loaded->set_last_action(af);
      if (const rcfd::RuntimeOutput* ro = out) {
        const bool flagged = ro->flagged > 0;
        det_tp += hit && flagged;
        det_fp += !hit && flagged;
        det_fn += hit && !flagged;
        det_flagged += flagged;
        det_clean += !hit;
        det_false += !hit && flagged;
        if (!a.trace.empty()) {
          char buf[64];
          trace += std::to_string(trace_episode) + "," + std::to_string(trace_step++) + "," + (hit ? "1" : "0") + "," +
                   std::to_string(ro->flagged);
          for (Eigen::Index j = 0; j < af.size(); ++j) {
            std::snprintf(buf, sizeof buf, ",%.6g", af(j));
            trace += buf;
          }
          for (Eigen::Index j = 0; j < of.size(); ++j) {
            // the runtime's output is what the policy acted on (with repair off: the value received,
            // a missing one still filled in)
            std::snprintf(buf, sizeof buf, ",%.6g,%.6g,%.6g,%.4g,%.4g", x(j), of(j), ro->repaired(j), ro->scores(j),
                          ro->thresholds(j));
            trace += buf;
          }
          trace += "\n";
        }
      }
      ++det_steps;
      y = af.cast<double>();
    };
  } else {
    policy = rcfd::random_policy(env.act_dim(), a.seed);
  }
  std::fprintf(stderr, "[eval] %s, %s policy, %d episodes, seed %llu\n", env.name().c_str(), what.c_str(), a.episodes,
               static_cast<unsigned long long>(a.seed));
  const bool tty = ::isatty(2);
  const rcfd::EvalResult r = rcfd::evaluate(env, policy, a.episodes, a.seed, [&](int done, const rcfd::EpisodeResult&) {
    if (loaded) loaded->reset();  // RCFD keeps a window of past observations per episode
    ++trace_episode;
    trace_step = 0;
    if (!tty) return;  // progress only on a terminal; logs get the summary line
    std::fprintf(stderr, "\r[eval] episode %d/%d", done, a.episodes);
    if (done == a.episodes) std::fprintf(stderr, "\n");
  });
  std::printf("%s: return %.2f +- %.2f over %d episodes (mean length %.1f), D4RL normalised score %.2f +- %.2f\n",
              env.name().c_str(), r.mean_return, r.std_return, a.episodes, r.mean_length, r.mean_normalized,
              r.std_normalized);
  if (r.warnings > 0) std::printf("MuJoCo warnings: %s\n", env.warning_summary().c_str());
  const bool rcfd_model = loaded && loaded->rcfd_output();
  const bool scored = rcfd_model && a.obs_noise > 0;
  const double prec = det_tp + det_fp ? double(det_tp) / double(det_tp + det_fp) : 0.0;
  const double rec = det_tp + det_fn ? double(det_tp) / double(det_tp + det_fn) : 0.0;
  if (!a.trace.empty()) {
    rcfd::write_file_atomic(a.trace, trace);
    std::printf("wrote the runtime's per-step diagnosis to %s\n", a.trace.c_str());
  }
  // how often the runtime flags an observation nobody corrupted: the false alarms that repair acts on
  const double false_alarm = det_clean ? double(det_false) / double(det_clean) : 0.0;
  if (rcfd_model)
    std::printf("RCFD runtime: %zu of %zu states flagged; %zu of %zu uncorrupted states flagged (false-alarm rate %.3f)\n",
                det_flagged, det_steps, det_false, det_clean, false_alarm);
  if (scored)
    std::printf("live observation corruption (rate %.2f, scale %.2f, %s): detection precision %.3f recall %.3f over %zu steps\n",
                a.obs_noise, a.obs_noise_scale, a.no_repair ? "repair off" : "repair on", prec, rec, det_steps);
  if (a.json) {
    json j = {{"env", env.name()},           {"policy", what},
              {"episodes", a.episodes},      {"seed", a.seed},
              {"mean_return", r.mean_return}, {"std_return", r.std_return},
              {"mean_normalized_score", r.mean_normalized}, {"std_normalized_score", r.std_normalized},
              {"mean_length", r.mean_length}, {"mujoco_warnings", r.warnings},
              {"ref_random", env.reference_scores().random}, {"ref_expert", env.reference_scores().expert},
              {"obs_noise", a.obs_noise}, {"obs_noise_scale", a.obs_noise_scale}, {"repair", !a.no_repair}};
    if (scored) j["detection"] = {{"precision", prec}, {"recall", rec}, {"steps", det_steps}};
    if (rcfd_model)
      j["runtime"] = {{"flagged_steps", det_flagged}, {"steps", det_steps}, {"uncorrupted_steps", det_clean},
                      {"false_alarms", det_false}, {"false_alarm_rate", false_alarm}};
    json rets = json::array(), lens = json::array();
    for (const auto& e : r.episodes) {
      rets.push_back(e.ret);
      lens.push_back(e.length);
    }
    j["returns"] = rets;
    j["lengths"] = lens;
    std::cout << j.dump() << std::endl;
  }
  return 0;
}

// ---- rcfd collect ----
struct CollectArgs {
  rcfd::CollectConfig cfg;
  std::string out, policy_out, compression = "lz4";
  bool json = false;
};

int collect_cmd(const CollectArgs& a, const std::string& cmdline) {
  if (a.out.empty()) throw UserError("--out is required");
  const fs::path out_dir = fs::absolute(a.out).parent_path();
  if (!fs::is_directory(out_dir)) throw UserError("--out " + a.out + ": directory " + out_dir.string() + " does not exist");
  rcfd::MujocoEnv probe(a.cfg.env);  // validates --env
  const std::string policy_out = a.policy_out.empty() ? (fs::path(a.out).replace_extension(".sac.rcfd").string()) : a.policy_out;
  std::fprintf(stderr, "[collect] SAC on %s until evaluation return %.1f or %lld steps, seed %llu -> %s\n",
               probe.name().c_str(), a.cfg.until_return, static_cast<long long>(a.cfg.max_steps),
               static_cast<unsigned long long>(a.cfg.seed), a.out.c_str());
  const bool tty = ::isatty(2);
  rcfd::CollectConfig cfg = a.cfg;
  cfg.stop = &g_stop;
  auto res = rcfd::collect_sac(cfg, [&](const rcfd::CollectProgress& p) {
    const double eta = p.steps_per_s > 0 ? (p.max_steps - p.step) / p.steps_per_s : 0;
    std::fprintf(stderr, "%s[collect] step %lld/%lld | episodes %zu | last-10 return %.1f | eval %.1f | %.0f steps/s | ETA %s%s",
                 tty ? "\r" : "", static_cast<long long>(p.step), static_cast<long long>(p.max_steps), p.episodes,
                 p.recent_return, p.last_eval, p.steps_per_s, fmt_duration(eta).c_str(), tty ? "   " : "\n");
  });
  if (tty) std::fprintf(stderr, "\n");
  if (res.interrupted) std::fprintf(stderr, "[collect] interrupted at step %lld: writing what was collected\n", static_cast<long long>(res.steps));
  rcfd::Dataset& D = res.data;
  D.info.producer = cmdline;
  rcfd_ros::write_transition_bag(a.out, D, probe.dt(), a.compression);
  // the final SAC policy as a model bundle (acts with tanh(mean), raw observations)
  rcfd::PolicyMeta pm;
  pm.algo = "sac";
  pm.kind = "tanh_gaussian";
  pm.env = probe.name();
  pm.obs_names = probe.obs_names();
  pm.act_names = probe.act_names();
  pm.hidden = a.cfg.sac.hidden;
  pm.obs_mean = rcfd::VecF::Zero(probe.obs_dim());
  pm.obs_std = rcfd::VecF::Ones(probe.obs_dim());
  pm.producer = cmdline;
  rcfd::save_policy_bundle(policy_out, pm, res.agent->actor_params(),
                           {{"rcfd.final_eval_return", std::to_string(res.final_eval_return)}});
  const auto rets = D.episode_returns();
  std::printf("collected %lld transitions in %zu episodes (%.0f s); final evaluation return %.1f (normalised %.1f)%s\n",
              static_cast<long long>(D.size()), D.num_episodes(), res.seconds, res.final_eval_return,
              probe.normalized_score(res.final_eval_return), res.reached ? "" : " (target not reached)");
  std::printf("wrote %s and %s\n", a.out.c_str(), policy_out.c_str());
  if (a.json) {
    json j = {{"env", probe.name()}, {"out", a.out}, {"policy_out", policy_out}, {"transitions", D.size()},
              {"episodes", D.num_episodes()}, {"steps", res.steps}, {"seconds", res.seconds},
              {"final_eval_return", res.final_eval_return},
              {"final_eval_normalized", probe.normalized_score(res.final_eval_return)}, {"reached", res.reached},
              {"mujoco_warnings", res.mujoco_warnings}, {"seed", a.cfg.seed}};
    std::cout << j.dump() << std::endl;
  }
  return 0;
}

// ---- rcfd corrupt ----
struct CorruptArgs {
  std::string in, out, elements, mode = "random", attacker, config;
  double rate = 0.3, scale = 1.0;
  uint64_t seed = 0;
  int64_t attacker_steps = 20000;
  int pgd_iterations = 100;
  bool json = false;
};

int corrupt_cmd(const CorruptArgs& a, const std::string& cmdline) {
  if (!fs::exists(a.in)) throw UserError("--in " + a.in + ": no such file");
  if (a.mode != "random" && a.mode != "adversarial") throw UserError("--mode '" + a.mode + "': expected random or adversarial");
  if (!(a.rate >= 0 && a.rate <= 1)) throw UserError("--rate must be in [0, 1]");
  if (!(a.scale >= 0)) throw UserError("--scale must be >= 0");
  rcfd::CorruptionOptions opt;
  opt.elements = rcfd::parse_elements(a.elements);
  opt.adversarial = a.mode == "adversarial";
  opt.rate = a.rate;
  opt.scale = a.scale;
  opt.seed = a.seed;
  opt.pgd_iterations = a.pgd_iterations;
  rcfd_ros::BagReport rep;
  std::vector<rcfd::CorruptionEntry> existing;
  const rcfd::Dataset clean = rcfd_ros::read_transition_bag(a.in, &rep, &existing);
  if (!rep.ok()) throw UserError(a.in + ": the bag has errors (see rcfd inspect " + a.in + ")");
  if (!existing.empty()) throw UserError(a.in + ": already corrupted (" + std::to_string(existing.size()) + " CorruptionRecords); start from a clean log");
  std::unique_ptr<rcfd::Edac> attacker;
  bool needs_attacker = false;
  for (auto e : opt.elements) needs_attacker |= opt.adversarial && e != rcfd::CorruptElement::kRew;
  std::string attacker_path = a.attacker;
  if (needs_attacker) {
    if (attacker_path.empty()) attacker_path = fs::path(a.in).replace_extension(".edac.rcfd").string();
    if (!fs::exists(attacker_path)) {
      // train an EDAC attacker on the clean log and cache it (at --attacker, else next to the input)
      const std::string cfg = a.config.empty() ? "config/" + clean.info.env + ".yaml" : a.config;
      if (!fs::exists(cfg)) throw UserError("no attacker: pass --attacker, or --config for training one (" + cfg + " not found)");
      rcfd::TrainOptions to = rcfd::load_train_options(cfg, "edac");
      to.steps = a.attacker_steps;
      to.seed = 0;
      to.eval_every = 0;
      to.run_dir = attacker_path + ".run";
      std::fprintf(stderr, "[corrupt] training the EDAC attacker on %s (%lld steps) -> %s\n", a.in.c_str(),
                   static_cast<long long>(to.steps), attacker_path.c_str());
      const bool tty = ::isatty(2);
      rcfd::train_offline(clean, to, attacker_path, cmdline + " (attacker)", [&](const rcfd::TrainProgress& p) {
        std::fprintf(stderr, "%s[corrupt] attacker step %lld/%lld | %.0f steps/s%s", tty ? "\r" : "",
                     static_cast<long long>(p.step), static_cast<long long>(p.steps), p.steps_per_s, tty ? "   " : "\n");
      });
      if (tty) std::fprintf(stderr, "\n");
    }
    attacker = rcfd::load_edac(attacker_path);
  }
  std::fprintf(stderr, "[corrupt] %s %s corruption of %s, rate %.2f, scale %.2f, seed %llu\n", a.mode.c_str(),
               a.elements.c_str(), a.in.c_str(), a.rate, a.scale, static_cast<unsigned long long>(a.seed));
  rcfd::CorruptionResult r = rcfd::corrupt_dataset(clean, opt, attacker.get());
  r.data.info.producer = clean.info.producer + " | " + cmdline;
  rcfd::MujocoEnv env(clean.info.env);
  rcfd_ros::write_transition_bag(a.out, r.data, env.dt(), "bz2", &r.records);
  json j = {{"in", a.in}, {"out", a.out}, {"transitions", clean.size()}, {"mode", a.mode}, {"rate", a.rate},
            {"scale", a.scale}, {"seed", a.seed}, {"records", r.records.size()}};
  for (const auto& s : r.summary) {
    std::printf("%s: %zu transitions corrupted", s.element.c_str(), s.corrupted);
    if (s.element != "rew") std::printf(", mean |delta| %.3f std", s.mean_abs_delta_std);
    if (opt.adversarial && s.element != "rew") std::printf(", attacker mean Q %.2f -> %.2f", s.q_before, s.q_after);
    std::printf("\n");
    j["elements"][s.element] = {{"corrupted", s.corrupted}, {"mean_abs_delta_std", s.mean_abs_delta_std}};
    if (opt.adversarial && s.element != "rew") {
      j["elements"][s.element]["q_before"] = s.q_before;
      j["elements"][s.element]["q_after"] = s.q_after;
    }
  }
  if (needs_attacker) j["attacker"] = attacker_path;
  std::printf("wrote %s (%zu CorruptionRecords)\n", a.out.c_str(), r.records.size());
  if (a.json) std::cout << j.dump() << std::endl;
  return 0;
}

// ---- rcfd subsample ----
int subsample_cmd(const std::string& in, const std::string& out, int64_t max_transitions, uint64_t seed,
                  const std::string& compression, bool as_json, const std::string& cmdline) {
  if (max_transitions <= 0) throw UserError("--max-transitions must be positive");
  if (!fs::exists(in)) throw UserError(in + ": no such file");
  rcfd_ros::BagReport rep;
  const rcfd::Dataset d = rcfd_ros::read_transition_bag(in, &rep);
  if (!rep.ok()) throw UserError(in + ": the bag has errors (see rcfd inspect " + in + ")");
  // whole episodes, chosen uniformly at random without replacement, kept in their original order
  std::vector<uint32_t> eps;
  std::vector<int64_t> len;
  for (size_t i = 0; i < d.episode.size(); ++i) {
    if (eps.empty() || d.episode[i] != eps.back()) {
      eps.push_back(d.episode[i]);
      len.push_back(0);
    }
    ++len.back();
  }
  std::vector<size_t> order(eps.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  rcfd::Rng rng(seed);
  for (size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[rng.index(i)]);
  std::vector<size_t> chosen;
  int64_t total = 0;
  for (size_t k : order) {
    if (total + len[k] > max_transitions) continue;
    chosen.push_back(k);
    total += len[k];
  }
  std::sort(chosen.begin(), chosen.end());
  std::vector<uint32_t> keep;
  for (size_t k : chosen) keep.push_back(eps[k]);
  rcfd::Dataset sub = d.select_episodes(keep);
  sub.info.producer = d.info.producer + " | " + cmdline;
  rcfd::MujocoEnv env(d.info.env);
  rcfd_ros::write_transition_bag(out, sub, env.dt(), compression);
  std::printf("kept %zu of %zu episodes, %lld of %lld transitions -> %s\n", keep.size(), eps.size(),
              static_cast<long long>(sub.size()), static_cast<long long>(d.size()), out.c_str());
  if (as_json)
    std::cout << json({{"in", in}, {"out", out}, {"episodes", keep.size()}, {"transitions", sub.size()},
                       {"source_episodes", eps.size()}, {"source_transitions", d.size()}})
                     .dump()
              << std::endl;
  return 0;
}

// ---- rcfd import ----
int import_cmd(const std::string& in, const std::string& out, const std::string& robot, const rcfd_ros::RawLogTopics& topics,
               const std::string& compression, bool as_json, const std::string& cmdline) {
  if (compression != "none" && compression != "lz4" && compression != "bz2")
    throw UserError("--compression must be none, lz4 or bz2, got '" + compression + "'");
  rcfd_ros::BagReport rep;
  rcfd::Dataset d = rcfd_ros::read_raw_log_bag(in, robot, topics, &rep);
  for (const auto& f : rep.findings) std::fprintf(stderr, "%s: %s: %s\n", in.c_str(), f.severity.c_str(), f.message.c_str());
  if (!rep.ok()) throw UserError(in + ": no usable transitions (see the errors above)");
  d.info.producer += " | " + cmdline;
  rcfd::MujocoEnv env(robot);
  rcfd_ros::write_transition_bag(out, d, env.dt(), compression);
  const auto rets = d.episode_returns();
  std::printf("%lld transitions in %zu episodes (%zu complete) -> %s\n", static_cast<long long>(d.size()), d.num_episodes(),
              rets.size(), out.c_str());
  if (as_json)
    std::cout << json({{"in", in}, {"out", out}, {"env", d.info.env}, {"transitions", d.size()}, {"episodes", d.num_episodes()},
                       {"complete_episodes", rets.size()}, {"findings", rep.findings.size()}})
                     .dump()
              << std::endl;
  return 0;
}

// ---- rcfd inspect ----
int inspect_bag(const std::string& path, const std::string& raw_env, bool as_json) {
  rcfd_ros::BagReport rep;
  std::vector<rcfd::CorruptionEntry> records;
  const rcfd::Dataset d = raw_env.empty() ? rcfd_ros::read_transition_bag(path, &rep, &records)
                                          : rcfd_ros::read_raw_log_bag(path, raw_env, {}, &rep);
  const auto rets = d.episode_returns();
  json j;
  j["file"] = path;
  j["kind"] = "transition_bag";
  j["env"] = d.info.env;
  j["transitions"] = d.size();
  j["episodes"] = d.num_episodes();
  j["complete_episodes"] = rets.size();
  std::printf("transition bag %s\n  env %s, %lld transitions, %zu episodes (%zu complete), %.1f s of data\n",
              path.c_str(), d.info.env.c_str(), static_cast<long long>(d.size()), d.num_episodes(), rets.size(),
              rep.duration_s);
  std::printf("  producer: %s\n", d.info.producer.c_str());
  if (!rets.empty()) {
    double mean = 0, lo = rets[0], hi = rets[0];
    for (double r : rets) {
      mean += r;
      lo = std::min(lo, r);
      hi = std::max(hi, r);
    }
    mean /= rets.size();
    std::printf("  episode return: mean %.1f, min %.1f, max %.1f\n", mean, lo, hi);
    j["return_mean"] = mean;
    j["return_min"] = lo;
    j["return_max"] = hi;
  }
  size_t terminals = 0, timeouts = 0;
  for (size_t i = 0; i < d.terminal.size(); ++i) {
    terminals += d.terminal[i];
    timeouts += d.timeout[i];
  }
  std::printf("  terminals %zu, timeouts %zu\n", terminals, timeouts);
  if (!records.empty()) {
    std::map<std::string, size_t> per_field;
    for (const auto& r : records) per_field[r.field + " (" + r.mode + ")"]++;
    std::printf("  corruption records: %zu\n", records.size());
    for (const auto& [f, c] : per_field) {
      std::printf("    %-34s %zu\n", f.c_str(), c);
      j["corruption"][f] = c;
    }
  }
  j["terminals"] = terminals;
  j["timeouts"] = timeouts;
  std::printf("  %-28s %10s %10s %10s %10s\n", "channel", "mean", "std", "min", "max");
  auto stats = [&](const std::string& name, const Eigen::Ref<const Eigen::RowVectorXf>& row) {
    const double mean = row.cast<double>().mean();
    const double sd = std::sqrt(std::max(0.0, row.cast<double>().array().square().mean() - mean * mean));
    std::printf("  %-28s %10.4f %10.4f %10.4f %10.4f\n", name.c_str(), mean, sd, row.minCoeff(), row.maxCoeff());
    j["channels"][name] = {{"mean", mean}, {"std", sd}, {"min", row.minCoeff()}, {"max", row.maxCoeff()}};
  };
  for (int i = 0; i < d.obs_dim(); ++i) stats(d.info.observation_names[static_cast<size_t>(i)], d.obs.row(i));
  for (int i = 0; i < d.act_dim(); ++i) stats("action/" + d.info.action_names[static_cast<size_t>(i)], d.act.row(i));
  stats("reward", d.rew.row(0));
  std::printf("  validation: %s\n", rep.findings.empty() ? "no findings" : "");
  for (const auto& f : rep.findings) {
    std::printf("    %s: %s\n", f.severity.c_str(), f.message.c_str());
    j["findings"].push_back({{"severity", f.severity}, {"message", f.message}});
  }
  j["ok"] = rep.ok();
  if (as_json) std::cout << j.dump() << std::endl;
  return rep.ok() ? 0 : 3;
}

int inspect(const std::string& path, const std::string& raw_env, bool as_json) {
  if (!fs::exists(path)) throw UserError(path + ": no such file");
  const std::string ext = fs::path(path).extension().string();
  if (ext == ".bag") return inspect_bag(path, raw_env, as_json);
  if (ext != ".rcfd" && ext != ".safetensors")
    throw UserError(path + ": unknown file type '" + ext + "', expected a transition bag (.bag) or a model bundle (.rcfd)");
  const rcfd::Bundle b = rcfd::Bundle::load(path);
  json j;
  j["file"] = path;
  j["kind"] = "model_bundle";
  j["format_version"] = b.meta("rcfd.format_version");
  size_t n_values = 0;
  std::printf("model bundle %s (format version %s, checksum OK)\n", path.c_str(), b.meta("rcfd.format_version").c_str());
  std::printf("metadata:\n");
  for (const auto& [k, v] : b.metadata) {
    std::printf("  %-28s %s\n", k.c_str(), v.size() > 100 ? (v.substr(0, 97) + "...").c_str() : v.c_str());
    j["metadata"][k] = v;
  }
  std::printf("tensors:\n");
  for (const auto& [name, m] : b.tensors) {
    std::printf("  %-28s %ldx%ld\n", name.c_str(), static_cast<long>(m.rows()), static_cast<long>(m.cols()));
    j["tensors"][name] = {m.rows(), m.cols()};
    n_values += static_cast<size_t>(m.size());
    if (!m.allFinite()) throw UserError(path + ": tensor '" + name + "' holds NaN or Inf");
  }
  std::printf("%zu tensors, %zu parameters\n", b.tensors.size(), n_values);
  j["num_tensors"] = b.tensors.size();
  j["num_values"] = n_values;
  if (as_json) std::cout << j.dump() << std::endl;
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::signal(SIGINT, on_signal);
  // started by roslaunch (train.launch): drop the __name:= / __log:= remapping arguments it appends
  {
    int kept = 1;
    for (int i = 1; i < argc; ++i)
      if (!(argv[i][0] == '_' && argv[i][1] == '_' && std::strstr(argv[i], ":="))) argv[kept++] = argv[i];
    argc = kept;
  }
  std::signal(SIGTERM, on_signal);
  CLI::App app{"rcfd: robust offline policy learning and serving (RCFD, Electronics 2025, 14, 4064)", "rcfd"};
  app.require_subcommand(1);

  auto* bench = app.add_subcommand("bench", "performance benchmarks, each against a baseline measured in the same run");
  bench->require_subcommand(1);
  BenchEngineArgs be;
  auto* bench_eng = bench->add_subcommand("engine", "IQL update step and policy inference vs PyTorch on the CPU");
  bench_eng->add_option("--steps", be.steps, "timed IQL steps per thread setting")->capture_default_str();
  bench_eng->add_flag("!--no-torch", be.torch, "skip the PyTorch reference");
  bench_eng->add_option("--torch-script", be.torch_script, "PyTorch reference script")->capture_default_str();
  bench_eng->add_option("--python", be.python, "Python interpreter with torch")->capture_default_str();
  bench_eng->add_flag("!--no-bf16", be.bf16, "time float32 products only (by default bf16 products on AMX too)");
  bench_eng->add_flag("--json", be.json, "print a one-line JSON summary last");

  std::string ss_in, ss_out, ss_comp = "lz4";
  int64_t ss_max = 100000;
  uint64_t ss_seed = 0;
  bool ss_json = false;
  auto* ssc = app.add_subcommand("subsample", "keep whole episodes of a transition bag, chosen at random, up to a size");
  ssc->add_option("bag", ss_in, "input transition bag")->required();
  ssc->add_option("--out", ss_out, "output bag")->required();
  ssc->add_option("--max-transitions", ss_max, "at most this many transitions")->capture_default_str();
  ssc->add_option("--seed", ss_seed, "seed of the episode choice")->capture_default_str();
  ssc->add_option("--compression", ss_comp, "none, lz4 or bz2")->capture_default_str();
  ssc->add_flag("--json", ss_json, "print a one-line JSON summary last");

  CorruptArgs ca;
  auto* cor = app.add_subcommand("corrupt", "apply the paper's random or adversarial corruption to a transition bag");
  cor->add_option("--in", ca.in, "clean transition bag")->required();
  cor->add_option("--out", ca.out, "corrupted bag (with CorruptionRecords)")->required();
  cor->add_option("--element", ca.elements, "obs, act, rew, dyn, comma-separated")->required();
  cor->add_option("--mode", ca.mode, "random or adversarial")->capture_default_str();
  cor->add_option("--rate", ca.rate, "probability that a transition is corrupted, per element")->capture_default_str();
  cor->add_option("--scale", ca.scale, "epsilon, in units of the per-dimension std")->capture_default_str();
  cor->add_option("--seed", ca.seed, "seed of the selection and the noise")->capture_default_str();
  cor->add_option("--attacker", ca.attacker, "EDAC attacker bundle (rcfd train --algo edac); default <in>.edac.rcfd; trained on the clean input and cached there if missing");
  cor->add_option("--attacker-steps", ca.attacker_steps, "gradient steps when training the attacker")->capture_default_str();
  cor->add_option("--config", ca.config, "config for training the attacker (default config/<env>.yaml)");
  cor->add_option("--pgd-iterations", ca.pgd_iterations, "attack iterations")->capture_default_str();
  cor->add_flag("--json", ca.json, "print a one-line JSON summary last");

  TrainArgs tr;
  auto* trc = app.add_subcommand("train", "train an offline RL algorithm from transition bags");
  trc->add_option("--algo", tr.algo, "bc, iql, riql, cql, edac or rcfd")->required();
  trc->add_option("--bag", tr.bags, "transition bag (repeatable)")->required();
  trc->add_option("--config", tr.config, "per-robot YAML, e.g. config/hopper.yaml")->required();
  trc->add_option("--steps", tr.steps, "gradient steps")->capture_default_str();
  trc->add_option("--seed", tr.seed, "seed of the whole run")->capture_default_str();
  trc->add_option("--out", tr.out, "model bundle to write")->required();
  trc->add_option("--run-dir", tr.run_dir, "run folder (default runs/<out name>)");
  trc->add_option("--eval-every", tr.eval_every, "steps between evaluations (default from the config)");
  trc->add_option("--eval-episodes", tr.eval_episodes, "episodes per evaluation (default from the config)");
  trc->add_flag("--resume", tr.resume, "continue from the run folder's checkpoint");
  trc->add_option("--matmul", tr.matmul,
                  "precision of the large matrix products: fp32, or bf16 on the AMX tile unit (float32 sums; "
                  "checkpoints record it and --resume must use the same)")
      ->capture_default_str();
  trc->add_flag("--json", tr.json, "print a one-line JSON summary last");

  AnalyzeArgs an;
  auto* anc = app.add_subcommand("analyze", "disentanglement and diagnosis metrics of an RCFD model on a transition bag");
  anc->add_option("--model", an.model, "RCFD model bundle")->required();
  anc->add_option("--bag", an.bag, "transition bag (with CorruptionRecords for detection metrics)")->required();
  anc->add_option("--samples", an.samples, "state pairs for the mutual information")->capture_default_str();
  anc->add_option("--bootstrap", an.bootstrap, "bootstrap resamples of the mutual information")->capture_default_str();
  anc->add_option("--seed", an.seed, "seed of the state sample and the bootstrap")->capture_default_str();
  anc->add_option("--tsne-out", an.tsne_out, "write c and n of --tsne-points states as CSV");
  anc->add_option("--tsne-points", an.tsne_points, "states in the t-SNE export")->capture_default_str();
  anc->add_option("--plot", an.plot, "t-SNE plot (PNG) of the export, via scripts/plot_tsne.py");
  anc->add_flag("--json", an.json, "print a one-line JSON summary last");

  BenchRuntimeArgs br;
  auto* bench_rt = bench->add_subcommand("runtime", "RCFD runtime step (diagnose, repair, disentangle, act) vs the policy alone");
  bench_rt->add_option("--model", br.model, "RCFD model bundle (rcfd train --algo rcfd)")->required();
  bench_rt->add_option("--bag", br.bag, "transition bag whose observations are replayed (default bags/<env>-medium-replay.bag)");
  bench_rt->add_option("--passes", br.passes, "timed passes over the observations")->capture_default_str();
  bench_rt->add_option("--max-obs", br.max_obs, "observations taken from the bag")->capture_default_str();
  bench_rt->add_flag("--json", br.json, "print a one-line JSON summary last");

  BenchEnvArgs bv;
  auto* bench_env = bench->add_subcommand("env", "environment steps vs a bare mj_step loop, SAC updates, bag throughput");
  bench_env->add_option("--env", bv.env, "hopper, walker2d, halfcheetah or all")->capture_default_str();
  bench_env->add_option("--steps", bv.steps, "control steps timed per loop")->capture_default_str();
  bench_env->add_option("--sac-updates", bv.sac_updates, "SAC updates timed (0 skips)")->capture_default_str();
  bench_env->add_option("--bag-transitions", bv.bag_transitions, "transitions in the bag throughput test")->capture_default_str();
  bench_env->add_flag("--json", bv.json, "print a one-line JSON summary last");

  std::string inspect_path;
  bool inspect_json = false;
  auto* insp = app.add_subcommand("inspect", "describe and validate a transition bag (.bag) or a model bundle (.rcfd)");
  insp->add_option("file", inspect_path, "file to inspect")->required();
  insp->add_flag("--json", inspect_json, "print a one-line JSON summary last");
  std::string inspect_env;
  insp->add_option("--raw-env", inspect_env,
                   "read a raw robot log (joint_states, rcfd/reward as rcfd_msgs/StepReward) for this robot");

  std::string im_in, im_out, im_robot, im_comp = "bz2";
  bool im_json = false;
  rcfd_ros::RawLogTopics im_topics;
  auto* imp = app.add_subcommand("import", "turn a raw robot log (JointState + StepReward, aligned by stamps) into a transition bag");
  imp->add_option("raw", im_in, "raw log bag (e.g. rosbag record joint_states rcfd/reward)")->required();
  imp->add_option("out", im_out, "transition bag to write")->required();
  imp->add_option("--robot", im_robot, "hopper, walker2d or halfcheetah")->required();
  imp->add_option("--joint-states", im_topics.joint_states, "JointState topic in the log")->capture_default_str();
  imp->add_option("--reward", im_topics.reward, "StepReward topic in the log")->capture_default_str();
  imp->add_option("--compression", im_comp, "bag compression: none, lz4, bz2")->capture_default_str();
  imp->add_flag("--json", im_json, "print a one-line JSON summary last");

  EvalArgs ev;
  auto* evc = app.add_subcommand("eval", "run a policy in the MuJoCo environment: returns and D4RL-normalised score");
  evc->add_option("--env", ev.env, "hopper, walker2d or halfcheetah")->required();
  evc->add_option("--policy", ev.policy, "policy to run: random")->capture_default_str();
  evc->add_option("--model", ev.model, "model bundle (.rcfd) to run instead");
  evc->add_option("--episodes", ev.episodes, "number of episodes")->capture_default_str();
  evc->add_option("--seed", ev.seed, "seed of the reset noise and of the random policy")->capture_default_str();
  evc->add_option("--obs-noise", ev.obs_noise, "live random observation corruption: probability per step")->capture_default_str();
  evc->add_option("--obs-noise-scale", ev.obs_noise_scale, "epsilon of that corruption, in units of the model's obs std")->capture_default_str();
  evc->add_option("--trace", ev.trace, "RCFD models: write the runtime's per-step diagnosis (per channel the true, received and used value, score, threshold) to this CSV");
  evc->add_flag("--no-repair", ev.no_repair, "RCFD models: diagnose but act on the received observation");
  evc->add_option("--max-repaired", ev.max_repaired,
                  "RCFD models: more flagged channels at once gives the safe command, as policy_node's ~max_repaired (-1: never)")
      ->capture_default_str();
  evc->add_flag("--json", ev.json, "print a one-line JSON summary last");

  CollectArgs co;
  auto* col = app.add_subcommand("collect", "train online SAC and write every transition it saw to a bag (medium-replay)");
  col->add_option("--env", co.cfg.env, "hopper, walker2d or halfcheetah")->required();
  col->add_option("--until-return", co.cfg.until_return, "stop when the deterministic evaluation return reaches this")->capture_default_str();
  col->add_option("--max-steps", co.cfg.max_steps, "environment steps at most")->capture_default_str();
  col->add_option("--start-steps", co.cfg.start_steps, "uniform random actions first")->capture_default_str();
  col->add_option("--eval-every", co.cfg.eval_every, "steps between evaluations")->capture_default_str();
  col->add_option("--eval-episodes", co.cfg.eval_episodes, "episodes per evaluation")->capture_default_str();
  col->add_option("--seed", co.cfg.seed, "seed of the whole run")->capture_default_str();
  col->add_option("--out", co.out, "output bag")->required();
  col->add_option("--policy-out", co.policy_out, "final SAC policy bundle (default: <out>.sac.rcfd)");
  col->add_option("--compression", co.compression, "bag compression: none, lz4, bz2")->capture_default_str();
  col->add_flag("--json", co.json, "print a one-line JSON summary last");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    if (bench_eng->parsed()) return bench_engine(be);
    if (bench_rt->parsed()) return bench_runtime_cmd(br);
    if (anc->parsed()) {
      if (!an.plot.empty() && an.tsne_out.empty()) throw UserError("--plot needs --tsne-out");
      return analyze_cmd(an);
    }
    if (bench_env->parsed()) return bench_env_cmd(bv);
    if (insp->parsed()) return inspect(inspect_path, inspect_env, inspect_json);
    if (imp->parsed()) return import_cmd(im_in, im_out, im_robot, im_topics, im_comp, im_json, command_line(argc, argv));
    if (evc->parsed()) return eval_cmd(ev);
    if (trc->parsed()) return train_cmd(tr, command_line(argc, argv));
    if (cor->parsed()) return corrupt_cmd(ca, command_line(argc, argv));
    if (ssc->parsed()) return subsample_cmd(ss_in, ss_out, ss_max, ss_seed, ss_comp, ss_json, command_line(argc, argv));
    if (col->parsed()) return collect_cmd(co, command_line(argc, argv));
  } catch (const std::exception& e) {
    std::cerr << "rcfd: error: " << e.what() << std::endl;
    return 2;
  }
  return 1;
}
