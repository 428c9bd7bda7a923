// rcfd_core: the quantiles RCFD's calibration reads its thresholds from.
#pragma once

#include <vector>

namespace rcfd {

/// The q-quantile of v (linear interpolation between order statistics); 0 for an empty v.
float quantile_of(std::vector<float> v, double q);

/// The inverse standard normal CDF (Acklam's rational approximation, |error| < 1.2e-9).
double normal_quantile(double p);

/// x with P(X > x) = alpha for X ~ Gamma(k, 1), k a positive integer (the sum of k independent
/// unit exponentials: P(X > x) = e^-x sum_{i<k} x^i / i!); bisection to double precision.
double erlang_upper_quantile(int k, double alpha);

}  // namespace rcfd
