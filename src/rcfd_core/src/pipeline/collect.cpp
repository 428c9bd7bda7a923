// rcfd_core: online SAC collection.
#include "rcfd_core/pipeline/collect.h"

#include <chrono>
#include <deque>
#include <numeric>

#include "rcfd_core/autodiff/seed.h"
#include "rcfd_core/env/eval.h"

namespace rcfd {

namespace {

// the deterministic policy's mean return
double evaluate_agent(MujocoEnv& eval_env, const Sac& sac, const CollectConfig& cfg) {
  const EvalResult er = evaluate(
      eval_env,
      [&](const VecD& x, VecD& y) {
        VecF xf = x.cast<float>(), yf(eval_env.act_dim());
        sac.act(xf, yf);
        y = yf.cast<double>();
      },
      cfg.eval_episodes, derive_seed(cfg.seed, SeedPurpose::kCollectEvaluation));
  return er.mean_return;
}

void describe(Dataset& D, const MujocoEnv& env, int64_t max_steps) {
  D.info.env = env.name();
  D.info.observation_names = env.obs_names();
  D.info.action_names = env.act_names();
  D.info.action_low.assign(static_cast<size_t>(env.act_dim()), -1.0f);
  D.info.action_high.assign(static_cast<size_t>(env.act_dim()), 1.0f);
  D.reset(env.obs_dim(), env.act_dim(), std::min<int64_t>(max_steps, 1 << 20));
}

}  // namespace

CollectResult collect_sac(const CollectConfig& cfg, const std::function<void(const CollectProgress&)>& progress) {
  if (cfg.max_steps <= 0) throw std::invalid_argument("collect: max_steps must be positive");
  if (cfg.batch <= 0) throw std::invalid_argument("collect: batch must be positive");
  if (!(cfg.updates_per_step > 0 && cfg.updates_per_step <= 64))
    throw std::invalid_argument("collect: updates_per_step must be in (0, 64], got " +
                                std::to_string(cfg.updates_per_step));
  if (!(cfg.sac.lr > 0) || !(cfg.sac.critic_lr >= 0) || !(cfg.sac.alpha_lr >= 0))
    throw std::invalid_argument("collect: SAC learning rates must be positive (critic_lr, alpha_lr: 0 = lr)");
  MujocoEnv env(cfg.env), eval_env(cfg.env);
  SacConfig sc = cfg.sac;
  sc.obs_dim = env.obs_dim();
  sc.act_dim = env.act_dim();
  CollectResult res;
  res.agent = std::make_unique<Sac>(sc, derive_seed(cfg.seed, SeedPurpose::kAlgorithm));
  Sac& sac = *res.agent;
  Dataset& D = res.data;
  describe(D, env, cfg.max_steps);
  Rng rng(derive_seed(cfg.seed, SeedPurpose::kCollectAgent));
  Rng episode_seeds(derive_seed(cfg.seed, SeedPurpose::kCollectEpisodes));

  VecD obs = env.reset(episode_seeds.next()), next(env.obs_dim()), act_d(env.act_dim());
  VecF o = obs.cast<float>(), a(env.act_dim()), o2(env.obs_dim());
  uint32_t ep = 0, st = 0;
  double ep_ret = 0, credit = 0;
  std::deque<double> recent;
  Batch b;
  b.resize(env.obs_dim(), env.act_dim(), cfg.batch);
  CollectProgress pg;
  pg.max_steps = cfg.max_steps;
  const auto t0 = std::chrono::steady_clock::now();
  auto last_report = t0;
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };

  for (int64_t t = 1; t <= cfg.max_steps; ++t) {
    // act: uniform random first, then the stochastic policy
    if (t <= cfg.start_steps) {
      for (int i = 0; i < env.act_dim(); ++i) a(i) = static_cast<float>(rng.uniform(-1.0, 1.0));
    } else {
      sac.sample_action(o, a);
    }
    act_d = a.cast<double>();
    const StepResult s = env.step(act_d, next);
    o2 = next.cast<float>();
    D.push(o, a, static_cast<float>(s.reward), o2, s.terminated, s.truncated, ep, st);
    ep_ret += s.reward;
    ++st;
    if (s.terminated || s.truncated) {
      recent.push_back(ep_ret);
      if (recent.size() > 10) recent.pop_front();
      ++ep;
      st = 0;
      ep_ret = 0;
      o = env.reset(episode_seeds.next()).cast<float>();
    } else {
      o = o2;
    }
    // updates_per_step gradient steps per environment step (a fraction carried over), each on a
    // uniform minibatch of everything seen so far
    if (t >= cfg.update_after) {
      credit += cfg.updates_per_step;
      for (; credit >= 1.0; credit -= 1.0) {
        sample_batch(D.obs, D.next_obs, D, rng, b);
        pg.losses = sac.update(b);
        ++res.updates;
      }
    }
    const bool eval_now = cfg.eval_every > 0 && t % cfg.eval_every == 0 && t > cfg.start_steps;
    if (eval_now) res.final_eval_return = pg.last_eval = evaluate_agent(eval_env, sac, cfg);
    const auto now = std::chrono::steady_clock::now();
    if (progress &&
        (eval_now || std::chrono::duration<double>(now - last_report).count() >= 1.0 || t == cfg.max_steps)) {
      last_report = now;
      pg.step = t;
      pg.episodes = ep;
      pg.recent_return = recent.empty() ? 0 : std::accumulate(recent.begin(), recent.end(), 0.0) / recent.size();
      pg.steps_per_s = t / std::max(1e-9, elapsed());
      pg.alpha = sac.alpha();
      progress(pg);
    }
    res.steps = t;
    if (cfg.stop && cfg.stop->load()) {
      res.interrupted = true;
      break;
    }
    if (eval_now && cfg.until_return > 0 && pg.last_eval >= cfg.until_return) {
      res.reached = true;
      break;
    }
  }
  D.shrink();
  res.seconds = elapsed();
  res.mujoco_warnings = env.warning_count() + eval_env.warning_count();
  return res;
}

}  // namespace rcfd
