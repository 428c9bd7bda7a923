// IQL: learning on a contextual bandit with a known optimal policy; bit-identical reproducibility.
#include <gtest/gtest.h>
#include <rcfd_core/algorithms/iql.h>

#include <cstring>

#include "bandit.h"

using namespace rcfd;

using rcfd_test::bandit_batch;

TEST(Iql, LearnsTheBestActionOfABandit) {
  IqlConfig cfg;
  cfg.obs_dim = 1;
  cfg.act_dim = 1;
  cfg.hidden = {64, 64};
  cfg.beta = 10.0;
  cfg.lr = 1e-3;
  cfg.actor_lr_steps = 3000;
  Iql iql(cfg, 0);
  Rng rng(1);
  IqlLosses l;
  for (int i = 0; i < 3000; ++i) l = iql.update(bandit_batch(rng, 256));
  const double err = rcfd_test::bandit_error([&](const VecF& s, VecF& a) { iql.act(s, a); }, -0.9f, 0.9f, 21);
  EXPECT_LT(err, 0.08) << "mean |pi(s) - 0.5 s| over a grid";
  // Q fits the reward (terminal: no bootstrap), so its loss approaches 0
  EXPECT_LT(l.q, 5e-3);
}

TEST(Iql, SameSeedIsBitIdentical) {
  IqlConfig cfg;
  cfg.obs_dim = 4;
  cfg.act_dim = 2;
  cfg.hidden = {32, 32};
  auto run = [&] {
    auto iql = std::make_unique<Iql>(cfg, 42);
    Rng rng(5);
    for (int i = 0; i < 20; ++i) {
      Batch b;
      b.obs.resize(4, 64);
      b.act.resize(2, 64);
      b.next_obs.resize(4, 64);
      b.rew.resize(1, 64);
      rng.fill_normal(b.obs);
      rng.fill_uniform(b.act, -1, 1);
      rng.fill_normal(b.next_obs);
      rng.fill_normal(b.rew);
      b.done = MatF::Zero(1, 64);
      iql->update(b);
    }
    return iql;
  };
  Eigen::setNbThreads(1);
  auto a = run();
  Eigen::setNbThreads(2);  // the two halves of the step on two threads: same bits
  auto b = run();
  ParamList pa = a->params(), pb = b->params();
  ASSERT_EQ(pa.size(), pb.size());
  for (size_t i = 0; i < pa.size(); ++i)
    EXPECT_EQ(std::memcmp(pa[i]->value.data(), pb[i]->value.data(), pa[i]->value.size() * sizeof(float)), 0)
        << pa[i]->name;
}

TEST(Iql, RejectsMisshapenBatches) {
  IqlConfig cfg;
  cfg.obs_dim = 3;
  cfg.act_dim = 1;
  cfg.hidden = {8};
  Iql iql(cfg, 0);
  Batch b;
  b.obs = MatF::Zero(2, 4);
  b.act = MatF::Zero(1, 4);
  b.next_obs = MatF::Zero(3, 4);
  b.rew = MatF::Zero(1, 4);
  b.done = MatF::Zero(1, 4);
  EXPECT_THROW(iql.update(b), std::invalid_argument);
}
