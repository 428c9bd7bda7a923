// Analysis: the KDE mutual information of Gaussians whose answer is known.
#include <gtest/gtest.h>
#include <rcfd_core/analysis/analysis.h>

#include <cmath>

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
