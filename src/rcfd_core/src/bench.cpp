// rcfd_core: engine benchmarks.
#include "rcfd_core/bench.h"

#include <Eigen/Core>

#include <algorithm>
#include <chrono>

namespace rcfd {

namespace {
double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// sum over layers of in*out, and the same without the first layer
struct MlpWork {
  double all = 0, after_first = 0;
};
MlpWork mlp_work(int in, const std::vector<int>& hidden, int out) {
  MlpWork w;
  int prev = in;
  std::vector<int> sizes = hidden;
  sizes.push_back(out);
  for (size_t i = 0; i < sizes.size(); ++i) {
    w.all += static_cast<double>(prev) * sizes[i];
    if (i > 0) w.after_first += static_cast<double>(prev) * sizes[i];
    prev = sizes[i];
  }
  return w;
}
}  // namespace

double iql_step_flop(const IqlConfig& cfg, int batch) {
  const double B = batch, N = cfg.num_critics;
  const MlpWork q = mlp_work(cfg.obs_dim + cfg.act_dim, cfg.hidden, 1), v = mlp_work(cfg.obs_dim, cfg.hidden, 1),
                pi = mlp_work(cfg.obs_dim, cfg.hidden, cfg.act_dim);
  auto fwd = [&](const MlpWork& w) { return 2 * B * w.all; };
  auto bwd = [&](const MlpWork& w) { return 2 * B * w.all + 2 * B * w.after_first; };  // dW + dx (no dx at the input)
  return N * fwd(q)                // Q target
         + fwd(v)                  // V(s')
         + fwd(v) + bwd(v)         // V(s)
         + N * (fwd(q) + bwd(q))   // Q(s, a)
         + fwd(pi) + bwd(pi);      // actor
}

EngineBenchResult bench_engine(const EngineBenchOptions& opt) {
  IqlConfig cfg;
  cfg.obs_dim = opt.obs_dim;
  cfg.act_dim = opt.act_dim;
  cfg.hidden = {opt.hidden, opt.hidden};
  Rng rng(opt.seed);
  Batch b;
  b.obs.resize(opt.obs_dim, opt.batch);
  b.act.resize(opt.act_dim, opt.batch);
  b.next_obs.resize(opt.obs_dim, opt.batch);
  b.rew.resize(1, opt.batch);
  b.done.resize(1, opt.batch);
  rng.fill_normal(b.obs);
  rng.fill_uniform(b.act, -1, 1);
  rng.fill_normal(b.next_obs);
  rng.fill_normal(b.rew);
  for (int j = 0; j < opt.batch; ++j) b.done(0, j) = rng.uniform() < 0.01 ? 1.0f : 0.0f;

  EngineBenchResult r;
  r.iql_step_gflop = iql_step_flop(cfg, opt.batch) / 1e9;
  const int saved_threads = Eigen::nbThreads();
  double best = 1e300;
  for (int th : opt.threads) {
    Eigen::setNbThreads(th);
    Iql iql(cfg, opt.seed);
    for (int i = 0; i < opt.warmup_steps; ++i) iql.update(b);
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < opt.steps; ++i) iql.update(b);
    const double ms = seconds_since(t0) * 1e3 / opt.steps;
    r.iql_step_ms_by_threads[th] = ms;
    if (ms < best) {
      best = ms;
      r.best_threads = th;
    }
  }
  Eigen::setNbThreads(saved_threads);
  r.iql_step_ms = best;
  r.iql_step_gflops = r.iql_step_gflop / (best * 1e-3);

  // single-sample inference of the actor
  DeterministicTanhPolicy pi("actor", opt.obs_dim, opt.act_dim, {opt.hidden, opt.hidden});
  pi.init(rng);
  VecF obs = VecF::Random(opt.obs_dim), act(opt.act_dim);
  for (int i = 0; i < 1000; ++i) pi.act(obs, act);
  const auto t0 = std::chrono::steady_clock::now();
  float sink = 0;
  for (int i = 0; i < opt.infer_reps; ++i) {
    obs(0) = static_cast<float>(i & 7) * 0.01f;  // a fresh input each time
    pi.act(obs, act);
    sink += act(0);
  }
  r.policy_infer_us = seconds_since(t0) * 1e6 / opt.infer_reps;
  if (sink == 12345.678f) r.policy_infer_us += 0;  // keep the loop observable
  return r;
}

}  // namespace rcfd
