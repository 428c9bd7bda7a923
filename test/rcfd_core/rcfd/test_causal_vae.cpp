// RCFD's CausalVAE and learning: the SCM layer and DAG penalty, RCFD learning a bandit through
// causal features, and the ablations training without their parts.
#include <gtest/gtest.h>
#include <rcfd_core/rcfd/rcfd.h>

#include <cmath>

#include "bandit.h"

using namespace rcfd;

TEST(CausalVae, ScmLayerSolvesTheLinearSem) {
  CausalVae vae(3, 4, {8}, {8});
  Rng rng(1);
  vae.init(rng);
  rng.fill_uniform(vae.adjacency().value, -0.4, 0.4);
  MatF eps(4, 5);
  rng.fill_normal(eps);
  TapeF t;
  Var c = vae.scm(t, t.constant(eps));
  const MatF A = vae.adjacency().value;
  const MatF expect = (MatF::Identity(4, 4) - A.transpose()).inverse() * eps;
  EXPECT_LT((t.value(c) - expect).cwiseAbs().maxCoeff(), 1e-5);
  // c = A^T c + eps holds
  EXPECT_LT((t.value(c) - (A.transpose() * t.value(c) + eps)).cwiseAbs().maxCoeff(), 1e-5);
}

TEST(CausalVae, DagPenaltyIsZeroExactlyForAcyclicGraphs) {
  CausalVae vae(3, 3, {8}, {8});
  Rng rng(2);
  vae.init(rng);
  TapeF t;
  vae.adjacency().value << 0, 0.7f, -0.3f, 0, 0, 0.9f, 0, 0, 0;  // upper triangular: a DAG
  EXPECT_NEAR(t.scalar(vae.dag_penalty(t)), 0.0, 1e-5);
  t.reset();
  vae.adjacency().value(2, 0) = 0.5f;  // closes the cycle 0 -> 2 -> 0
  EXPECT_GT(t.scalar(vae.dag_penalty(t)), 0.01);
}

TEST(Rcfd, LearnsTheBanditThroughCausalFeatures) {
  RcfdConfig cfg;
  cfg.iql.obs_dim = 1;
  cfg.iql.act_dim = 1;
  cfg.iql.hidden = {64, 64};
  cfg.iql.actor_lr_steps = 3000;
  cfg.latent = 2;
  cfg.encoder_hidden = {32};
  cfg.decoder_hidden = {32};
  cfg.actor_hidden = {64, 64};
  RcfdAlgorithm algo(cfg, 3);
  Rng rng(11);
  std::map<std::string, double> l;
  for (int i = 0; i < 3000; ++i) l = algo.update(rcfd_test::bandit_batch(rng, 256));
  const double err = rcfd_test::bandit_error([&](const VecF& s, VecF& a) { algo.act(s, a); }, -0.9f, 0.9f, 21);
  EXPECT_LT(err, 0.1) << "mean |pi(s) - 0.5 s| over a grid";
  for (const char* k : {"recon", "kl", "cause", "contrastive", "dag", "actor"}) {
    ASSERT_TRUE(l.count(k)) << k;
    EXPECT_TRUE(std::isfinite(l[k])) << k;
  }
  EXPECT_LT(l["cause"], 0.2) << "counterfactual states keep their causal features";
}

TEST(Rcfd, AblationsTrainWithoutTheirParts) {
  RcfdConfig cfg;
  cfg.iql.obs_dim = 1;
  cfg.iql.act_dim = 1;
  cfg.iql.hidden = {16};
  cfg.encoder_hidden = {16};
  cfg.decoder_hidden = {16};
  cfg.actor_hidden = {16};
  Rng rng(1);
  cfg.perturbation = false;
  RcfdAlgorithm a(cfg, 1);
  auto l = a.update(rcfd_test::bandit_batch(rng, 64));
  EXPECT_FALSE(l.count("cause"));
  EXPECT_TRUE(l.count("recon"));
  cfg.disentangle = false;
  RcfdAlgorithm b(cfg, 1);
  l = b.update(rcfd_test::bandit_batch(rng, 64));
  EXPECT_FALSE(l.count("recon"));
  EXPECT_TRUE(l.count("actor"));
}
