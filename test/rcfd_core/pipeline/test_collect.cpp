// Online collection: every transition SAC saw, recorded in order, on a real environment.
#include <gtest/gtest.h>
#include <rcfd_core/pipeline/collect.h>

using namespace rcfd;

TEST(Collect, RecordsEveryTransitionInOrder) {
  CollectConfig cfg;
  cfg.env = "hopper";
  cfg.max_steps = 400;
  cfg.start_steps = 200;
  cfg.update_after = 100;
  cfg.batch = 32;
  cfg.eval_every = 0;
  cfg.sac.hidden = {32, 32};
  cfg.seed = 4;
  CollectResult r = collect_sac(cfg);
  const Dataset& d = r.data;
  ASSERT_EQ(d.size(), 400);
  EXPECT_EQ(d.obs.cols(), 400);
  EXPECT_EQ(r.mujoco_warnings, 0);
  for (Eigen::Index i = 0; i + 1 < d.size(); ++i) {
    const auto k = static_cast<size_t>(i);
    if (d.terminal[k] || d.timeout[k]) {
      EXPECT_EQ(d.episode[k + 1], d.episode[k] + 1);
      EXPECT_EQ(d.step[k + 1], 0u);
    } else {
      ASSERT_EQ(d.episode[k + 1], d.episode[k]);
      ASSERT_EQ(d.step[k + 1], d.step[k] + 1);
      ASSERT_EQ(d.obs.col(i + 1), d.next_obs.col(i)) << "transition " << i;
    }
  }
  EXPECT_LE(d.act.cwiseAbs().maxCoeff(), 1.0f);
  // same seed, same data
  CollectResult r2 = collect_sac(cfg);
  EXPECT_EQ(r2.data.obs, d.obs);
  EXPECT_EQ(r2.data.act, d.act);
  EXPECT_EQ(r.updates, 400 - 100 + 1);  // one update per step from update_after on
}

TEST(Collect, UpdatesPerStepSetsTheRatioOfGradientStepsToData) {
  CollectConfig cfg;
  cfg.max_steps = 300;
  cfg.start_steps = 100;
  cfg.update_after = 101;
  cfg.batch = 16;
  cfg.eval_every = 0;
  cfg.sac.hidden = {16, 16};
  cfg.updates_per_step = 2.0;
  const CollectResult two = collect_sac(cfg);
  EXPECT_EQ(two.updates, 2 * 200);
  EXPECT_EQ(two.data.size(), 300);
  cfg.updates_per_step = 0.5;
  const CollectResult half = collect_sac(cfg);
  EXPECT_EQ(half.updates, 100);  // every other environment step
  // the random phase is the same data whatever the ratio; what the policy does after it is not
  EXPECT_EQ(two.data.act.leftCols(100), half.data.act.leftCols(100));
  EXPECT_NE(two.data.act.rightCols(100), half.data.act.rightCols(100));
  cfg.updates_per_step = 0;
  EXPECT_THROW(collect_sac(cfg), std::invalid_argument);
}
