// Layers: initialisation, batched ensembles, single-sample inference, policy log-probabilities,
// attention.
#include <gtest/gtest.h>
#include <rcfd_core/nn/layers.h>

#include <cmath>

using namespace rcfd;

TEST(Linear, TorchDefaultAndSmallUniformInit) {
  Rng rng(1);
  Linear l("l", 64, 32);
  l.init(rng);
  const float bound = 1.0f / 8.0f;  // 1/sqrt(64)
  EXPECT_LE(l.weight.value.cwiseAbs().maxCoeff(), bound);
  EXPECT_GT(l.weight.value.cwiseAbs().maxCoeff(), 0.9f * bound);  // fills the range
  EXPECT_LE(l.bias.value.cwiseAbs().maxCoeff(), bound);
  l.init(rng, LinearInit::uniform(3e-3));
  EXPECT_LE(l.weight.value.cwiseAbs().maxCoeff(), 3e-3f);
  l.init(rng, LinearInit::torch_default().with_constant_bias(0.1));
  EXPECT_TRUE((l.bias.value.array() == 0.1f).all());
}

TEST(Mlp, InferMatchesTape) {
  Rng rng(2);
  for (bool ln : {false, true}) {
    Mlp m("m", MlpConfig{5, {16, 8}, 3, Activation::kRelu, Activation::kTanh, ln, 1});
    m.init(rng);
    MatF x(5, 4);
    rng.fill_normal(x);
    TapeF t;
    Var y = m.forward(t, t.input(x));
    for (int j = 0; j < 4; ++j) {
      VecF out(3);
      m.infer(x.col(j), out);
      EXPECT_TRUE(out.isApprox(t.value(y).col(j), 1e-5f)) << "layer_norm=" << ln;
    }
  }
}

TEST(Mlp, EnsembleEqualsSeparateMembers) {
  Rng rng(3);
  const int N = 3;
  Mlp ens("e", MlpConfig{4, {8, 8}, 2, Activation::kRelu, Activation::kNone, true, N});
  ens.init(rng, LinearInit::uniform(3e-3), true, 0.1);
  ParamList ep;
  ens.collect(ep);
  MatF x(4, 5);
  rng.fill_normal(x);
  TapeF t;
  const MatF y = t.value(ens.forward(t, t.input(x)));
  ASSERT_EQ(y.rows(), N * 2);
  for (int k = 0; k < N; ++k) {
    Mlp single("s", MlpConfig{4, {8, 8}, 2, Activation::kRelu, Activation::kNone, true, 1});
    ParamList sp;
    single.collect(sp);
    ASSERT_EQ(sp.size(), ep.size());
    for (size_t i = 0; i < sp.size(); ++i) {
      const Eigen::Index rows = sp[i]->value.rows();
      sp[i]->value = ep[i]->value.middleRows(k * rows, rows);
    }
    TapeF t2;
    const MatF yk = t2.value(single.forward(t2, t2.input(x)));
    EXPECT_TRUE(yk.isApprox(y.middleRows(2 * k, 2), 1e-5f)) << "member " << k;
    VecF out(N * 2);
    ens.infer(x.col(0), out);
    EXPECT_TRUE(out.segment(2 * k, 2).isApprox(yk.col(0), 1e-5f));
  }
}

TEST(Policies, DeterministicTanhIsBounded) {
  Rng rng(4);
  DeterministicTanhPolicy pi("pi", 3, 2, {16}, 0.4f);
  pi.init(rng);
  MatF x(3, 50);
  rng.fill_normal(x, 0, 100);
  TapeF t;
  EXPECT_LE(t.value(pi.forward(t, t.input(x))).cwiseAbs().maxCoeff(), 0.4f);
}

TEST(Policies, TanhGaussianLogProbIsExact) {
  Rng rng(5);
  const float max_action = 2.0f;
  TanhGaussianPolicy pi("pi", 3, 2, {16}, max_action);
  pi.init(rng);
  MatF x(3, 6), eps(2, 6);
  rng.fill_normal(x);
  rng.fill_normal(eps);
  TapeF t;
  auto s = pi.sample(t, t.input(x), t.input(eps));
  // reference in double from the raw network output
  TapeF t2;
  ParamList p;
  pi.collect(p);
  Mlp raw("raw", MlpConfig{3, {16}, 4, Activation::kRelu, Activation::kNone, false, 1});
  ParamList rp;
  raw.collect(rp);
  for (size_t i = 0; i < p.size(); ++i) rp[i]->value = p[i]->value;
  const MatF out = t2.value(raw.forward(t2, t2.input(x)));
  for (int j = 0; j < 6; ++j) {
    double lp = 0;
    for (int d = 0; d < 2; ++d) {
      const double mu = out(d, j), ls = std::clamp<double>(out(2 + d, j), -20, 2);
      const double u = mu + std::exp(ls) * eps(d, j), a = std::tanh(u);
      EXPECT_NEAR(t.value(s.action)(d, j), max_action * a, 1e-5);
      lp += -0.5 * eps(d, j) * eps(d, j) - ls - 0.5 * std::log(2 * M_PI) - std::log(max_action * (1 - a * a));
    }
    EXPECT_NEAR(t.value(s.log_prob)(0, j), lp, 1e-3 * std::max(1.0, std::abs(lp)));
  }
}

TEST(Policies, GaussianLogProbMatchesClosedForm) {
  Rng rng(6);
  GaussianPolicy pi("g", 2, 2, {8});
  pi.init(rng);
  pi.log_std.value << -0.5f, 3.0f;  // the second is clamped to 2
  MatF x(2, 3), a(2, 3);
  rng.fill_normal(x);
  rng.fill_normal(a);
  TapeF t;
  Var mean = pi.mean(t, t.input(x));
  Var lp = pi.log_prob(t, t.input(x), t.input(a));
  for (int j = 0; j < 3; ++j) {
    double want = 0;
    const double ls[2] = {-0.5, 2.0};
    for (int d = 0; d < 2; ++d) {
      const double z = (a(d, j) - t.value(mean)(d, j)) / std::exp(ls[d]);
      want += -0.5 * z * z - ls[d] - 0.5 * std::log(2 * M_PI);
    }
    EXPECT_NEAR(t.value(lp)(0, j), want, 1e-4);
  }
}

TEST(Attention, WeightsAreDistributionsAndTokensArePermutationEquivariant) {
  Rng rng(7);
  MultiHeadAttention mha("att", 8, 2);
  mha.init(rng);
  MatF x(8, 5);
  rng.fill_normal(x);
  TapeF t;
  std::vector<Var> w;
  const MatF y = t.value(mha.forward(t, t.input(x), &w));
  ASSERT_EQ(w.size(), 2u);
  for (Var wi : w) EXPECT_TRUE(t.value(wi).colwise().sum().isApprox(Eigen::RowVectorXf::Ones(5), 1e-5f));
  // permute tokens: outputs permute the same way
  std::vector<int> perm = {3, 0, 4, 1, 2};
  MatF xp(8, 5);
  for (int j = 0; j < 5; ++j) xp.col(j) = x.col(perm[j]);
  TapeF t2;
  const MatF yp = t2.value(mha.forward(t2, t2.input(xp)));
  for (int j = 0; j < 5; ++j) EXPECT_TRUE(yp.col(j).isApprox(y.col(perm[j]), 1e-4f));
}
