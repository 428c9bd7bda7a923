// Test fixture: writes a randomly initialised deterministic tanh policy bundle for a robot, with
// "rcfd" an RCFD bundle (untrained policy, GCAN trained briefly on random-policy episodes), or
// with "dt" a randomly initialised small Decision Transformer (context 5, conditioned on 300).
//   make_test_policy OUT.rcfd ROBOT [rcfd|dt]
#include <rcfd_core/algorithms/dt.h>
#include <rcfd_core/env/env.h>
#include <rcfd_core/env/eval.h>
#include <rcfd_core/pipeline/train.h>
#include <rcfd_core/rcfd/runtime.h>
#include <rcfd_core/serving/policy.h>

#include <cstdio>
#include <string>

namespace {
// the bundle metadata of a policy for env's channels, unnormalised
rcfd::PolicyMeta meta_of(const rcfd::MujocoEnv& env, const std::string& algo, const std::string& producer) {
  rcfd::PolicyMeta m;
  m.algo = algo;
  m.env = env.name();
  m.obs_names = env.obs_names();
  m.act_names = env.act_names();
  m.obs_mean = rcfd::VecF::Zero(env.obs_dim());
  m.obs_std = rcfd::VecF::Ones(env.obs_dim());
  m.producer = producer;
  return m;
}

int make_rcfd(const char* out, rcfd::MujocoEnv& env) {
  rcfd::Dataset d;
  d.info.env = env.name();
  d.info.observation_names = env.obs_names();
  d.info.action_names = env.act_names();
  auto pi = rcfd::random_policy(env.act_dim(), 3);
  rcfd::VecD o = env.reset(1), o2(env.obs_dim()), a;
  uint32_t ep = 0, st = 0;
  for (int i = 0; i < 3000; ++i) {
    pi(o, a);
    const auto s = env.step(a, o2);
    d.push(o.cast<float>(), a.cast<float>(), static_cast<float>(s.reward), o2.cast<float>(), s.terminated, s.truncated,
           ep, st++);
    o = o2;
    if (s.terminated || s.truncated) {
      o = env.reset(100 + ep++);
      st = 0;
    }
  }
  d.shrink();
  rcfd::VecF mean, sd;
  rcfd::obs_stats(d, mean, sd);
  rcfd::GcanConfig gc;
  gc.steps = 400;
  gc.batch = 64;
  const rcfd::Gcan g = rcfd::train_gcan(d, gc, 1);
  rcfd::RcfdConfig cfg;
  cfg.iql.obs_dim = env.obs_dim();
  cfg.iql.act_dim = env.act_dim();
  cfg.iql.hidden = {32, 32};
  rcfd::RcfdAlgorithm algo(cfg, 5);
  rcfd::PolicyMeta m = meta_of(env, "rcfd", "make_test_policy rcfd");
  m.obs_mean = mean;
  m.obs_std = sd;
  rcfd::save_rcfd_bundle(out, m, algo, &g);
  return 0;
}
int make_dt(const char* out, rcfd::MujocoEnv& env) {
  rcfd::DtConfig c;
  c.net.obs_dim = env.obs_dim();
  c.net.act_dim = env.act_dim();
  c.net.embed = 32;
  c.net.layers = 1;
  c.net.context = 5;
  c.target_return = 300;
  rcfd::DecisionTransformerNet net("dt", c.net);
  rcfd::Rng rng(13);
  net.init(rng);
  rcfd::ParamList p;
  net.collect(p);
  rcfd::make_dt_bundle(meta_of(env, "dt", "make_test_policy dt"), c, p).save(out);
  return 0;
}
}  // namespace

int main(int argc, char** argv) {
  const std::string kind = argc == 4 ? argv[3] : "";
  if (argc != 3 && !(argc == 4 && (kind == "rcfd" || kind == "dt"))) {
    std::fprintf(stderr, "usage: make_test_policy OUT.rcfd ROBOT [rcfd|dt]\n");
    return 2;
  }
  rcfd::MujocoEnv env(argv[2]);
  if (kind == "rcfd") return make_rcfd(argv[1], env);
  if (kind == "dt") return make_dt(argv[1], env);
  rcfd::Rng rng(11);
  rcfd::DeterministicTanhPolicy pi("actor", env.obs_dim(), env.act_dim(), {64, 64});
  pi.init(rng);
  rcfd::ParamList p;
  pi.collect(p);
  rcfd::PolicyMeta m = meta_of(env, "test", "make_test_policy");
  m.hidden = {64, 64};
  rcfd::save_policy_bundle(argv[1], m, p);
  return 0;
}
