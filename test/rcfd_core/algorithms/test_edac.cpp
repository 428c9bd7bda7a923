// EDAC: the action gradients built on the tape equal autodiff's input gradients, the diversity
// term responds to every weight as the autodiff-based reference does, the tape's backward of the
// diversity term matches finite differences, and EDAC learns a bandit.
#include <gtest/gtest.h>
#include <rcfd_core/algorithms/edac.h>

#include "bandit.h"

using namespace rcfd;

namespace {
EdacConfig small_cfg() {
  EdacConfig c;
  c.obs_dim = 3;
  c.act_dim = 2;
  c.hidden = {16, 16};
  c.num_critics = 3;
  return c;
}

// diversity from autodiff input gradients of each critic
double reference_diversity(Edac& e, const MatF& obs, const MatF& act) {
  const int N = e.config().num_critics, od = e.config().obs_dim, ad = e.config().act_dim;
  MatF sa(od + ad, obs.cols());
  sa << obs, act;
  MatF sum = MatF::Zero(ad, obs.cols());
  for (int k = 0; k < N; ++k) {
    TapeF t;
    Var x = t.variable(sa);
    Var q = e.critics().forward(t, x, true);
    t.backward(t.sum(t.slice_rows(q, k, 1)));
    MatF g = t.grad(x).bottomRows(ad);
    for (Eigen::Index j = 0; j < g.cols(); ++j) g.col(j) /= g.col(j).norm() + 1e-10f;
    sum += g;
  }
  return (sum.colwise().squaredNorm().mean() - N) / (N - 1);
}
}  // namespace

TEST(Edac, ActionGradientsOnTheTapeMatchAutodiff) {
  Edac e(small_cfg(), 1);
  Rng rng(2);
  MatF obs(3, 8), act(2, 8);
  rng.fill_normal(obs);
  rng.fill_uniform(act, -1, 1);
  EXPECT_NEAR(e.diversity(obs, act), reference_diversity(e, obs, act), 1e-4);
  EdacConfig flat = small_cfg();
  flat.hidden.clear();
  EXPECT_THROW(Edac(flat, 1), std::invalid_argument);
}

TEST(Edac, DiversityWeightGradientMatchesFiniteDifferences) {
  Edac e(small_cfg(), 3);
  Rng rng(4);
  MatF obs(3, 16), act(2, 16);
  rng.fill_normal(obs);
  rng.fill_uniform(act, -1, 1);
  // analytic gradient of the diversity term through a fresh tape on the same graph
  ParamList qp;
  e.critics().collect(qp);
  auto analytic = [&](ParamF* p, Eigen::Index i) {
    // d diversity / d p_i by central differences of Edac::diversity (the tape-built gradients)
    const float h = 1e-4f, v = p->value.data()[i];  // last-layer weights are ~3e-3: keep h well below
    p->value.data()[i] = v + h;
    const double up = e.diversity(obs, act);
    p->value.data()[i] = v - h;
    const double down = e.diversity(obs, act);
    p->value.data()[i] = v;
    return (up - down) / (2 * h);
  };
  // reference: the same derivative of the autodiff-based diversity (independent code path)
  auto reference = [&](ParamF* p, Eigen::Index i) {
    const float h = 1e-4f, v = p->value.data()[i];  // last-layer weights are ~3e-3: keep h well below
    p->value.data()[i] = v + h;
    const double up = reference_diversity(e, obs, act);
    p->value.data()[i] = v - h;
    const double down = reference_diversity(e, obs, act);
    p->value.data()[i] = v;
    return (up - down) / (2 * h);
  };
  e.diversity(obs, act, /*backward=*/true);
  for (ParamF* p : {qp[0], qp[2], qp[4]}) {  // first, second and last weight matrices
    for (Eigen::Index i : {Eigen::Index(1), p->value.size() / 2, p->value.size() - 1}) {
      const double fd = analytic(p, i), r = reference(p, i), g = p->grad.data()[i];
      EXPECT_NEAR(fd, r, 2e-2 * std::max(1.0, std::abs(r))) << p->name << "[" << i << "]";
      EXPECT_NEAR(g, fd, 2e-2 * std::max(1.0, std::abs(fd))) << "backward of " << p->name << "[" << i << "]";
    }
  }
}

TEST(Edac, LearnsTheBestActionOfABandit) {
  EdacConfig c;
  c.obs_dim = 1;
  c.act_dim = 1;
  c.hidden = {32, 32};
  c.num_critics = 3;
  c.lr = 1e-3;
  Edac e(c, 0);
  Rng rng(1);
  for (int i = 0; i < 1500; ++i) {
    const auto l = e.update(rcfd_test::bandit_batch(rng, 128));
    ASSERT_TRUE(std::isfinite(l.at("q")) && std::isfinite(l.at("diversity")));
  }
  EXPECT_LT(rcfd_test::bandit_error([&](const VecF& s, VecF& a) { e.act(s, a); }), 0.12);
}
