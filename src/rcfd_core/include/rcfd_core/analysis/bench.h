// rcfd_core: engine benchmarks (run by `rcfd bench engine`). Timings, never tests.
#pragma once

#include <map>
#include <string>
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

struct TrainBenchOptions {
  std::string algo = "iql";  // a name of the registry (pipeline/registry.h)
  std::string config;        // a training config (load_train_options); empty: the built-in defaults
  int obs_dim = 11;          // Hopper
  int act_dim = 3;
  int warmup_steps = 5;
  int steps = 50;  // timed steps per setting
  int blocks = 5;  // the step time is the median over blocks of steps
  std::vector<int> threads = {1, 2};
  bool bf16 = true;  // also time the step with bf16 products (where a bf16 kernel exists)
  uint64_t seed = 0;
};

struct TrainBenchResult {
  std::string algo;
  int batch = 0;
  double step_gflop = 0;                   // matrix-product work of one update, counted (GFLOP)
  std::map<int, double> step_ms;           // float32 products, by threads
  std::map<int, double> step_ms_bf16;      // bf16 products, by threads (empty where not timed)
  std::map<int, double> sgemm_gflops;      // Eigen's float32 256^3 product, by threads, in the same run
  std::map<int, double> bf16_gemm_gflops;  // the bf16 kernel's 256^3 product, by threads
  std::string bf16_kernel;                 // "none" where the CPU has none
  /// the algorithm's settings as a JSON object (sizes, ensembles, sampled actions, learning rates)
  /// for bench/torch_train_step.py --settings, so that the reference does the same work
  std::string settings_json;
};

/// One algorithm's update step as `rcfd train` runs it (the registry's algorithm with the config's
/// settings, batches drawn from a random log of the given sizes), on each thread count and
/// precision, with its product FLOPs counted on an untimed step and the machine's own product
/// rates measured in the same run. RCFD is timed without its GCAN (the policy stage of its staged
/// schedule, which is all of its training after the GCAN's steps).
TrainBenchResult bench_train(const TrainBenchOptions& opt);

/// The best rate of C = A B for 256 x 256 float matrices over a few repetitions: Eigen's float32
/// product on `threads` threads, or (bf16) the bf16 kernel in use, one product per thread.
double gemm_rate_gflops(int threads, bool bf16);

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
