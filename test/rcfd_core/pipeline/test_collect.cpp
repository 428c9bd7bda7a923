// Online collection: every transition SAC saw, recorded in order, on a real environment.
#include <gtest/gtest.h>
#include <rcfd_core/pipeline/collect.h>

using namespace rcfd;

namespace {
/// a short hopper collection by a small SAC, without evaluations
CollectConfig short_collect(int max_steps, int start_steps, int update_after, int batch, int hidden) {
  CollectConfig cfg;
  cfg.env = "hopper";
  cfg.max_steps = max_steps;
  cfg.start_steps = start_steps;
  cfg.update_after = update_after;
  cfg.batch = batch;
  cfg.eval_every = 0;
  cfg.sac.hidden = {hidden, hidden};
  return cfg;
}
}  // namespace

TEST(Collect, RecordsEveryTransitionInOrder) {
  CollectConfig cfg = short_collect(400, 200, 100, 32, 32);
  cfg.seed = 4;
  CollectProgress last;
  CollectResult r = collect_sac(cfg, [&](const CollectProgress& p) { last = p; });
  // the last report: the final step, the latest update's losses and the temperature it reached
  EXPECT_EQ(last.step, 400);
  EXPECT_DOUBLE_EQ(last.alpha, r.agent->alpha());
  EXPECT_LT(last.alpha, 1.0);  // 301 updates moved it from 1 towards the target entropy
  EXPECT_GT(last.alpha, 0.0);
  EXPECT_GT(last.losses.q, 0.0);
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
  CollectConfig cfg = short_collect(300, 100, 101, 16, 16);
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
