// rcfd_core: policy evaluation.
#include "rcfd_core/env/eval.h"

#include <cmath>
#include <memory>

namespace rcfd {

EvalResult evaluate(MujocoEnv& env, const PolicyFn& policy, int episodes, uint64_t seed,
                    const std::function<void(int, const EpisodeResult&)>& progress,
                    const std::function<void(double)>& reward_seen) {
  if (episodes <= 0) throw std::invalid_argument("evaluate: episodes must be positive");
  EvalResult r;
  Rng seeds(seed);
  VecD obs, next(env.obs_dim()), act(env.act_dim());
  const int warnings_before = env.warning_count();
  for (int e = 0; e < episodes; ++e) {
    obs = env.reset(seeds.next());
    EpisodeResult ep;
    for (;;) {
      policy(obs, act);
      const StepResult s = env.step(act, next);
      ep.ret += s.reward;
      if (reward_seen) reward_seen(s.reward);
      ++ep.length;
      obs = next;
      if (s.terminated || s.truncated) {
        ep.terminated = s.terminated;
        break;
      }
    }
    r.episodes.push_back(ep);
    if (progress) progress(e + 1, ep);
  }
  double sum = 0, sq = 0, len = 0;
  for (const auto& ep : r.episodes) {
    sum += ep.ret;
    sq += ep.ret * ep.ret;
    len += ep.length;
  }
  const double n = episodes;
  r.mean_return = sum / n;
  r.std_return = std::sqrt(std::max(0.0, sq / n - r.mean_return * r.mean_return));
  r.mean_normalized = env.normalized_score(r.mean_return);
  r.std_normalized = 100.0 * r.std_return / (env.reference_scores().expert - env.reference_scores().random);
  r.mean_length = len / n;
  r.warnings = env.warning_count() - warnings_before;
  return r;
}

PolicyFn random_policy(int act_dim, uint64_t seed) {
  auto rng = std::make_shared<Rng>(seed);
  return [rng, act_dim](const VecD&, VecD& a) {
    a.resize(act_dim);
    for (int i = 0; i < act_dim; ++i) a(i) = rng->uniform(-1.0, 1.0);
  };
}

}  // namespace rcfd
