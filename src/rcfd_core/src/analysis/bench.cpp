// rcfd_core: engine benchmarks.
#include "rcfd_core/analysis/bench.h"

#include <mujoco/mujoco.h>

#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <nlohmann/json.hpp>
#include <vector>

#include "rcfd_core/algorithms/sac.h"
#include "rcfd_core/env/eval.h"
#include "rcfd_core/pipeline/registry.h"
#include "rcfd_core/pipeline/train.h"
#include "rcfd_core/rcfd/runtime.h"

namespace rcfd {

namespace {
double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// the median over `blocks` blocks of `steps` calls of f, in ms per call
template <typename F>
double median_block_ms(int steps, int blocks, F&& f) {
  blocks = std::max(1, std::min(blocks, steps));
  std::vector<double> block_ms;
  for (int k = 0; k < blocks; ++k) {
    const int n = steps / blocks + (k < steps % blocks ? 1 : 0);
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < n; ++i) f();
    block_ms.push_back(seconds_since(t0) * 1e3 / n);
  }
  std::sort(block_ms.begin(), block_ms.end());
  return blocks % 2 ? block_ms[blocks / 2] : 0.5 * (block_ms[blocks / 2 - 1] + block_ms[blocks / 2]);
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
  return N * fwd(q)                                                                    // Q target
         + fwd(v)                                                                      // V(s')
         + fwd(v) + bwd(v)                                                             // V(s)
         + N * (fwd(q) + bwd(q))                                                       // Q(s, a)
         + fwd(pi) + bwd(pi);                                                          // actor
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
  const MatmulPrecision saved_precision = matmul_precision();
  std::vector<MatmulPrecision> precisions = {MatmulPrecision::kFloat32};
  if (opt.bf16 && best_bf16_kernel() != Bf16Kernel::kNone) precisions.push_back(MatmulPrecision::kBf16);
  double best = 1e300;
  r.iql_step_ms_fp32 = 1e300;
  for (MatmulPrecision p : precisions) {
    set_matmul_precision(p);
    for (int th : opt.threads) {
      Eigen::setNbThreads(th);
      Iql iql(cfg, opt.seed);
      for (int i = 0; i < opt.warmup_steps; ++i) iql.update(b);
      // the median over blocks of steps: one slow stretch of this shared VM does not decide
      const double ms = median_block_ms(opt.steps, opt.blocks, [&] { iql.update(b); });
      (p == MatmulPrecision::kBf16 ? r.iql_step_ms_bf16_by_threads : r.iql_step_ms_by_threads)[th] = ms;
      if (p == MatmulPrecision::kFloat32) r.iql_step_ms_fp32 = std::min(r.iql_step_ms_fp32, ms);
      if (ms < best) {
        best = ms;
        r.best_threads = th;
        r.best_precision = p;
      }
    }
  }
  set_matmul_precision(saved_precision);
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

namespace {
// a random log of the given sizes (episodes of 1,000 steps) to draw batches from
Dataset random_log(int obs_dim, int act_dim, int n, uint64_t seed) {
  Rng rng(seed);
  Dataset d;
  VecF o(obs_dim), a(act_dim), o2(obs_dim);
  for (int i = 0; i < n; ++i) {
    rng.fill_normal(o);
    rng.fill_uniform(a, -1, 1);
    rng.fill_normal(o2);
    d.push(o, a, static_cast<float>(rng.uniform()), o2, rng.uniform() < 0.001, i % 1000 == 999,
           static_cast<uint32_t>(i / 1000), static_cast<uint32_t>(i % 1000));
  }
  d.shrink();
  return d;
}

// the settings bench/torch_train_step.py needs to do the same work as the algorithm
std::string torch_settings(const TrainOptions& o, int obs_dim, int act_dim) {
  nlohmann::json j = {{"obs", obs_dim}, {"act", act_dim}, {"batch", o.batch}};
  auto iql = [&](const IqlConfig& c) {
    j.update({{"hidden", c.hidden},
              {"lr", c.lr},
              {"gamma", c.gamma},
              {"tau", c.tau},
              {"num_critics", c.num_critics},
              {"expectile", c.expectile},
              {"beta", c.beta},
              {"max_weight", c.max_weight},
              {"quantile", c.quantile},
              {"huber_sigma", c.huber_sigma},
              {"clip_target", c.clip_target}});
  };
  if (o.algo == "bc") {
    j.update({{"hidden", o.bc.hidden}, {"lr", o.bc.lr}});
  } else if (o.algo == "iql" || o.algo == "riql") {
    iql(o.iql);
  } else if (o.algo == "cql") {
    const CqlConfig& c = o.cql;
    j.update({{"hidden", c.hidden},
              {"gamma", c.gamma},
              {"tau", c.tau},
              {"critic_lr", c.critic_lr},
              {"actor_lr", c.actor_lr},
              {"alpha_lr", c.alpha_lr},
              {"cql_alpha", c.cql_alpha},
              {"n_actions", c.n_actions},
              {"temperature", c.temperature}});
  } else if (o.algo == "edac") {
    const EdacConfig& c = o.edac;
    j.update({{"hidden", c.hidden},
              {"gamma", c.gamma},
              {"tau", c.tau},
              {"lr", c.lr},
              {"num_critics", c.num_critics},
              {"eta", c.eta}});
  } else if (o.algo == "rcfd") {
    const RcfdConfig& c = o.rcfd;
    iql(c.iql);
    j.update({{"latent", c.latent},
              {"encoder_hidden", c.encoder_hidden},
              {"decoder_hidden", c.decoder_hidden},
              {"actor_hidden", c.actor_hidden},
              {"rep_lr", c.lr},
              {"kl_weight", c.kl_weight},
              {"lambda_vae", c.lambda_vae},
              {"lambda_cause", c.perturbation ? c.lambda_cause : 0.0},
              {"lambda_contrastive", c.perturbation ? c.lambda_contrastive : 0.0},
              {"intervention_prob", c.perturbation ? c.intervention_prob : 0.0},
              {"intervention_noise", c.intervention_noise},
              {"temperature", c.temperature}});
  } else if (o.algo == "dt" || o.algo == "rdt") {
    const DtConfig& c = o.dt;
    j.update({{"embed", c.net.embed},
              {"layers", c.net.layers},
              {"heads", c.net.heads},
              {"context", c.net.context},
              {"max_steps", c.net.max_steps},
              {"embedding_dropout", c.net.embedding_dropout},
              {"residual_dropout", c.net.residual_dropout},
              {"prediction_dropout", c.net.prediction_dropout},
              {"reward_head", c.net.reward_head},
              {"lr", c.lr},
              {"weight_decay", c.weight_decay},
              {"clip_grad", c.clip_grad},
              {"action_weight_coef", c.action_weight_coef},
              {"reward_weight_coef", c.reward_weight_coef},
              {"reward_loss", c.reward_loss}});
  }
  return j.dump();
}
}  // namespace

double gemm_rate_gflops(int threads, bool bf16) {
  constexpr int n = 256, reps = 20;
  Rng rng(1);
  MatF A(n, n), B(n, n);
  rng.fill_normal(A);
  rng.fill_normal(B);
  const double flop = 2.0 * n * n * n;
  double best = 1e300;
  if (!bf16) {
    const int saved = Eigen::nbThreads();
    Eigen::setNbThreads(threads);
    MatF C(n, n);
    for (int round = 0; round < 5; ++round) {
      const auto t0 = std::chrono::steady_clock::now();
      for (int r = 0; r < reps; ++r) C.noalias() = A * B;
      best = std::min(best, seconds_since(t0) / reps);
    }
    Eigen::setNbThreads(saved);
    if (!C.allFinite()) return 0;
    return flop / best / 1e9;
  }
  if (bf16_kernel() == Bf16Kernel::kNone) return 0;
  // one single-threaded product per thread at once: the kernel's own rate on each core
  const int saved = Eigen::nbThreads();
  Eigen::setNbThreads(1);
  std::vector<MatF> C(static_cast<size_t>(threads), MatF(n, n));
  prepare_gemm_threads(threads);
  for (int round = 0; round < 5; ++round) {
    const auto t0 = std::chrono::steady_clock::now();
#pragma omp parallel for num_threads(threads) schedule(static, 1)
    for (int t = 0; t < threads; ++t)
      for (int r = 0; r < reps; ++r)
        gemm_bf16(false, false, n, n, n, A.data(), n, B.data(), n, C[static_cast<size_t>(t)].data(), n, false);
    best = std::min(best, seconds_since(t0) / reps);
  }
  Eigen::setNbThreads(saved);
  return threads * flop / best / 1e9;
}

TrainBenchResult bench_train(const TrainBenchOptions& opt) {
  TrainOptions o;
  if (opt.config.empty()) {
    o.algo = opt.algo;
    find_algorithm(opt.algo).defaults(o);
  } else {
    o = load_train_options(opt.config, opt.algo);
  }
  o.steps = 1000000;  // schedules as in a long run
  o.seed = opt.seed;
  o.rcfd.gcan = false;
  const Dataset log = random_log(opt.obs_dim, opt.act_dim, 20000, opt.seed);
  TrainBenchResult r;
  r.algo = opt.algo;
  r.batch = o.batch;
  r.bf16_kernel = bf16_kernel_name(bf16_kernel());
  r.settings_json = torch_settings(o, opt.obs_dim, opt.act_dim);
  // a few batches, drawn once (drawing is not part of the update)
  Rng rng(opt.seed + 1);
  std::vector<Batch> batches(4);
  for (Batch& b : batches) {
    b.resize(opt.obs_dim, opt.act_dim, o.batch);
    sample_batch(log.obs, log.next_obs, log, rng, b);
  }
  const int saved_threads = Eigen::nbThreads();
  const MatmulPrecision saved_precision = matmul_precision();
  std::vector<MatmulPrecision> precisions = {MatmulPrecision::kFloat32};
  if (opt.bf16 && bf16_kernel() != Bf16Kernel::kNone) precisions.push_back(MatmulPrecision::kBf16);
  for (MatmulPrecision p : precisions) {
    set_matmul_precision(p);
    for (int th : opt.threads) {
      Eigen::setNbThreads(th);
      TrainResult unused;
      AlgorithmSetup setup = find_algorithm(opt.algo).make(log, o, unused);
      OfflineAlgorithm& algo = *setup.algo;
      size_t k = 0;
      for (int i = 0; i < opt.warmup_steps; ++i) algo.update(batches[k++ % batches.size()]);
      if (r.step_gflop == 0) {  // one counted, untimed step
        reset_counted_product_flops();
        set_product_flop_counting(true);
        algo.update(batches[k++ % batches.size()]);
        set_product_flop_counting(false);
        r.step_gflop = static_cast<double>(counted_product_flops()) / 1e9;
      }
      const double ms = median_block_ms(opt.steps, opt.blocks, [&] { algo.update(batches[k++ % batches.size()]); });
      (p == MatmulPrecision::kBf16 ? r.step_ms_bf16 : r.step_ms)[th] = ms;
    }
  }
  set_matmul_precision(saved_precision);
  Eigen::setNbThreads(saved_threads);
  for (int th : opt.threads) {
    r.sgemm_gflops[th] = gemm_rate_gflops(th, false);
    if (precisions.size() > 1) r.bf16_gemm_gflops[th] = gemm_rate_gflops(th, true);
  }
  return r;
}

EnvBenchResult bench_env(const std::string& name, int steps, int sac_updates, uint64_t seed) {
  EnvBenchResult r;
  MujocoEnv env(name);
  r.env = env.name();
  const int frame_skip = static_cast<int>(std::lround(env.dt() / env.model()->opt.timestep));
  // the same random actions for both loops
  Rng rng(seed);
  MatD actions(env.act_dim(), steps);
  rng.fill_uniform(actions, -1, 1);
  // wrapper: reset on termination, as a data collector would; remember each reset state
  struct Reset {
    int t;
    VecD qpos, qvel;
  };
  std::vector<Reset> resets;
  resets.reserve(static_cast<size_t>(steps));
  VecD next(env.obs_dim());
  env.reset(seed);
  const VecD qpos0 = env.qpos(), qvel0 = env.qvel();
  mjModel* m = mj_copyModel(nullptr, env.model());
  mjData* d = mj_makeData(m);
  auto set_state = [&](const VecD& q, const VecD& v) {
    mj_resetData(m, d);
    for (int i = 0; i < m->nq; ++i) d->qpos[i] = q(i);
    for (int i = 0; i < m->nv; ++i) d->qvel[i] = v(i);
    mj_forward(m, d);
  };
  // three alternating rounds of both loops, the best of each counts (robust to a busy machine)
  for (int round = 0; round < 3; ++round) {
    resets.clear();
    env.reset(seed);
    auto t0 = std::chrono::steady_clock::now();
    for (int t = 0; t < steps; ++t) {
      const StepResult s = env.step(actions.col(t), next);
      if (s.terminated || s.truncated) {
        env.reset(seed + static_cast<uint64_t>(t));
        resets.push_back({t, env.qpos(), env.qvel()});
      }
    }
    r.env_steps_per_s = std::max(r.env_steps_per_s, steps / seconds_since(t0));
    const VecD final_qpos = env.qpos();
    // bare loop on the copied model: ctrl, frame_skip x mj_step, and the same resets
    set_state(qpos0, qvel0);
    size_t next_reset = 0;
    t0 = std::chrono::steady_clock::now();
    for (int t = 0; t < steps; ++t) {
      for (int a = 0; a < m->nu; ++a) d->ctrl[a] = actions(a, t);
      for (int k = 0; k < frame_skip; ++k) mj_step(m, d);
      if (next_reset < resets.size() && resets[next_reset].t == t) {
        set_state(resets[next_reset].qpos, resets[next_reset].qvel);
        ++next_reset;
      }
    }
    r.bare_steps_per_s = std::max(r.bare_steps_per_s, steps / seconds_since(t0));
    // both loops simulated the same trajectory
    for (int i = 0; i < m->nq; ++i)
      if (d->qpos[i] != final_qpos(i)) throw std::logic_error("bench_env: the bare loop diverged from the wrapper");
  }
  mj_deleteData(d);
  mj_deleteModel(m);
  r.wrapper_overhead = r.bare_steps_per_s / r.env_steps_per_s - 1.0;
  if (sac_updates > 0) {
    SacConfig sc;
    sc.obs_dim = env.obs_dim();
    sc.act_dim = env.act_dim();
    Sac sac(sc, seed);
    Batch b;
    b.obs.resize(sc.obs_dim, 256);
    b.next_obs.resize(sc.obs_dim, 256);
    b.act.resize(sc.act_dim, 256);
    b.rew.resize(1, 256);
    b.done = MatF::Zero(1, 256);
    rng.fill_normal(b.obs);
    rng.fill_normal(b.next_obs);
    rng.fill_uniform(b.act, -1, 1);
    rng.fill_normal(b.rew);
    for (int i = 0; i < 5; ++i) sac.update(b);
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < sac_updates; ++i) sac.update(b);
    r.sac_updates_per_s = sac_updates / seconds_since(t0);
  }
  return r;
}

RuntimeBenchResult bench_runtime(const RcfdRuntime& rt, const MatF& obs, const MatF& act,
                                 const std::vector<uint8_t>& reset_at, int passes) {
  using clk = std::chrono::steady_clock;
  RuntimeBenchResult r;
  if (obs.cols() == 0 || passes < 1) return r;
  auto st = rt.make_state();
  auto out = rt.make_output();
  VecF o(obs.rows()), c(out.causal.size()), a(out.action.size()), norm(obs.rows());
  std::vector<double> t_rt, t_pol;
  t_rt.reserve(static_cast<size_t>(obs.cols()) * passes);
  t_pol.reserve(static_cast<size_t>(obs.cols()) * passes);
  size_t flagged = 0;
  const auto& m = rt.meta();
  for (int pass = 0; pass <= passes; ++pass) {
    rt.reset(st);
    for (Eigen::Index i = 0; i < obs.cols(); ++i) {
      if (static_cast<size_t>(i) < reset_at.size() && reset_at[static_cast<size_t>(i)]) rt.reset(st);
      o = obs.col(i);
      const auto t0 = clk::now();
      rt.step(st, o, out);
      const auto t1 = clk::now();
      norm = ((o - m.obs_mean).array() / m.obs_std.array()).matrix();
      if (rt.disentangled()) rt.vae().causal_features(norm, c);
      rt.act_on_features(rt.disentangled() ? c : norm, a);
      const auto t2 = clk::now();
      rt.set_last_action(st, act.col(i));
      if (pass == 0) continue;  // warm-up
      t_rt.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
      t_pol.push_back(std::chrono::duration<double, std::micro>(t2 - t1).count());
      flagged += out.flagged > 0;
    }
  }
  auto pct = [](std::vector<double> v, double q) {
    std::sort(v.begin(), v.end());
    return v[static_cast<size_t>(q * static_cast<double>(v.size() - 1))];
  };
  r.calls = t_rt.size();
  r.p50_us = pct(t_rt, 0.5);
  r.p99_us = pct(t_rt, 0.99);
  r.max_us = pct(t_rt, 1.0);
  double sum = 0;
  for (double x : t_rt) sum += x;
  r.mean_us = sum / static_cast<double>(t_rt.size());
  r.policy_p50_us = pct(t_pol, 0.5);
  r.policy_p99_us = pct(t_pol, 0.99);
  r.flagged_fraction = static_cast<double>(flagged) / static_cast<double>(r.calls);
  return r;
}

}  // namespace rcfd
