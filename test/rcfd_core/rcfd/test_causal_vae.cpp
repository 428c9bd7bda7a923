// RCFD's CausalVAE and learning: the SCM layer and DAG penalty, RCFD learning a bandit through
// causal features, and the ablations training without their parts.
#include <gtest/gtest.h>
#include <rcfd_core/rcfd/dag.h>
#include <rcfd_core/rcfd/rcfd.h>

#include <cmath>
#include <cstring>
#include <memory>

#include "bandit.h"
#include "chain.h"
#include "small_rcfd.h"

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
  // the SCM's graph has no self-loops: the adjacency's diagonal is masked
  ASSERT_GT(vae.adjacency().value.diagonal().cwiseAbs().maxCoeff(), 0.0f);
  const MatF A = vae.adjacency().value.cwiseProduct(off_diagonal(4));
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

namespace {
// the networks of the learning tests: one action, small encoder and decoder
RcfdConfig learning_config(int obs_dim, int latent, int64_t steps) {
  RcfdConfig cfg;
  cfg.iql.obs_dim = obs_dim;
  cfg.iql.act_dim = 1;
  cfg.iql.hidden = {64, 64};
  cfg.iql.actor_lr_steps = steps;
  cfg.latent = latent;
  cfg.encoder_hidden = {32};
  cfg.decoder_hidden = {32};
  cfg.actor_hidden = {64, 64};
  return cfg;
}
}  // namespace

TEST(Rcfd, CauseLossMatchesItsHandComputedValue) {
  // 1 - cos per column: (1, 0) vs (1, 1) gives 1 - 1/sqrt(2), (0, 2) vs (0, -3) gives 2
  TapeF t;
  MatF phi(2, 2), cf(2, 2);
  phi << 1, 0, 0, 2;
  cf << 1, 0, 1, -3;
  EXPECT_NEAR(t.scalar(cause_loss(t, t.constant(phi), t.constant(cf))), 1.1464466, 1e-5);
}

TEST(Rcfd, InfoNceMatchesItsHandComputedValue) {
  // anchors (1, 0), (0, 2); positives (1, 1), (0, -3); dataset negatives (2, 0), (0, 1), (-1, 0);
  // tau = 0.5. Normalised, anchor 1 meets its positive at 1/sqrt(2) and the negatives at 1, 0, -1;
  // anchor 2 its positive at -1 and the negatives at 0, 1, 0.
  TapeF t;
  MatF a(2, 2), p(2, 2), n(2, 3);
  a << 1, 0, 0, 2;
  p << 1, 0, 1, -3;
  n << 2, 0, -1, 0, 1, 0;
  // every negative in each denominator:
  // (-log(e^1.414/(e^1.414 + e^2 + 1 + e^-2)) - log(e^-2/(e^-2 + 1 + e^2 + 1))) / 2
  EXPECT_NEAR(t.scalar(info_nce(t, t.constant(a), t.constant(p), t.constant(n), MatF(), 0.5)), 2.6881611, 1e-4);
  // the anchor's own copy left out: negative 1 for anchor 1, negative 2 for anchor 2
  t.reset();
  const MatF self = info_nce_self_exclusion(3, 2);
  EXPECT_EQ(self(0, 0), kInfoNceExcluded);
  EXPECT_EQ(self(1, 1), kInfoNceExcluded);
  EXPECT_EQ(self(2, 0), 0);
  EXPECT_NEAR(t.scalar(info_nce(t, t.constant(a), t.constant(p), t.constant(n), self, 0.5)), 1.5011844, 1e-4);
  // a positive equal to its anchor, negatives orthogonal to it: the loss falls with the temperature
  t.reset();
  MatF a1(2, 1), n1(2, 2);
  a1 << 1, 0;
  n1 << 0, 0, 1, -1;
  const double warm = t.scalar(info_nce(t, t.constant(a1), t.constant(a1), t.constant(n1), MatF(), 1.0));
  EXPECT_NEAR(warm, -std::log(std::exp(1.0) / (std::exp(1.0) + 2.0)), 1e-5);
  t.reset();
  EXPECT_LT(t.scalar(info_nce(t, t.constant(a1), t.constant(a1), t.constant(n1), MatF(), 0.1)), warm);
  t.reset();
  EXPECT_THROW(info_nce(t, t.constant(a), t.constant(p), t.constant(n), MatF::Zero(2, 2), 0.5), std::invalid_argument);
  EXPECT_THROW(info_nce(t, t.constant(a), t.constant(p), t.constant(n), MatF(), 0.0), std::invalid_argument);
}

TEST(Rcfd, VarianceFloorIsVicregsAndLiftsACollapsedFeature) {
  // rows with population std 2, 0.5 and 0: relu(1 - sqrt(var + 1e-4)) = 0, 0.5 - 1e-4, 0.99;
  // the floor is their mean
  MatF x(3, 4);
  x << 1, -1, 3, -3, 0.5, -0.5, 0.5, -0.5, 7, 7, 7, 7;
  TapeF t;
  const double want = (0.0 + (1 - std::sqrt(0.25 + 1e-4)) + (1 - std::sqrt(1e-4))) / 3;
  EXPECT_NEAR(t.scalar(variance_floor(t, t.constant(x))), want, 1e-6);
  // z = w * u, w trained on the floor alone from a near collapse: w grows until std(z) reaches 1
  // (Adam's momentum carries it a little past, where the floor's gradient is 0)
  Rng rng(2);
  MatF u(1, 256);
  rng.fill_normal(u);
  u.array() -= u.mean();
  u /= std::sqrt(u.array().square().mean());  // std exactly 1
  ParamF w("w", 1, 1);
  w.value(0, 0) = 0.01f;
  Adam opt(ParamList{&w}, AdamConfig{0.01});
  for (int s = 0; s < 400; ++s) {
    t.reset();
    Var v = variance_floor(t, t.matmul(t.param(w), t.constant(u)));
    t.backward(v);
    opt.step();
  }
  EXPECT_GT(std::abs(w.value(0, 0)), 0.99f);
  EXPECT_LT(std::abs(w.value(0, 0)), 1.25f);
  t.reset();
  EXPECT_EQ(t.scalar(variance_floor(t, t.matmul(t.param(w), t.constant(u)))), 0.0);
  t.reset();
  EXPECT_THROW(variance_floor(t, t.constant(MatF::Zero(2, 1))), std::invalid_argument);
}

TEST(Rcfd, HsicSeparatesDependenceAndItsGradientRemovesIt) {
  const int N = 128;
  Rng rng(4);
  MatF x(2, N), u(2, N);
  rng.fill_normal(x);
  rng.fill_normal(u);
  const MatF centre = MatF::Identity(N, N) - MatF::Constant(N, N, 1.0f / N);
  TapeF t;
  const double ind = t.scalar(hsic(t, t.constant(x), t.constant(u), centre));
  t.reset();
  const MatF y = x.array().square().matrix() + 0.1f * u;  // dependent, yet uncorrelated
  const double dep = t.scalar(hsic(t, t.constant(x), t.constant(y), centre));
  EXPECT_GT(dep, 3 * ind);
  EXPECT_GT(ind, 0.0);
  // y = W x + u with W trained on HSIC alone: the dependence, and with it W, shrinks towards 0
  ParamF w("w", 2, 2);
  w.value << 1.0f, 0.5f, -0.8f, 1.2f;
  Adam opt(ParamList{&w}, AdamConfig{0.01});
  double first = 0, last = 0;
  for (int s = 0; s < 1000; ++s) {
    t.reset();
    Var h = hsic(t, t.constant(x), t.add(t.matmul(t.param(w), t.constant(x)), t.constant(u)), centre);
    (s == 0 ? first : last) = t.scalar(h);
    t.backward(h);
    opt.step();
  }
  EXPECT_LT(last, 0.1 * first);
  // from |W| up to 1.2 to the level of the sample's own chance dependence (128 samples: 0.16)
  EXPECT_LT(w.value.cwiseAbs().maxCoeff(), 0.25f) << w.value;
  t.reset();
  EXPECT_THROW(hsic(t, t.constant(x), t.constant(MatF::Zero(2, 3)), centre), std::invalid_argument);
}

TEST(Rcfd, LearnsTheBanditThroughCausalFeatures) {
  RcfdAlgorithm algo(learning_config(1, 2, 3000), 3);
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
  // and the decoder uses n: were it to ignore n, a counterfactual would be the state itself and
  // L_cause would hold for nothing (measured 0.210 here; 0.049 with lambda_dynamics 1 and
  // lambda_independence 100, which collapse n)
  MatF states(1, 21);
  for (int k = 0; k < 21; ++k) states(0, k) = -1.0f + 0.1f * static_cast<float>(k);
  const double uses_n = algo.vae().decoder_sensitivity_to_n(states);
  std::printf("decoder sensitivity to n: %.4f\n", uses_n);
  EXPECT_GT(uses_n, 0.1);
}

TEST(CausalVae, DecoderSensitivityToNIsZeroExactlyWhenTheDecoderIgnoresN) {
  CausalVae vae(3, 2, {8}, {8});
  Rng rng(3);
  vae.init(rng);
  MatF states(3, 10);
  rng.fill_normal(states);
  EXPECT_GT(vae.decoder_sensitivity_to_n(states), 1e-3);
  // zero the first layer's weights from n (inputs latent .. 2 latent - 1)
  ParamList p;
  vae.decoder().collect(p);
  ASSERT_FALSE(p.empty());
  ASSERT_EQ(p[0]->value.cols(), 4) << p[0]->name;  // first layer weight: hidden x (c, n)
  p[0]->value.rightCols(2).setZero();
  EXPECT_EQ(vae.decoder_sensitivity_to_n(states), 0.0);
  EXPECT_THROW(vae.decoder_sensitivity_to_n(MatF::Zero(2, 4)), std::invalid_argument);
}

TEST(Rcfd, BootstrapsTheChainThroughCausalFeatures) {
  // the IQL value learning reaches its expectile fixed point on a chain MDP (chain.h), and the
  // policy on phi(s), weighted by its advantages, moves right at every state
  RcfdConfig cfg = learning_config(rcfd_test::kChainObs, 4, 4000);
  cfg.iql.gamma = 0.7;
  cfg.iql.beta = 10.0;
  cfg.iql.lr = 1e-3;
  cfg.lr = 1e-3;
  RcfdAlgorithm algo(cfg, 6);
  Rng rng(7);
  for (int i = 0; i < 4000; ++i) algo.update(rcfd_test::chain_batch(rng, 256));
  const auto want = rcfd_test::chain_values(cfg.iql.gamma, cfg.iql.expectile);
  VecF a(1);
  for (int k = 0; k < rcfd_test::kChainStates; ++k) {
    const MatF o = rcfd_test::chain_obs(k);
    algo.act(o.col(0), a);
    EXPECT_GT(a(0), 0.1f) << "state " << k << ": pi = " << a(0);
    const double q_r = algo.value_learner().q_values(o, MatF::Constant(1, 1, rcfd_test::kChainRight))(0, 0);
    EXPECT_NEAR(q_r, want.q_right[k], 0.05) << "Q(" << k << ", right)";
    EXPECT_NEAR(algo.value_learner().values(o)(0, 0), want.v[k], 0.05) << "V(" << k << ")";
  }
}

TEST(Rcfd, AblationsTrainWithoutTheirParts) {
  RcfdConfig cfg = rcfd_test::small_rcfd_config(1, 1, 16, 16);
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
  EXPECT_FALSE(l.count("independence"));
  // the terms beyond the paper, when weighted: the dynamics head is trained state, not served
  cfg.disentangle = true;
  cfg.lambda_independence = 1.0;
  cfg.lambda_dynamics = 1.0;
  cfg.hsic_samples = 32;
  RcfdAlgorithm c(cfg, 1);
  l = c.update(rcfd_test::bandit_batch(rng, 64));
  for (const char* k : {"independence", "dynamics"}) {
    ASSERT_TRUE(l.count(k)) << k;
    EXPECT_TRUE(std::isfinite(l[k])) << k;
  }
  EXPECT_GT(c.state_params().size(), c.actor_params().size() + a.state_params().size() - a.actor_params().size());
}

TEST(Rcfd, CapacityTargetHoldsTheInformationOfNAtItsValue) {
  // states of four independent unit Gaussians; with the capacity term KL(q(n|s) || N(0, I)) is
  // pulled to n_capacity nats, from above or below
  auto batch = [](Rng& rng, int B) {
    Batch b;
    b.resize(4, 1, B);
    rng.fill_normal(b.obs);
    b.next_obs = b.obs;
    b.act.setZero();
    b.rew.setZero();
    b.done.setZero();
    return b;
  };
  auto kl_n_after = [&](double lambda, double capacity) {
    RcfdConfig cfg = rcfd_test::small_rcfd_config(4, 1, 16, 32);
    cfg.latent = 4;
    cfg.perturbation = false;
    cfg.lambda_capacity = lambda;
    cfg.n_capacity = capacity;
    cfg.lr = 3e-3;
    cfg.iql.actor_lr_steps = 100000;
    RcfdAlgorithm algo(cfg, 3);
    Rng rng(4);
    std::map<std::string, double> l;
    double sum = 0;
    for (int i = 0; i < 600; ++i) {
      l = algo.update(batch(rng, 128));
      if (i >= 500) sum += l.at("kl_n");
    }
    EXPECT_EQ(l.count("capacity"), lambda > 0 ? 1u : 0u);
    return sum / 100;
  };
  const double free = kl_n_after(0.0, 0.0);
  EXPECT_NEAR(kl_n_after(5.0, 0.5), 0.5, 0.15) << "without the term: " << free;
  EXPECT_NEAR(kl_n_after(5.0, 3.0), 3.0, 0.3) << "without the term: " << free;
  EXPECT_GT(std::max(std::abs(free - 0.5), std::abs(free - 3.0)), 1.0);  // the term moved it
  RcfdConfig bad;
  bad.iql.obs_dim = 1;
  bad.iql.act_dim = 1;
  bad.n_capacity = -1;
  EXPECT_THROW(RcfdAlgorithm(bad, 1), std::invalid_argument);
}

TEST(Rcfd, TheMaskLayerReadsEachFactorsParentsOnly) {
  // CausalVAE's mask layer: g_i sees c masked by column i of A, so with the single edge 0 -> 2,
  // row 2 moves with c_0 alone and the other rows not at all
  RcfdConfig cfg = rcfd_test::small_rcfd_config(3, 1, 16, 16);
  cfg.latent = 3;
  cfg.lambda_mask = 1.0;
  RcfdAlgorithm algo(cfg, 2);
  algo.vae().adjacency().value.setZero();
  algo.vae().adjacency().value(0, 2) = 0.8f;
  algo.vae().adjacency().value(1, 1) = 5.0f;  // a self-loop is no edge
  MatF c(3, 4);
  c << 0.5f, -1.0f, 0.5f, 0.5f,  // c_0: columns 0, 2, 3 alike
      0.3f, 0.3f, -2.0f, 0.3f,   // c_1: columns 0, 1, 3 alike
      0.1f, 0.1f, 0.1f, 1.5f;    // c_2: columns 0, 1, 2 alike
  TapeF t;
  const MatF g = t.value(algo.mask_parents(t, t.constant(c)));
  ASSERT_EQ(g.rows(), 3);
  ASSERT_EQ(g.cols(), 4);
  for (int i = 0; i < 2; ++i)  // no parents: one value for every state
    EXPECT_LT((g.row(i).array() - g(i, 0)).abs().maxCoeff(), 1e-6) << "row " << i;
  EXPECT_GT(std::abs(g(2, 1) - g(2, 0)), 1e-4);  // c_0 moved
  EXPECT_NEAR(g(2, 2), g(2, 0), 1e-6);           // c_1 is not a parent
  EXPECT_NEAR(g(2, 3), g(2, 0), 1e-6);           // nor c_2 itself
  // trained with the rest, kept in the run's state and not served
  Rng rng(3);
  auto batch = [&rng] {
    Batch b;
    b.resize(3, 1, 64);
    rng.fill_normal(b.obs);
    b.obs.row(2) = b.obs.row(0) * 0.7f + b.obs.row(2) * 0.3f;
    b.next_obs = b.obs;
    rng.fill_uniform(b.act, -1, 1);
    b.rew.setZero();
    b.done.setZero();
    return b;
  };
  std::map<std::string, double> l;
  double first = 0, last = 0;
  for (int i = 0; i < 300; ++i) {
    l = algo.update(batch());
    (i < 20 ? first : last) += i < 20 || i >= 280 ? l.at("mask") : 0.0;
  }
  EXPECT_TRUE(std::isfinite(l.at("mask")));
  EXPECT_LT(last, 0.8 * first);
  RcfdConfig plain = cfg;
  plain.lambda_mask = 0;
  RcfdAlgorithm without(plain, 2);
  EXPECT_EQ(without.update(batch()).count("mask"), 0u);
  TapeF t2;
  EXPECT_THROW(without.mask_parents(t2, t2.constant(c)), std::logic_error);
  // the decoder reads g(A o c) + eps: with l_m weighted 1e-12 the mask nets still learn, from the
  // reconstruction through the decoder (Adam's step is about the learning rate for them, against
  // 1e-4 of it for a gradient of 1e-12 alone)
  RcfdConfig faint = cfg;
  faint.lambda_mask = 1e-12;
  RcfdAlgorithm f(faint, 2);
  auto mask_weights = [&f] {
    std::vector<float> v;
    for (ParamF* p : f.state_params())
      if (p->name.rfind("vae.mask.", 0) == 0) v.insert(v.end(), p->value.data(), p->value.data() + p->value.size());
    return v;
  };
  const std::vector<float> w0 = mask_weights();
  ASSERT_FALSE(w0.empty());
  for (int i = 0; i < 5; ++i) f.update(batch());
  const std::vector<float> w1 = mask_weights();
  float moved = 0;
  for (size_t i = 0; i < w0.size(); ++i) moved = std::max(moved, std::abs(w1[i] - w0[i]));
  EXPECT_GT(moved, 1e-4f);
  EXPECT_GT(algo.state_params().size(), without.state_params().size());
  EXPECT_EQ(algo.actor_params().size(), without.actor_params().size());
}

TEST(Rcfd, TheConditionalPriorPredictsTheNextStatesFactors) {
  // s' = s + 0.5 a: the next state's factors are a function of (s, a), so the learned prior
  // p(eps' | phi(s), a) comes to fit q(eps' | s') far better than N(0, I) fits q(eps | s); with
  // s' drawn independently of (s, a) it cannot
  auto batch = [](Rng& rng, int B, bool dynamics) {
    Batch b;
    b.resize(3, 1, B);
    rng.fill_normal(b.obs);
    rng.fill_uniform(b.act, -1, 1);
    if (dynamics) {
      b.next_obs = b.obs;
      b.next_obs.row(0) += 0.5f * b.act.row(0);
    } else {
      rng.fill_normal(b.next_obs);
    }
    b.rew.setZero();
    b.done.setZero();
    return b;
  };
  auto ratio_after = [&](bool dynamics) {
    RcfdConfig cfg = rcfd_test::small_rcfd_config(3, 1, 16, 32);
    cfg.latent = 3;
    cfg.perturbation = false;
    cfg.lambda_conditional_prior = 1.0;
    cfg.prior_hidden = {32};
    cfg.lr = 3e-3;
    cfg.iql.actor_lr_steps = 100000;
    RcfdAlgorithm algo(cfg, 4);
    Rng rng(5);
    double prior = 0, kl_eps = 0;
    for (int i = 0; i < 800; ++i) {
      const auto l = algo.update(batch(rng, 128, dynamics));
      if (i >= 700) {
        prior += l.at("conditional_prior");
        kl_eps += l.at("kl") - l.at("kl_n");
      }
    }
    EXPECT_GT(kl_eps / 100, 0.5);  // eps carries the state
    return prior / kl_eps;
  };
  const double with_dynamics = ratio_after(true), without = ratio_after(false);
  EXPECT_LT(with_dynamics, 0.3) << "s' independent of (s, a): " << without;
  EXPECT_GT(without, 0.7);
  RcfdConfig bad;
  bad.iql.obs_dim = 1;
  bad.iql.act_dim = 1;
  bad.lambda_conditional_prior = -1;
  EXPECT_THROW(RcfdAlgorithm(bad, 1), std::invalid_argument);
}

// the representation step runs beside the critics' backward pass on a second thread: the same
// parameters bit for bit as on one thread, and as the representation step run after the value
// learning (its losses are those of the serial order)
TEST(Rcfd, TwoThreadsGiveTheSameStepsAsOne) {
  auto run = [](int threads) {
    const int saved = Eigen::nbThreads();
    Eigen::setNbThreads(threads);
    auto algo = std::make_unique<RcfdAlgorithm>(learning_config(1, 2, 50), 5);
    Rng rng(7);
    std::map<std::string, double> l;
    for (int i = 0; i < 30; ++i) l = algo->update(rcfd_test::bandit_batch(rng, 128));
    Eigen::setNbThreads(saved);
    return std::make_pair(std::move(algo), l);
  };
  auto [a, la] = run(1);
  auto [b, lb] = run(2);
  EXPECT_EQ(la, lb);
  ParamList pa = a->state_params(), pb = b->state_params();
  ASSERT_EQ(pa.size(), pb.size());
  for (size_t i = 0; i < pa.size(); ++i)
    EXPECT_EQ(std::memcmp(pa[i]->value.data(), pb[i]->value.data(), pa[i]->value.size() * sizeof(float)), 0)
        << pa[i]->name;
  for (const char* k : {"q", "value", "actor", "recon", "cause"}) EXPECT_TRUE(la.count(k)) << k;
}
