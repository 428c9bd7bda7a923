// Analysis: the KDE mutual information of Gaussians whose answer is known.
#include <gtest/gtest.h>
#include <rcfd_core/analysis/analysis.h>

#include <cmath>
#include <cstdio>

using namespace rcfd;

TEST(Analysis, KdeMutualInformationOfKnownGaussians) {
  // I = -0.5 log(1 - rho^2) for a bivariate Gaussian
  Rng rng(5);
  const int N = 400;
  MatD c(1, N), n(1, N), u(1, N);
  for (int i = 0; i < N; ++i) {
    c(0, i) = rng.normal();
    u(0, i) = rng.normal();
    n(0, i) = 0.8 * c(0, i) + 0.6 * rng.normal();
  }
  const auto dep = kde_mutual_information(c, n, 200, 1);
  EXPECT_NEAR(dep.mi, -0.5 * std::log(1 - 0.64), 0.15);
  EXPECT_LT(dep.ci_low, dep.mi);
  EXPECT_GT(dep.ci_high, dep.mi);
  const auto ind = kde_mutual_information(c, u, 200, 1);
  EXPECT_LT(std::abs(ind.mi), 0.08);
  EXPECT_LT(ind.mi, dep.mi - 0.3);
}

namespace {
// N samples of d independent pairs (x_k, y_k), each a standard bivariate Gaussian with correlation
// rho: I(x; y) = -0.5 d log(1 - rho^2)
void correlated_pairs(int d, int N, double rho, uint64_t seed, MatD& x, MatD& y) {
  Rng rng(seed);
  x.resize(d, N);
  y.resize(d, N);
  for (int i = 0; i < N; ++i)
    for (int k = 0; k < d; ++k) {
      x(k, i) = rng.normal();
      y(k, i) = rho * x(k, i) + std::sqrt(1 - rho * rho) * rng.normal();
    }
}
double gaussian_mi(int d, double rho) { return -0.5 * d * std::log(1 - rho * rho); }
}  // namespace

TEST(Analysis, KdeAtThePapersSampleSizeSeparatesDependenceFromIndependence) {
  // the paper's setting: N = 100 pairs, 500 bootstrap resamples; in one dimension the estimate
  // lies near the truth, and the CI of independent features covers 0
  MatD x, y;
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    correlated_pairs(1, 100, 0.0, seed, x, y);
    const auto ind = kde_mutual_information(x, y, 500, seed);
    EXPECT_LT(std::abs(ind.mi), 0.1) << "seed " << seed;
    EXPECT_LT(ind.ci_low, 0.05) << "seed " << seed;
    correlated_pairs(1, 100, 0.8, seed, x, y);
    const auto dep = kde_mutual_information(x, y, 500, seed);
    EXPECT_NEAR(dep.mi, gaussian_mi(1, 0.8), 0.2) << "seed " << seed;
    EXPECT_GT(dep.ci_low, ind.ci_high) << "seed " << seed;
  }
}

TEST(Analysis, KsgRecoversTheMutualInformationOfCorrelatedGaussians) {
  MatD x, y;
  correlated_pairs(1, 500, 0.0, 7, x, y);
  EXPECT_LT(std::abs(ksg_mutual_information(x, y)), 0.05);
  correlated_pairs(1, 500, 0.8, 7, x, y);
  EXPECT_NEAR(ksg_mutual_information(x, y), gaussian_mi(1, 0.8), 0.08);
  // two independent pairs, each with rho = 0.6: I = 2 x 0.223 nats
  correlated_pairs(2, 2000, 0.6, 8, x, y);
  EXPECT_NEAR(ksg_mutual_information(x, y), gaussian_mi(2, 0.6), 0.05);
  // four pairs (8 joint dimensions): biased low, as Kraskov et al. report for growing dimension
  // (0.65 of 0.89 nats at N = 500, 0.76 at N = 2000), but well clear of independence
  correlated_pairs(4, 500, 0.6, 8, x, y);
  const double four = ksg_mutual_information(x, y);
  EXPECT_GT(four, 0.6 * gaussian_mi(4, 0.6));
  EXPECT_LT(four, gaussian_mi(4, 0.6) + 0.05);
  correlated_pairs(4, 500, 0.0, 8, x, y);
  EXPECT_LT(std::abs(ksg_mutual_information(x, y)), 0.08);
  // invariant to a monotone rescaling of either variable (it ranks neighbours)
  correlated_pairs(1, 300, 0.8, 9, x, y);
  const double base = ksg_mutual_information(x, y);
  EXPECT_NEAR(ksg_mutual_information(3.0 * x, y), base, 1e-6);
  EXPECT_THROW(ksg_mutual_information(x, y, 300), std::invalid_argument);
  EXPECT_THROW(ksg_mutual_information(x, MatD(1, 10)), std::invalid_argument);
}

TEST(Analysis, AtTheFeaturesDimensionTheKdeFailsAndKsgIsBiasedLow) {
  // c and n of RCFD have 8 dimensions each (16 joint). The paper's KDE on 100 pairs cannot
  // measure mutual information there: below zero for independent features, near zero for
  // features that share 1.15 nats. KSG on 1,000 pairs is centred at 0 for independent features
  // and finds dependence, but below its true value (docs/results/rcfd.md reads it as a lower
  // bound)
  MatD x, y;
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    correlated_pairs(8, 100, 0.0, seed, x, y);
    const auto ind = kde_mutual_information(x, y, 100, seed);
    EXPECT_LT(ind.mi, -0.2) << "seed " << seed;
    correlated_pairs(8, 100, 0.5, seed, x, y);
    const auto dep = kde_mutual_information(x, y, 100, seed);
    EXPECT_LT(dep.mi, 0.5 * gaussian_mi(8, 0.5)) << "seed " << seed;
    correlated_pairs(8, 1000, 0.0, seed, x, y);
    const double none = ksg_mutual_information(x, y);
    EXPECT_LT(std::abs(none), 0.07) << "seed " << seed;
    correlated_pairs(8, 1000, 0.2, seed, x, y);  // 0.163 nats
    const double weak = ksg_mutual_information(x, y);
    EXPECT_GT(weak, 0.03) << "seed " << seed;  // well clear of independence's +-0.015
    EXPECT_LT(weak, gaussian_mi(8, 0.2)) << "seed " << seed;
    correlated_pairs(8, 1000, 0.5, seed, x, y);  // 1.151 nats
    const double strong = ksg_mutual_information(x, y);
    EXPECT_GT(strong, 0.3 * gaussian_mi(8, 0.5)) << "seed " << seed;
    EXPECT_LT(strong, 0.8 * gaussian_mi(8, 0.5)) << "seed " << seed;
    std::printf(
        "seed %d: KDE on 100 pairs: independent %.3f, rho 0.5 %.3f; KSG on 1,000: independent %.3f, "
        "rho 0.2 %.3f, rho 0.5 %.3f\n",
        static_cast<int>(seed), ind.mi, dep.mi, none, weak, strong);
  }
}
