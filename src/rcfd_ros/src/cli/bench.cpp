// rcfd bench engine | train | env | runtime: performance benchmarks, each against a baseline measured in
// the same run.
#include <rcfd_core/analysis/bench.h>
#include <rcfd_core/autodiff/gemm.h>
#include <rcfd_core/env/env.h>
#include <rcfd_core/env/eval.h>
#include <rcfd_core/pipeline/registry.h>
#include <rcfd_core/rcfd/episode_index.h>
#include <rcfd_core/rcfd/runtime.h>
#include <rcfd_ros/bag_io.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <memory>
#include <sstream>

#include "common.h"

namespace rcfd_cli {
namespace {

// ---- rcfd bench engine ----
struct BenchEngineArgs {
  int steps = 200;
  bool torch = true;
  std::string torch_script = std::string(RCFD_WORKSPACE_DIR) + "/bench/torch_train_step.py";
  std::string python = "/usr/bin/python3";
  bool bf16 = true;
  bool json = false;
};

// runs the PyTorch reference script with `args` and returns its JSON last line (its other lines
// printed); null with a message where it failed
json run_torch_reference(const std::string& python, const std::string& script, const std::string& args) {
  const auto [out, rc] = run_capture(python + " " + script + " " + args + " --json");
  json tj;
  if (rc == 0) {
    try {
      tj = json::parse(last_line(out));
    } catch (const std::exception&) {
      tj = nullptr;
    }
  }
  if (rc != 0 || tj.is_null()) {
    std::printf("torch reference failed (exit %d): install it with `RCFD_BENCH_DEPS=1 bash scripts/deps.sh`\n%s\n", rc,
                out.c_str());
    return nullptr;
  }
  std::fputs(out.substr(0, out.size() - last_line(out).size() - 1).c_str(), stdout);
  std::fputs("\n", stdout);
  return tj;
}

// the rcfd side: per-thread timings, the best setting, policy inference
json report_engine(const rcfd::EngineBenchResult& r) {
  json j;
  for (const auto& [th, ms] : r.iql_step_ms_by_threads) {
    std::printf("rcfd  IQL step, fp32 products, %d thread(s): %.3f ms\n", th, ms);
    j["iql_step_ms_by_threads"][std::to_string(th)] = ms;
  }
  for (const auto& [th, ms] : r.iql_step_ms_bf16_by_threads) {
    std::printf("rcfd  IQL step, bf16 products (%s), %d thread(s): %.3f ms\n",
                rcfd::bf16_kernel_name(rcfd::best_bf16_kernel()), th, ms);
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
  return j;
}

// the PyTorch reference script's timings and the speed-ups over it, added to j
void compare_with_torch(const BenchEngineArgs& a, const rcfd::EngineBenchResult& r, json& j) {
  std::cerr << "[bench engine] PyTorch reference (" << a.torch_script << ")...\n";
  const json tj =
      run_torch_reference(a.python, a.torch_script, "--algo iql --steps 100 --warmup 10 --infer-reps 20000");
  if (tj.is_null()) return;
  j["torch_iql_step_ms"] = tj["torch_step_ms"];
  j["torch_best_threads"] = tj["torch_best_threads"];
  j["torch_best_precision"] = tj["torch_best_precision"];
  j["torch_iql_step_ms_by_threads"] = tj["torch_step_ms_by_threads"];
  j["torch_iql_step_ms_bf16_by_threads"] = tj["torch_step_ms_bf16_by_threads"];
  j["torch_policy_infer_us"] = tj["torch_policy_infer_us"];
  j["torch_version"] = tj["torch_version"];
  // both sides at their best setting (threads, and precision where each offers bf16)
  const double ratio = tj["torch_step_ms"].get<double>() / r.iql_step_ms;
  const double ratio32 = tj["torch_step_ms"].get<double>() / r.iql_step_ms_fp32;
  const double iratio = tj["torch_policy_infer_us"].get<double>() / r.policy_infer_us;
  j["iql_speedup_vs_torch"] = ratio;
  j["iql_speedup_vs_torch_fp32_products"] = ratio32;
  j["infer_speedup_vs_torch"] = iratio;
  std::printf(
      "speed-up over PyTorch's best setting: IQL step %.2fx (rcfd %s; %.2fx with fp32 products), policy "
      "inference %.1fx\n",
      ratio, rcfd::matmul_precision_name(r.best_precision), ratio32, iratio);
}

int run_bench_engine(const BenchEngineArgs& a) {
  if (a.steps <= 0) throw UserError("--steps must be positive, got " + std::to_string(a.steps));
  if (a.torch && !fs::exists(a.torch_script))
    throw UserError("--torch-script " + a.torch_script + ": no such file (or pass --no-torch)");
  rcfd::EngineBenchOptions opt;
  opt.steps = a.steps;
  opt.bf16 = a.bf16;
  std::cerr << "[bench engine] IQL update step, Hopper sizes (obs 11, act 3, hidden 256x256, batch 256), " << opt.steps
            << " steps per thread setting, fp32"
            << (a.bf16 && rcfd::best_bf16_kernel() != rcfd::Bf16Kernel::kNone
                    ? std::string(" and bf16 (") + rcfd::bf16_kernel_name(rcfd::best_bf16_kernel()) + ")"
                    : std::string())
            << " products...\n";
  if (a.bf16 && rcfd::best_bf16_kernel() == rcfd::Bf16Kernel::kNone)
    std::printf("bf16 products: not timed (this CPU or kernel offers neither AMX-BF16 nor AVX512-BF16)\n");
  const rcfd::EngineBenchResult r = rcfd::bench_engine(opt);
  json j = report_engine(r);
  if (a.torch) compare_with_torch(a, r, j);
  if (a.json) std::cout << j.dump() << std::endl;
  return 0;
}

// ---- rcfd bench train ----
struct BenchTrainArgs {
  std::string algo = "all";
  std::string config = std::string(RCFD_WORKSPACE_DIR) + "/config/hopper.yaml";
  int steps = 30;
  std::string threads = "1,2";
  bool torch = true;
  std::string torch_script = std::string(RCFD_WORKSPACE_DIR) + "/bench/torch_train_step.py";
  std::string python = "/usr/bin/python3";
  bool bf16 = true;
  std::string f32_kernel;  // empty: the best the CPU offers
  bool json = false;
};

std::vector<int> parse_threads(const std::string& s) {
  std::vector<int> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    int v = 0;
    try {
      size_t used = 0;
      v = std::stoi(item, &used);
      if (used != item.size()) v = 0;
    } catch (const std::exception&) {
      v = 0;
    }
    if (v < 1 || v > 256)
      throw UserError("--threads: expected a comma-separated list of thread counts, got '" + s + "'");
    out.push_back(v);
  }
  if (out.empty()) throw UserError("--threads: expected a comma-separated list of thread counts, got '" + s + "'");
  return out;
}

template <typename M>
json by_threads(const M& m) {
  json j = json::object();
  for (const auto& [th, v] : m) j[std::to_string(th)] = v;
  return j;
}

// one algorithm: rcfd's step on each setting against the machine's product rate, then PyTorch's
json bench_train_one(const BenchTrainArgs& a, const std::string& algo, const std::vector<int>& threads) {
  rcfd::TrainBenchOptions opt;
  opt.algo = algo;
  opt.config = a.config;
  opt.steps = a.steps;
  opt.threads = threads;
  opt.bf16 = a.bf16;
  std::cerr << "[bench train] " << algo << ": " << opt.steps << " update steps per setting...\n";
  const rcfd::TrainBenchResult r = rcfd::bench_train(opt);
  json j = {{"algo", algo},
            {"batch", r.batch},
            {"step_gflop", r.step_gflop},
            {"step_ms_by_threads", by_threads(r.step_ms)},
            {"step_ms_bf16_by_threads", by_threads(r.step_ms_bf16)},
            {"sgemm_gflops", by_threads(r.sgemm_gflops)},
            {"bf16_gemm_gflops", by_threads(r.bf16_gemm_gflops)},
            {"bf16_kernel", r.bf16_kernel}};
  double best = 1e300, best32 = 1e300;
  for (const auto& [th, ms] : r.step_ms) {
    const double gf = r.step_gflop / (ms * 1e-3), peak = r.sgemm_gflops.at(th);
    std::printf(
        "rcfd  %-4s step, fp32, %d thread(s): %8.3f ms, %7.1f steps/s, %6.1f GFLOP/s = %3.0f %% of Eigen's sgemm "
        "(%.1f GFLOP/s)\n",
        algo.c_str(), th, ms, 1e3 / ms, gf, 100 * gf / peak, peak);
    j["sgemm_fraction"][std::to_string(th)] = gf / peak;
    best = std::min(best, ms);
    best32 = std::min(best32, ms);
  }
  for (const auto& [th, ms] : r.step_ms_bf16) {
    const double gf = r.step_gflop / (ms * 1e-3), peak = r.bf16_gemm_gflops.at(th);
    std::printf(
        "rcfd  %-4s step, bf16 (%s), %d thread(s): %8.3f ms, %7.1f steps/s, %6.1f GFLOP/s = %3.0f %% of the bf16 "
        "kernel's 256^3 rate (%.1f GFLOP/s)\n",
        algo.c_str(), r.bf16_kernel.c_str(), th, ms, 1e3 / ms, gf, 100 * gf / peak, peak);
    j["bf16_gemm_fraction"][std::to_string(th)] = gf / peak;
    best = std::min(best, ms);
  }
  std::printf("rcfd  %-4s step: %.4f GFLOP of matrix products per step (counted), batch %d\n", algo.c_str(),
              r.step_gflop, r.batch);
  j["step_ms"] = best;
  j["step_ms_fp32"] = best32;
  if (!a.torch) return j;
  std::string th_list;
  for (int th : threads) th_list += (th_list.empty() ? "" : ",") + std::to_string(th);
  const json tj = run_torch_reference(a.python, a.torch_script,
                                      "--algo " + algo + " --steps " + std::to_string(std::max(5, a.steps / 2)) +
                                          " --warmup 3 --threads " + th_list + (a.bf16 ? "" : " --no-bf16") +
                                          " --settings '" + r.settings_json + "'");
  if (tj.is_null()) return j;
  for (auto it = tj.begin(); it != tj.end(); ++it) j[it.key()] = it.value();
  const double ratio = tj["torch_step_ms"].get<double>() / best;
  const double ratio32 = tj["torch_step_ms_fp32"].get<double>() / best32;
  j["speedup_vs_torch"] = ratio;
  j["speedup_vs_torch_fp32"] = ratio32;
  std::printf("speed-up over PyTorch (%s): %.2fx, best setting of each; %.2fx, float32 on both sides\n", algo.c_str(),
              ratio, ratio32);
  return j;
}

int run_bench_train(const BenchTrainArgs& a) {
  if (a.steps <= 0) throw UserError("--steps must be positive, got " + std::to_string(a.steps));
  if (!fs::exists(a.config)) throw UserError("--config " + a.config + ": no such file");
  if (a.torch && !fs::exists(a.torch_script))
    throw UserError("--torch-script " + a.torch_script + ": no such file (or pass --no-torch)");
  const std::vector<int> threads = parse_threads(a.threads);
  if (!a.f32_kernel.empty()) {
    try {
      rcfd::set_f32_kernel(rcfd::parse_f32_kernel(a.f32_kernel));
    } catch (const std::invalid_argument& e) {
      throw UserError(std::string("--f32-kernel: ") + e.what());
    }
  }
  std::vector<std::string> algos;
  if (a.algo == "all") {
    algos = rcfd::algorithm_names();
  } else {
    std::stringstream list(a.algo);
    for (std::string name; std::getline(list, name, ',');) {
      try {
        rcfd::find_algorithm(name);
      } catch (const std::invalid_argument& e) {
        throw UserError(std::string("--algo: ") + e.what());
      }
      algos.push_back(name);
    }
    if (algos.empty()) throw UserError("--algo: expected an algorithm, a comma-separated list or all");
  }
  std::printf("products: fp32 on %s; bf16 kernel: %s\n", rcfd::matmul_kernel_description().c_str(),
              rcfd::bf16_kernel_name(rcfd::bf16_kernel()));
  json j = {{"algos", json::object()},
            {"bf16_kernel", rcfd::bf16_kernel_name(rcfd::bf16_kernel())},
            {"f32_kernel", rcfd::matmul_kernel_name()}};
  for (const auto& algo : algos) j["algos"][algo] = bench_train_one(a, algo, threads);
  // the training-speed goal for RCFD: its step at most 1.5x IQL's, float32, per thread count
  if (j["algos"].contains("rcfd") && j["algos"].contains("iql")) {
    const json &r = j["algos"]["rcfd"]["step_ms_by_threads"], &q = j["algos"]["iql"]["step_ms_by_threads"];
    json ratio = json::object();
    std::string line;
    for (const auto& [t, ms] : r.items())
      if (q.contains(t) && q[t].get<double>() > 0) {
        ratio[t] = ms.get<double>() / q[t].get<double>();
        char buf[64];
        std::snprintf(buf, sizeof buf, "%s%s thread(s) %.2fx", line.empty() ? "" : ", ", t.c_str(),
                      ratio[t].get<double>());
        line += buf;
      }
    std::printf("rcfd step / iql step, fp32: %s (goal: at most 1.5x)\n", line.c_str());
    j["rcfd_over_iql"] = ratio;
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

// a random-policy hopper log of n transitions
rcfd::Dataset random_hopper_log(rcfd::MujocoEnv& env, int n) {
  rcfd::Dataset d;
  d.info.env = env.name();
  d.info.observation_names = env.obs_names();
  d.info.action_names = env.act_names();
  auto policy = rcfd::random_policy(env.act_dim(), 0);
  rcfd::VecD obs = env.reset(0), next(env.obs_dim()), act;
  uint32_t ep = 0, st = 0;
  for (int i = 0; i < n; ++i) {
    policy(obs, act);
    const auto s = env.step(act, next);
    d.push(obs.cast<float>(), act.cast<float>(), static_cast<float>(s.reward), next.cast<float>(), s.terminated,
           s.truncated, ep, st++);
    obs = next;
    if (s.terminated || s.truncated) {
      obs = env.reset(++ep);
      st = 0;
    }
  }
  d.shrink();
  return d;
}

// bag read throughput: a random-policy hopper log written with each compression, read back
void bench_bag_throughput(int transitions, json& j) {
  rcfd::MujocoEnv env("hopper");
  const rcfd::Dataset d = random_hopper_log(env, transitions);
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
                c.c_str(), transitions, mb, transitions / w, transitions / rd, mb / rd);
    j["bag"][c] = {{"mb", mb}, {"write_per_s", transitions / w}, {"read_per_s", transitions / rd}};
  }
  fs::remove_all(dir);
}

int run_bench_env(const BenchEnvArgs& a) {
  if (a.steps <= 0 || a.sac_updates < 0 || a.bag_transitions <= 0)
    throw UserError("--steps and --bag-transitions must be positive");
  std::vector<std::string> envs = a.env == "all" ? rcfd::MujocoEnv::names() : std::vector<std::string>{a.env};
  json j;
  for (const auto& e : envs) {
    const rcfd::EnvBenchResult r = rcfd::bench_env(e, a.steps, a.sac_updates);
    std::printf(
        "%-12s env %8.0f steps/s | bare mj_step loop %8.0f steps/s | wrapper overhead %5.1f %% | SAC %6.1f updates/s\n",
        r.env.c_str(), r.env_steps_per_s, r.bare_steps_per_s, 100 * r.wrapper_overhead, r.sac_updates_per_s);
    j["envs"][r.env] = {{"env_steps_per_s", r.env_steps_per_s},
                        {"bare_steps_per_s", r.bare_steps_per_s},
                        {"wrapper_overhead", r.wrapper_overhead},
                        {"sac_updates_per_s", r.sac_updates_per_s}};
  }
  bench_bag_throughput(a.bag_transitions, j);
  if (a.json) std::cout << j.dump() << std::endl;
  return 0;
}

// ---- rcfd bench runtime ----
struct BenchRuntimeArgs {
  std::string model, bag;
  int passes = 5, max_obs = 5000;
  bool json = false;
};

int run_bench_runtime(const BenchRuntimeArgs& a) {
  if (!fs::exists(a.model)) throw UserError("--model " + a.model + ": no such file");
  if (a.passes < 1) throw UserError("--passes must be positive");
  const rcfd::RcfdRuntime rt(a.model);
  const std::string bag = a.bag.empty() ? "bags/" + rt.meta().env + "-medium-replay.bag" : a.bag;
  if (!fs::exists(bag)) throw UserError("--bag " + bag + ": no such file");
  const rcfd::Dataset d = read_valid_bag(bag);
  require_model_channels(d, bag, rt);
  const Eigen::Index n = std::min<Eigen::Index>(d.size(), a.max_obs);
  const auto prev = rcfd::previous_index(d);
  std::vector<uint8_t> starts(static_cast<size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) starts[static_cast<size_t>(i)] = prev[static_cast<size_t>(i)] < 0;
  std::fprintf(stderr, "[bench] RCFD runtime on %lld observations of %s, %d passes\n", static_cast<long long>(n),
               bag.c_str(), a.passes);
  const auto r = rcfd::bench_runtime(rt, d.obs.leftCols(n), d.act.leftCols(n), starts, a.passes);
  std::printf(
      "runtime step (diagnose, repair, disentangle, act): p50 %.2f us, p99 %.2f us, mean %.2f us, max %.1f us over %zu "
      "calls\n",
      r.p50_us, r.p99_us, r.mean_us, r.max_us, r.calls);
  std::printf("baseline (encoder + policy only):                  p50 %.2f us, p99 %.2f us\n", r.policy_p50_us,
              r.policy_p99_us);
  std::printf("calls that flagged a channel: %.2f %%\n", 100.0 * r.flagged_fraction);
  if (a.json) {
    json j = {{"model", a.model},
              {"bag", bag},
              {"calls", r.calls},
              {"runtime_p50_us", r.p50_us},
              {"runtime_p99_us", r.p99_us},
              {"runtime_mean_us", r.mean_us},
              {"runtime_max_us", r.max_us},
              {"policy_p50_us", r.policy_p50_us},
              {"policy_p99_us", r.policy_p99_us},
              {"flagged_fraction", r.flagged_fraction}};
    std::cout << j.dump() << std::endl;
  }
  return 0;
}

void add_bench_engine(CLI::App* bench, Commands& commands) {
  auto a = std::make_shared<BenchEngineArgs>();
  auto* cmd = bench->add_subcommand("engine", "IQL update step and policy inference vs PyTorch on the CPU");
  cmd->add_option("--steps", a->steps, "timed IQL steps per thread setting")->capture_default_str();
  cmd->add_flag("!--no-torch", a->torch, "skip the PyTorch reference");
  cmd->add_option("--torch-script", a->torch_script, "PyTorch reference script")->capture_default_str();
  cmd->add_option("--python", a->python, "Python interpreter with torch")->capture_default_str();
  cmd->add_flag("!--no-bf16", a->bf16,
                "time float32 products only (by default bf16 products too, on AMX or AVX512-BF16)");
  add_json_flag(cmd, a->json);
  commands.push_back({cmd, [a](const std::string&) { return run_bench_engine(*a); }});
}

void add_bench_train(CLI::App* bench, Commands& commands) {
  auto a = std::make_shared<BenchTrainArgs>();
  auto* cmd = bench->add_subcommand(
      "train", "every algorithm's update step vs the machine's matrix-product rate and vs PyTorch on the CPU");
  cmd->add_option("--algo", a->algo,
                  "an algorithm (bc, iql, riql, cql, edac, rcfd, dt, rdt), a comma-separated list, or all; with iql "
                  "and rcfd both, RCFD's step over IQL's is printed too")
      ->capture_default_str();
  cmd->add_option("--config", a->config, "training config whose settings the step uses")->capture_default_str();
  cmd->add_option("--steps", a->steps, "timed update steps per setting (PyTorch: half as many)")->capture_default_str();
  cmd->add_option("--threads", a->threads, "thread counts to time, comma-separated")->capture_default_str();
  cmd->add_flag("!--no-torch", a->torch, "skip the PyTorch reference");
  cmd->add_option("--torch-script", a->torch_script, "PyTorch reference script")->capture_default_str();
  cmd->add_option("--python", a->python, "Python interpreter with torch")->capture_default_str();
  cmd->add_flag("!--no-bf16", a->bf16, "time float32 products only (by default bf16 too, where the CPU has a kernel)");
  cmd->add_option("--f32-kernel", a->f32_kernel,
                  "float32 products on avx512, avx2-fma or eigen (default: the best the CPU offers)");
  add_json_flag(cmd, a->json);
  commands.push_back({cmd, [a](const std::string&) { return run_bench_train(*a); }});
}

void add_bench_runtime(CLI::App* bench, Commands& commands) {
  auto a = std::make_shared<BenchRuntimeArgs>();
  auto* cmd =
      bench->add_subcommand("runtime", "RCFD runtime step (diagnose, repair, disentangle, act) vs the policy alone");
  cmd->add_option("--model", a->model, "RCFD model bundle (rcfd train --algo rcfd)")->required();
  cmd->add_option("--bag", a->bag,
                  "transition bag whose observations are replayed (default bags/<env>-medium-replay.bag)");
  cmd->add_option("--passes", a->passes, "timed passes over the observations")->capture_default_str();
  cmd->add_option("--max-obs", a->max_obs, "observations taken from the bag")->capture_default_str();
  add_json_flag(cmd, a->json);
  commands.push_back({cmd, [a](const std::string&) { return run_bench_runtime(*a); }});
}

void add_bench_env(CLI::App* bench, Commands& commands) {
  auto a = std::make_shared<BenchEnvArgs>();
  auto* cmd = bench->add_subcommand("env", "environment steps vs a bare mj_step loop, SAC updates, bag throughput");
  cmd->add_option("--env", a->env, "hopper, walker2d, halfcheetah or all")->capture_default_str();
  cmd->add_option("--steps", a->steps, "control steps timed per loop")->capture_default_str();
  cmd->add_option("--sac-updates", a->sac_updates, "SAC updates timed (0 skips)")->capture_default_str();
  cmd->add_option("--bag-transitions", a->bag_transitions, "transitions in the bag throughput test")
      ->capture_default_str();
  add_json_flag(cmd, a->json);
  commands.push_back({cmd, [a](const std::string&) { return run_bench_env(*a); }});
}

}  // namespace

void add_bench(CLI::App& app, Commands& commands) {
  auto* bench = app.add_subcommand("bench", "performance benchmarks, each against a baseline measured in the same run");
  bench->require_subcommand(1);
  add_bench_engine(bench, commands);
  add_bench_train(bench, commands);
  add_bench_runtime(bench, commands);
  add_bench_env(bench, commands);
}

}  // namespace rcfd_cli
