// IQL and RIQL: learning on a contextual bandit with a known optimal policy and on a chain MDP
// whose in-sample values are known (bootstrapping); bit-identical reproducibility.
#include <gtest/gtest.h>
#include <rcfd_core/algorithms/iql.h>

#include <cstring>

#include "bandit.h"
#include "chain.h"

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

namespace {
using rcfd_test::kChainLeft;
using rcfd_test::kChainRight;
using rcfd_test::kChainStates;

IqlConfig chain_config(double gamma) {
  IqlConfig cfg;
  cfg.obs_dim = rcfd_test::kChainObs;
  cfg.act_dim = 1;
  cfg.hidden = {64, 64};
  cfg.gamma = gamma;
  cfg.beta = 10.0;
  cfg.lr = 1e-3;
  cfg.actor_lr_steps = 4000;
  return cfg;
}

// trains on the chain, then checks the action at every state and Q and V against the fixed point
// of IQL's expectile backup (chain.h)
// (value_tol: how far V may sit from the fixed point, which assumes Q a perfect step at a = 0)
void expect_chain_learned(const IqlConfig& cfg, uint64_t seed, double value_tol = 0.05) {
  Iql iql(cfg, seed);
  Rng rng(seed + 100);
  for (int i = 0; i < 4000; ++i) iql.update(rcfd_test::chain_batch(rng, 256));
  const auto want = rcfd_test::chain_values(cfg.gamma, cfg.expectile);
  VecF a(1);
  for (int k = 0; k < kChainStates; ++k) {
    const MatF o = rcfd_test::chain_obs(k);
    iql.act(o.col(0), a);
    const bool right = want.q_right[k] > want.q_left[k];
    EXPECT_GT(right ? a(0) : -a(0), 0.1f) << "state " << k << ": pi = " << a(0);
    const double q_r = iql.q_values(o, MatF::Constant(1, 1, kChainRight))(0, 0);
    const double q_l = iql.q_values(o, MatF::Constant(1, 1, kChainLeft))(0, 0);
    EXPECT_NEAR(q_r, want.q_right[k], 0.05) << "Q(" << k << ", right)";
    EXPECT_NEAR(q_l, want.q_left[k], 0.05) << "Q(" << k << ", left)";
    EXPECT_NEAR(iql.values(o)(0, 0), want.v[k], value_tol) << "V(" << k << ")";
  }
}
}  // namespace

TEST(Iql, BootstrapsTheChainToItsExpectileValues) {
  // gamma = 0.7: moving right pays off two steps later, and Q, V reach the backup's fixed point
  expect_chain_learned(chain_config(0.7), 0);
}

TEST(Iql, WithoutDiscountedFutureTheChainsBestActionFlips) {
  // gamma = 0: only the immediate cost of moving right counts, so left wins at states 0 and 1
  const auto want = rcfd_test::chain_values(0.0, 0.7);
  ASSERT_LT(want.q_right[0], want.q_left[0]);
  // V(2) is the expectile of rewards 1 and 0 either side of a = 0, where the network's Q blurs
  // the step (measured 0.650 against 0.7)
  expect_chain_learned(chain_config(0.0), 1, 0.08);
}

TEST(Riql, BootstrapsTheChainToItsExpectileValues) {
  // RIQL's value learning (5 critics, Huber TD loss, quantile 0.25 of the ensemble, clipped
  // targets): on clean data its fixed point is IQL's
  IqlConfig cfg = chain_config(0.7);
  cfg.num_critics = 5;
  cfg.huber_sigma = 1.0;
  cfg.quantile = 0.25;
  cfg.clip_target = true;
  cfg.edac_init = true;
  expect_chain_learned(cfg, 2);
}

TEST(Iql, SameSeedIsBitIdentical) {
  // two critics (IQL's two phases) and five (RIQL's ensemble: the critic thread starts as soon as
  // the value thread hands it y), each on one thread and on two: the same bits
  for (int critics : {2, 5}) {
    IqlConfig cfg;
    cfg.obs_dim = 4;
    cfg.act_dim = 2;
    cfg.hidden = {32, 32};
    cfg.num_critics = critics;
    if (critics > 2) {
      cfg.huber_sigma = 1.0;
      cfg.quantile = 0.25;
    }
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
    Eigen::setNbThreads(1);
    ParamList pa = a->params(), pb = b->params();
    ASSERT_EQ(pa.size(), pb.size());
    for (size_t i = 0; i < pa.size(); ++i)
      EXPECT_EQ(std::memcmp(pa[i]->value.data(), pb[i]->value.data(), pa[i]->value.size() * sizeof(float)), 0)
          << pa[i]->name << ", " << critics << " critics";
  }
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

// a job run beside the critics (RCFD's representation step) that throws: the exception reaches the
// caller on one thread and on two (it must not escape the OpenMP region), with and without an actor
TEST(Iql, AnExceptionBesideTheCriticsReachesTheCaller) {
  const int saved = Eigen::nbThreads();
  for (int critics : {2, 5})
    for (bool actor : {true, false})
      for (int threads : {1, 2}) {
        Eigen::setNbThreads(threads);
        IqlConfig cfg;
        cfg.obs_dim = 3;
        cfg.act_dim = 1;
        cfg.hidden = {8};
        cfg.num_critics = critics;
        cfg.train_actor = actor;
        Iql iql(cfg, 0);
        Batch b;
        b.obs = MatF::Ones(3, 4);
        b.act = MatF::Zero(1, 4);
        b.next_obs = MatF::Ones(3, 4);
        b.rew = MatF::Zero(1, 4);
        b.done = MatF::Zero(1, 4);
        EXPECT_THROW(iql.update(
                         b, [](void*) { throw std::runtime_error("beside"); }, nullptr),
                     std::runtime_error)
            << threads << " thread(s), actor " << actor << ", " << critics << " critics";
      }
  Eigen::setNbThreads(saved);
}
