// MuJoCo environments: dimensions, names, masses, determinism, termination, reward terms and
// no MuJoCo warnings over long random rollouts.
#include <gtest/gtest.h>
#include <mujoco/mujoco.h>
#include <rcfd_core/env/eval.h>

#include <cmath>

using namespace rcfd;

namespace {
double total_mass(const MujocoEnv& env) {
  double m = 0;
  for (int b = 0; b < env.model()->nbody; ++b) m += env.model()->body_mass[b];
  return m;
}
}  // namespace

TEST(Env, DimensionsNamesAndLegacyMasses) {
  struct Case {
    const char* name;
    int obs, act;
    double mass, dt;
    const char* first_act;
  };
  for (const Case& c :
       {Case{"hopper", 11, 3, 15.2649987, 0.008, "thigh_joint"},
        Case{"walker2d", 17, 6, 22.6980069, 0.008, "thigh_joint"}, Case{"halfcheetah", 17, 6, 14.0, 0.05, "bthigh"}}) {
    MujocoEnv env(c.name);
    EXPECT_EQ(env.obs_dim(), c.obs) << c.name;
    EXPECT_EQ(env.act_dim(), c.act) << c.name;
    EXPECT_NEAR(total_mass(env), c.mass, 1e-6) << c.name;
    EXPECT_DOUBLE_EQ(env.dt(), c.dt) << c.name;
    EXPECT_EQ(env.obs_names().front(), "rootz/position") << c.name;
    EXPECT_EQ(env.obs_names()[static_cast<size_t>(env.model()->nq - 1)], "rootx/velocity") << c.name;
    EXPECT_EQ(env.act_names().front(), c.first_act) << c.name;
  }
  EXPECT_THROW(MujocoEnv("ant"), std::invalid_argument);
  EXPECT_EQ(MujocoEnv("Hopper-v2").name(), "hopper");
}

TEST(Env, SameSeedSameTrajectoryAndResetNoise) {
  for (const auto& name : MujocoEnv::names()) {
    MujocoEnv a(name), b(name);
    VecD oa = a.reset(7), ob = b.reset(7);
    EXPECT_EQ(oa, ob);
    EXPECT_NE(a.reset(8), oa) << name;
    a.reset(7);
    auto pa = random_policy(a.act_dim(), 3), pb = random_policy(b.act_dim(), 3);
    VecD act_a, act_b, na(a.obs_dim()), nb(b.obs_dim());
    for (int t = 0; t < 200; ++t) {
      pa(oa, act_a);
      pb(ob, act_b);
      const StepResult ra = a.step(act_a, na), rb = b.step(act_b, nb);
      ASSERT_EQ(na, nb) << name << " step " << t;
      ASSERT_EQ(ra.reward, rb.reward);
      oa = na;
      ob = nb;
      if (ra.terminated) break;
    }
    // reset noise: hopper/walker +-0.005 uniform around qpos0
    if (name != "halfcheetah") {
      a.reset(11);
      for (int i = 0; i < a.model()->nq; ++i) EXPECT_LE(std::abs(a.qpos()(i) - a.model()->qpos0[i]), 0.005);
      EXPECT_LE(a.qvel().cwiseAbs().maxCoeff(), 0.005);
    }
  }
}

TEST(Env, RewardTermsAndActionClipping) {
  MujocoEnv env("hopper");
  env.reset(1);
  VecD obs(11), a(3);
  a << 5.0, -0.3, 0.2;  // the first is clipped to 1
  const double x0 = env.qpos()(0);
  const StepResult r = env.step(a, obs);
  const double xvel = (env.qpos()(0) - x0) / env.dt();
  EXPECT_NEAR(r.reward, xvel + 1.0 - 1e-3 * (1.0 + 0.09 + 0.04), 1e-12);
  MujocoEnv e2("hopper");
  e2.reset(1);
  VecD a2 = a, obs2(11);
  a2(0) = 1.0;
  EXPECT_EQ(e2.step(a2, obs2).reward, r.reward);  // clipping happened before the physics
  EXPECT_EQ(obs, obs2);

  MujocoEnv hc("halfcheetah");
  hc.reset(1);
  VecD ha = VecD::Constant(6, 0.5), ho(17);
  const double hx0 = hc.qpos()(0);
  const StepResult hr = hc.step(ha, ho);
  EXPECT_NEAR(hr.reward, (hc.qpos()(0) - hx0) / hc.dt() - 0.1 * 6 * 0.25, 1e-12);
  // observation = qpos[1:], qvel (halfcheetah unclipped)
  EXPECT_EQ(ho.head(8), hc.qpos().tail(8));
  EXPECT_EQ(ho.tail(9), hc.qvel());
  EXPECT_THROW(hc.step(VecD::Zero(5), ho), std::invalid_argument);
  VecD nan_a = VecD::Zero(6);
  nan_a(2) = std::nan("");
  EXPECT_THROW(hc.step(nan_a, ho), std::invalid_argument);
}

TEST(Env, TerminationRules) {
  // hopper with no torque falls over: terminated exactly when unhealthy
  MujocoEnv env("hopper");
  env.reset(0);
  VecD obs(11), zero = VecD::Zero(3);
  int t = 0;
  StepResult r;
  do {
    r = env.step(zero, obs);
    ++t;
  } while (!r.terminated && !r.truncated);
  EXPECT_TRUE(r.terminated);
  const double z = env.qpos()(1), angle = env.qpos()(2);
  EXPECT_TRUE(z <= 0.7 || std::abs(angle) >= 0.2) << "z " << z << " angle " << angle;
  EXPECT_LT(t, 1000);
  EXPECT_NEAR(r.reward - r.x_velocity, 1.0, 1e-12);  // healthy reward is paid on the last step too

  // walker: z in (0.8, 2) and angle in (-1, 1)
  MujocoEnv w("walker2d");
  w.reset(0);
  VecD wo(17), wz = VecD::Zero(6);
  do r = w.step(wz, wo);
  while (!r.terminated && !r.truncated);
  EXPECT_TRUE(r.terminated);
  EXPECT_TRUE(w.qpos()(1) <= 0.8 || w.qpos()(1) >= 2.0 || std::abs(w.qpos()(2)) >= 1.0);

  // halfcheetah never terminates: truncated at exactly 1000 steps
  MujocoEnv hc("halfcheetah");
  hc.reset(0);
  VecD ho(17), hz = VecD::Zero(6);
  int n = 0;
  do {
    r = hc.step(hz, ho);
    ++n;
  } while (!r.terminated && !r.truncated);
  EXPECT_FALSE(r.terminated);
  EXPECT_EQ(n, 1000);
}

TEST(Env, NoMujocoWarningsOverLongRandomRollouts) {
  for (const auto& name : MujocoEnv::names()) {
    MujocoEnv env(name);
    const EvalResult r = evaluate(env, random_policy(env.act_dim(), 5), 20, 9);
    EXPECT_EQ(r.warnings, 0) << name << ": " << env.warning_summary();
    EXPECT_EQ(env.warning_count(), 0) << name;
    for (const auto& ep : r.episodes) EXPECT_TRUE(std::isfinite(ep.ret));
  }
}
