// Test fixture: writes a randomly initialised deterministic tanh policy bundle for a robot.
//   make_test_policy OUT.rcfd ROBOT
#include <rcfd_core/env.h>
#include <rcfd_core/policy.h>

#include <cstdio>

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: make_test_policy OUT.rcfd ROBOT\n");
    return 2;
  }
  rcfd::MujocoEnv env(argv[2]);
  rcfd::Rng rng(11);
  rcfd::DeterministicTanhPolicy pi("actor", env.obs_dim(), env.act_dim(), {64, 64});
  pi.init(rng);
  rcfd::ParamList p;
  pi.collect(p);
  rcfd::PolicyMeta m;
  m.algo = "test";
  m.env = env.name();
  m.obs_names = env.obs_names();
  m.act_names = env.act_names();
  m.hidden = {64, 64};
  m.obs_mean = rcfd::VecF::Zero(env.obs_dim());
  m.obs_std = rcfd::VecF::Ones(env.obs_dim());
  m.producer = "make_test_policy";
  rcfd::save_policy_bundle(argv[1], m, p);
  return 0;
}
