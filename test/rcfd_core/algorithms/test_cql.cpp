// CQL: pushes down the value of actions the data never took; learns a bandit from uniform data.
#include <gtest/gtest.h>
#include <rcfd_core/algorithms/cql.h>

#include "bandit.h"

using namespace rcfd;

namespace {
CqlConfig tiny() {
  CqlConfig c;
  c.obs_dim = 1;
  c.act_dim = 1;
  c.hidden = {32, 32};
  c.critic_lr = 1e-3;
  c.actor_lr = 1e-3;
  c.n_actions = 4;
  return c;
}
}  // namespace

TEST(Cql, OutOfDistributionActionsAreValuedLower) {
  // every logged action is 0.5 with reward 1: plain TD would value all actions at 1
  Cql cql(tiny(), 0);
  Rng rng(1);
  Batch b;
  for (int i = 0; i < 600; ++i) {
    b.obs.resize(1, 64);
    rng.fill_uniform(b.obs, -1, 1);
    b.act = MatF::Constant(1, 64, 0.5f);
    b.rew = MatF::Ones(1, 64);
    b.next_obs = b.obs;
    b.done = MatF::Ones(1, 64);
    const auto l = cql.update(b);
    ASSERT_TRUE(std::isfinite(l.at("cql")));
  }
  MatF s = MatF::Zero(1, 3), in_dist = MatF::Constant(1, 3, 0.5f), ood = MatF::Constant(1, 3, -0.9f);
  s << -0.5f, 0.0f, 0.5f;
  const MatF q_in = cql.q_values(s, in_dist), q_out = cql.q_values(s, ood);
  for (int j = 0; j < 3; ++j) EXPECT_GT(q_in(0, j), q_out(0, j) + 0.5f) << "state " << s(0, j);
}

TEST(Cql, LearnsTheBestActionOfABandit) {
  CqlConfig c = tiny();
  c.cql_alpha = 1.0;
  Cql cql(c, 2);
  Rng rng(3);
  for (int i = 0; i < 3000; ++i) cql.update(rcfd_test::bandit_batch(rng, 128));
  EXPECT_LT(rcfd_test::bandit_error([&](const VecF& s, VecF& a) { cql.act(s, a); }), 0.12);
}
