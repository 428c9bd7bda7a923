// The RCFD runtime: clean episodes, first states, NaN channels, stuck channels, raised thresholds
// after a repair, a loaded policy acting through it, and refusing another robot.
#include <gtest/gtest.h>
#include <rcfd_core/rcfd/runtime.h>
#include <rcfd_core/serving/policy.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "gcan_fixtures.h"
#include "small_rcfd.h"

using namespace rcfd;
using rcfd_test::Corrupted;
using rcfd_test::corrupted_obs;
using rcfd_test::tmp;
using rcfd_test::trained_gcan;

namespace {
PolicyMeta linear_meta() {
  const auto& c = corrupted_obs();
  PolicyMeta meta;
  meta.algo = "rcfd";
  meta.env = "linear";
  meta.obs_names = c.clean.info.observation_names;
  meta.act_names = c.clean.info.action_names;
  meta.obs_mean = VecF::Zero(4);
  meta.obs_std = VecF::Ones(4);
  return meta;
}

/// an RCFD bundle of a small (untrained) policy with trained_gcan() as its diagnoser, written once
const std::string& runtime_bundle() {
  static const std::string path = [] {
    const RcfdConfig cfg = rcfd_test::small_rcfd_config(4, 2, 16, 16);
    RcfdAlgorithm algo(cfg, 2);
    const auto p = tmp("rt.rcfd");
    save_rcfd_bundle(p.string(), linear_meta(), algo, &trained_gcan());
    return p.string();
  }();
  return path;
}

// each test: the runtime of runtime_bundle(), a state and an output
struct RuntimeTest : ::testing::Test {
  const Corrupted& c = corrupted_obs();
  const PolicyMeta meta = linear_meta();
  RcfdRuntime rt{runtime_bundle(), meta.obs_names};
  RuntimeState st = rt.make_state();
  RuntimeOutput out = rt.make_output();
};
}  // namespace

TEST_F(RuntimeTest, FollowsCleanEpisodesAndTakesFirstStatesAsReceived) {
  EXPECT_TRUE(rt.has_gcan());
  // follow ten clean episodes (the window reset at each start): few flags; the thresholds are
  // calibrated for 2 % on held-out transitions of the (corrupted) log, so allow some slack
  int flagged = 0, steps = 0, first_flagged = 0, episodes = 0;
  for (Eigen::Index t = 0; t < 1000; ++t) {
    const bool first = c.clean.step[static_cast<size_t>(t)] == 0;
    if (first) rt.reset(st);
    rt.step(st, c.clean.obs.col(t), out);
    rt.set_last_action(st, c.clean.act.col(t));
    flagged += out.flagged > 0;
    ++steps;
    episodes += first;
    first_flagged += first && out.flagged > 0;
    ASSERT_TRUE(out.action.allFinite());
  }
  std::printf("runtime flagged %d of %d clean observations (%d of %d first states)\n", flagged, steps, first_flagged,
              episodes);
  EXPECT_LT(flagged, steps * 15 / 100);
  // an episode's first state has no past to be judged against: it is taken as received...
  EXPECT_EQ(episodes, 10);
  EXPECT_EQ(first_flagged, 0);
}

TEST_F(RuntimeTest, PredictsMissingChannelsFromTheOthers) {
  // an episode's first state is taken as received except a missing channel, which is still
  // predicted from the others (and only it)
  VecF first_obs = c.clean.obs.col(0);
  first_obs(2) = std::numeric_limits<float>::quiet_NaN();
  rt.step(st, first_obs, out);
  EXPECT_EQ(out.flagged, 1);
  EXPECT_TRUE(out.flags[2]);
  EXPECT_TRUE(out.repaired.allFinite());
  for (int j : {0, 1, 3}) EXPECT_EQ(out.repaired(j), c.clean.obs(j, 0)) << j;
  rt.set_last_action(st, c.clean.act.col(0));
  VecF obs = c.clean.obs.col(50);
  obs(1) = std::numeric_limits<float>::quiet_NaN();
  rt.step(st, obs, out);
  EXPECT_TRUE(out.flags[1]);
  EXPECT_TRUE(out.repaired.allFinite());
  EXPECT_TRUE(out.action.allFinite());
  EXPECT_LT(std::abs(out.repaired(1) - c.clean.obs(1, 50)), 0.3f) << "the NaN channel is predicted from the others";
}

TEST_F(RuntimeTest, TreatsStuckChannelsAsMissing) {
  // a stuck channel (the same value, bit for bit, while the others move) is missing from the
  // third identical message on (stuck_after 3), and predicted from the others
  rt.reset(st);
  int stuck_flags = 0, stuck_steps = 0;
  float worst = 0, err_repaired = 0, err_stuck = 0;
  for (Eigen::Index t = 100; t < 130; ++t) {
    if (c.clean.step[static_cast<size_t>(t)] == 0) rt.reset(st);
    VecF o = c.clean.obs.col(t);
    o(1) = c.clean.obs(1, 100);
    rt.step(st, o, out);
    rt.set_last_action(st, c.clean.act.col(t));
    if (t >= 102 && c.clean.step[static_cast<size_t>(t)] >= 2) {
      ++stuck_steps;
      stuck_flags += out.flags[1];
      worst = std::max(worst, std::abs(out.repaired(1) - c.clean.obs(1, t)));
      err_repaired += std::abs(out.repaired(1) - c.clean.obs(1, t));
      err_stuck += std::abs(o(1) - c.clean.obs(1, t));
      EXPECT_TRUE(std::isinf(out.scores(1)));
    }
  }
  EXPECT_EQ(stuck_flags, stuck_steps);
  EXPECT_GT(stuck_steps, 20);
  std::printf("stuck channel: flagged %d of %d, mean error %.3f repaired vs %.3f stuck (worst %.3f)\n", stuck_flags,
              stuck_steps, err_repaired / stuck_steps, err_stuck / stuck_steps, worst);
  EXPECT_LT(err_repaired, 0.5f * err_stuck) << "the repair must track the moving channel";
  // with the check off, the same values are not declared missing
  rt.set_stuck_after(0);
  rt.reset(st);
  for (Eigen::Index t = 100; t < 110; ++t) {
    VecF o = c.clean.obs.col(t);
    o(1) = c.clean.obs(1, 100);
    rt.step(st, o, out);
    rt.set_last_action(st, c.clean.act.col(t));
    EXPECT_FALSE(std::isinf(out.scores(1)));
  }
}

TEST_F(RuntimeTest, RaisesThresholdsAfterARepair) {
  // the corrupted log replayed: a clean state right after a corrupted one is judged against a
  // past that holds a repair, with thresholds x kAfterRepairThresholdFactor; with factor 1 (the
  // thresholds calibrated on clean pasts) more of those clean states are flagged
  auto replay = [&](float factor, int& after_false, int& after_clean, int& caught, int& corrupted) {
    rt.set_after_repair_factor(factor);
    after_false = after_clean = caught = corrupted = 0;
    bool prev_bad = false;
    for (Eigen::Index t = 0; t < 2000; ++t) {
      if (c.data.step[static_cast<size_t>(t)] == 0) {
        rt.reset(st);
        prev_bad = false;
      }
      const bool bad = (c.data.obs.col(t).array() != c.clean.obs.col(t).array()).any();
      rt.step(st, c.data.obs.col(t), out);
      rt.set_last_action(st, c.data.act.col(t));
      if (bad && c.data.step[static_cast<size_t>(t)] > 0) {
        ++corrupted;
        caught += out.flagged > 0;
      }
      if (!bad && prev_bad) {
        ++after_clean;
        after_false += out.flagged > 0;
      }
      prev_bad = bad;
    }
  };
  int fa1, ac1, caught1, cor1, fa2, ac2, caught2, cor2;
  replay(1.0f, fa1, ac1, caught1, cor1);
  replay(kAfterRepairThresholdFactor, fa2, ac2, caught2, cor2);
  std::printf(
      "after a corrupted state: %d of %d clean states flagged with factor 1, %d with factor %.1f; "
      "corrupted caught %d / %d of %d\n",
      fa1, ac1, fa2, kAfterRepairThresholdFactor, caught1, caught2, cor1);
  ASSERT_GT(ac1, 50);
  ASSERT_GT(fa1, 0);
  EXPECT_LT(fa2, fa1);
  EXPECT_GT(caught2, cor2 * 8 / 10) << "the raised thresholds must still catch most corrupted states";
}

namespace {
// follows clean episode e of the linear log from its start, `shift(t, obs)` changing what is
// received at step t; per step after `from`: flagged on channel j, and |used - true| on j
struct Followed {
  int steps = 0, flagged = 0;
  float err_used = 0, err_received = 0;
};
template <class Shift>
Followed follow(const RcfdRuntime& rt, RuntimeState& st, RuntimeOutput& out, const Corrupted& c, int e, int j, int from,
                Shift shift) {
  Followed f;
  rt.reset(st);
  const Eigen::Index begin = static_cast<Eigen::Index>(e) * 100;
  for (Eigen::Index k = 0; k < 100; ++k) {
    const Eigen::Index t = begin + k;
    VecF o = c.clean.obs.col(t);
    shift(static_cast<int>(k), o);
    rt.step(st, o, out);
    rt.set_last_action(st, c.clean.act.col(t));
    if (k >= from) {
      ++f.steps;
      f.flagged += out.flags[static_cast<size_t>(j)];
      f.err_used += std::abs(out.repaired(j) - c.clean.obs(j, t));
      f.err_received += std::abs(o(j) - c.clean.obs(j, t));
    }
  }
  return f;
}
}  // namespace

TEST_F(RuntimeTest, LatchesAPersistentOffsetAndNotASpike) {
  // a bias of 3 stds on j0's velocity from step 30: with the latch on, the offset is latched
  // within a few states of its onset and subtracted, so the values used are close to the truth;
  // a one-state spike of the same size (the value back on its trajectory the state after) is not
  // latched: the state after it does not fit the received past
  const int j = 1, onset = 30;
  const float b = 3.0f * rt.gcan().scale_std(j);
  auto bias = [&](int k, VecF& o) {
    if (k >= onset) o(j) += b;
  };
  auto spike = [&](int k, VecF& o) {
    if (k == onset) o(j) += b;
  };
  rt.set_latch_offsets(false);
  const Followed off = follow(rt, st, out, c, 7, j, onset + 5, bias);
  rt.set_latch_offsets(true);
  const Followed on = follow(rt, st, out, c, 7, j, onset + 5, bias);
  std::printf("bias: flagged %d / %d states with the latch (%d without), error used %.3f against received %.3f\n",
              on.flagged, on.steps, off.flagged, on.err_used / on.steps, on.err_received / on.steps);
  EXPECT_LT(off.flagged, off.steps / 2) << "without the latch the bias fits its own window";
  EXPECT_GT(on.flagged, on.steps * 9 / 10);
  EXPECT_LT(on.err_used, 0.25f * on.err_received) << "the latched offset is subtracted";
  // the latch survives the episode's reset (a sensor's bias is not the episode's): clear it
  st = rt.make_state();
  const Followed sp = follow(rt, st, out, c, 7, j, onset + 2, spike);
  std::printf("spike: flagged %d of the %d states after it\n", sp.flagged, sp.steps);
  EXPECT_LT(sp.flagged, sp.steps / 10) << "a spike is no offset: nothing stays latched";
}

TEST_F(RuntimeTest, ServesALoadedPolicyAndRefusesAnotherRobot) {
  const std::string path = runtime_bundle();
  // a loaded policy acts through the same runtime
  LoadedPolicy lp(path);
  VecF a(2);
  lp.act(c.clean.obs.col(0), a);
  EXPECT_TRUE(a.allFinite());
  ASSERT_NE(lp.diagnosis(), nullptr);
  std::vector<std::string> other = meta.obs_names;
  other[2] = "knee/position";
  EXPECT_THROW(RcfdRuntime(path, other), std::runtime_error);
}
