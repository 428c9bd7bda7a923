// CQL: pushes down the value of actions the data never took; learns a bandit from uniform data
// and bootstraps a chain MDP whose optimal values are known.
#include <gtest/gtest.h>
#include <rcfd_core/algorithms/cql.h>

#include "bandit.h"
#include "chain.h"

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

TEST(Cql, BootstrapsTheChainToItsBestActionAndItsPolicysValues) {
  // CQL evaluates its own (stochastic) policy: Q(k, a) = r + gamma E_{a' ~ pi(k')} Q(k', a') with
  // no entropy backup, so the learned Q must satisfy that Bellman equation at every state, the
  // expectation taken over the learned policy; the goal's Q(2, right) = 1 needs no bootstrap. A
  // small conservative weight: every action is logged, and the penalty only biases Q down.
  CqlConfig c;
  c.obs_dim = rcfd_test::kChainObs;
  c.act_dim = 1;
  c.hidden = {64, 64};
  c.gamma = 0.7;
  c.critic_lr = 1e-3;
  c.actor_lr = 1e-3;
  c.n_actions = 4;
  c.cql_alpha = 0.1;
  Cql cql(c, 4);
  Rng rng(5);
  for (int i = 0; i < 3000; ++i) cql.update(rcfd_test::chain_batch(rng, 128));
  // E_{a ~ pi(k)} Q(k, a) by sampling the policy
  auto policy_value = [&](int k) {
    const int S = 2000;
    const MatF o = rcfd_test::chain_obs(k);
    MatF acts(1, S);
    Rng r(9);
    VecF a(1);
    for (int j = 0; j < S; ++j) {
      cql.actor().sample_action(o.col(0), a, r);
      acts(0, j) = a(0);
    }
    return static_cast<double>(cql.q_values(o.replicate(1, S), acts).mean());
  };
  VecF a(1);
  for (int k = 0; k < rcfd_test::kChainStates; ++k) {
    const MatF o = rcfd_test::chain_obs(k);
    cql.act(o.col(0), a);
    EXPECT_GT(a(0), 0.05f) << "state " << k << ": pi = " << a(0);
    const double q_r = cql.q_values(o, MatF::Constant(1, 1, rcfd_test::kChainRight))(0, 0);
    const double q_l = cql.q_values(o, MatF::Constant(1, 1, rcfd_test::kChainLeft))(0, 0);
    EXPECT_GT(q_r, q_l) << "state " << k;
    const double want_r =
        k + 1 == rcfd_test::kChainStates ? 1.0 : -rcfd_test::kStepCost + c.gamma * policy_value(k + 1);
    const double want_l = c.gamma * policy_value(std::max(k - 1, 0));
    EXPECT_NEAR(q_r, want_r, 0.06) << "Q(" << k << ", right)";
    EXPECT_NEAR(q_l, want_l, 0.06) << "Q(" << k << ", left)";
  }
}
