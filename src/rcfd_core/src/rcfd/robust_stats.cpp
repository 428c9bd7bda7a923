// rcfd_core: quantiles for RCFD's calibration (see robust_stats.h).
#include "rcfd_core/rcfd/robust_stats.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace rcfd {

float quantile_of(std::vector<float> v, double q) {
  if (v.empty()) return 0.0f;
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(lo + 1, v.size() - 1);
  const double w = pos - static_cast<double>(lo);
  return static_cast<float>((1 - w) * v[lo] + w * v[hi]);
}

double normal_quantile(double p) {
  // the coefficients and the break point of Acklam's approximation
  static const double a[] = {-3.969683028665376e+01, 2.209460984245205e+02,  -2.759285104469687e+02,
                             1.383577518672690e+02,  -3.066479806614716e+01, 2.506628277459239e+00};
  static const double b[] = {-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
                             6.680131188771972e+01, -1.328068155288572e+01};
  static const double c[] = {-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
                             -2.549732539343734e+00, 4.374664141464968e+00,  2.938163982698783e+00};
  static const double d[] = {7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00,
                             3.754408661907416e+00};
  const double pl = 0.02425;  // below it (and above 1 - pl) the tail formula
  if (p < pl) {
    const double q = std::sqrt(-2 * std::log(p));
    return (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
           ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1);
  }
  if (p > 1 - pl) return -normal_quantile(1 - p);
  const double q = p - 0.5, r = q * q;
  return (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
         (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1);
}

double erlang_upper_quantile(int k, double alpha) {
  if (k < 1 || !(alpha > 0 && alpha < 1))
    throw std::invalid_argument("erlang_upper_quantile: k must be positive and alpha in (0, 1)");
  const auto tail = [k](double x) {
    double term = 1, sum = 1;
    for (int i = 1; i < k; ++i) {
      term *= x / i;
      sum += term;
    }
    return std::exp(-x) * sum;
  };
  double lo = 0, hi = 1;
  while (tail(hi) > alpha) hi *= 2;
  for (int it = 0; it < 200 && hi - lo > 1e-12 * hi; ++it) {
    const double mid = 0.5 * (lo + hi);
    (tail(mid) > alpha ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

}  // namespace rcfd
