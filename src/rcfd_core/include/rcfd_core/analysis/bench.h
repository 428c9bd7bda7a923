// rcfd_core: engine benchmarks (run by `rcfd bench engine`). Timings, never tests.
#pragma once

#include <map>
#include <vector>

#include "rcfd_core/algorithms/iql.h"
#include "rcfd_core/autodiff/gemm.h"

namespace rcfd {

struct EngineBenchOptions {
  int obs_dim = 11;  // Hopper
  int act_dim = 3;
  int hidden = 256;
  int batch = 256;
  int warmup_steps = 20;
  int steps = 200;
  int blocks = 5;  // the step time is the median over this many blocks of steps / blocks steps
  int infer_reps = 200000;
  std::vector<int> threads = {1, 2};
  bool bf16 = true;  // also time the step with bf16 products (where amx_bf16_available())
  uint64_t seed = 0;
};

struct EngineBenchResult {
  std::map<int, double> iql_step_ms_by_threads;       // float32 products
  std::map<int, double> iql_step_ms_bf16_by_threads;  // bf16 products (empty where not timed)
  int best_threads = 1;
  MatmulPrecision best_precision = MatmulPrecision::kFloat32;
  double iql_step_ms = 0;       // at best_threads and best_precision
  double iql_step_ms_fp32 = 0;  // best float32 setting
  double iql_step_gflop = 0;    // floating-point work of one step (matrix products), GFLOP
  double iql_step_gflops = 0;   // achieved GFLOP/s at best_threads
  double policy_infer_us = 0;   // one observation through the 11-256-256-3 actor
};

/// Multiply-add work of one IQL step's matrix products (forward 2*in*out*B per layer; backward
/// 2*in*out*B for dW plus the same for dx where the input needs a gradient).
double iql_step_flop(const IqlConfig& cfg, int batch);

EngineBenchResult bench_engine(const EngineBenchOptions& opt);

struct EnvBenchResult {
  std::string env;
  double env_steps_per_s = 0;    // MujocoEnv::step with random actions, resets included
  double bare_steps_per_s = 0;   // the same control steps as a bare loop of mj_step on the same model
  double wrapper_overhead = 0;   // bare / env - 1
  double sac_updates_per_s = 0;  // SAC update, batch 256, hidden 256x256
};

/// steps: control steps timed per loop; sac_updates: SAC updates timed (0 skips)
EnvBenchResult bench_env(const std::string& env, int steps, int sac_updates, uint64_t seed = 0);

class RcfdRuntime;

struct RuntimeBenchResult {
  size_t calls = 0;
  double p50_us = 0, p99_us = 0, mean_us = 0, max_us = 0;  // RcfdRuntime::step, per call
  double policy_p50_us = 0, policy_p99_us = 0;             // baseline: encoder + policy only
  double flagged_fraction = 0;                             // calls that flagged a channel
};

/// Times every call of the runtime over `obs` (one observation per column, in order; `reset_at`
/// lists the columns that start an episode), `passes` times over, after one warm-up pass. After
/// each call the logged action of that step (a column of `act`) becomes the runtime's last
/// action, as the command actually applied (untimed). The
/// baseline, timed the same way in the same run, is the causal-feature encoder and the policy
/// alone (what a runtime without diagnosis would do).
RuntimeBenchResult bench_runtime(const RcfdRuntime& rt, const MatF& obs, const MatF& act,
                                 const std::vector<uint8_t>& reset_at, int passes);

}  // namespace rcfd
