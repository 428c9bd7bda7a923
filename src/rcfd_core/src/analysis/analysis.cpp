// rcfd_core: KDE and KSG mutual information (see analysis.h).
#include "rcfd_core/analysis/analysis.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace rcfd {

namespace {
MatD standardise(const MatD& x) {
  MatD y = x;
  for (Eigen::Index r = 0; r < x.rows(); ++r) {
    const double m = x.row(r).mean();
    const double sd = std::sqrt((x.row(r).array() - m).square().mean());
    y.row(r) = (x.row(r).array() - m) / (sd > 1e-12 ? sd : 1.0);
  }
  return y;
}

double log_sum_exp(const std::vector<double>& v) {
  double mx = -std::numeric_limits<double>::infinity();
  for (double x : v) mx = std::max(mx, x);
  if (!std::isfinite(mx)) return mx;
  double s = 0;
  for (double x : v) s += std::exp(x - mx);
  return mx + std::log(s);
}
}  // namespace

std::vector<double> kde_loo_log_density(const MatD& x, double h) {
  const Eigen::Index d = x.rows(), n = x.cols();
  if (n < 2) throw std::invalid_argument("KDE: need at least 2 samples");
  const double norm = -0.5 * static_cast<double>(d) * std::log(2 * M_PI * h * h) - std::log(static_cast<double>(n - 1));
  std::vector<double> out(static_cast<size_t>(n)), terms;
  terms.reserve(static_cast<size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) {
    terms.clear();
    for (Eigen::Index k = 0; k < n; ++k)
      if (k != i) terms.push_back(-0.5 * (x.col(i) - x.col(k)).squaredNorm() / (h * h));
    out[static_cast<size_t>(i)] = norm + log_sum_exp(terms);
  }
  return out;
}

double kde_cv_bandwidth(const MatD& x) {
  double best_h = 1.0, best = -std::numeric_limits<double>::infinity();
  for (int k = 0; k < 40; ++k) {
    const double h = 0.05 * std::pow(10.0, 2.0 * k / 39.0);  // 0.05 .. 5
    double ll = 0;
    for (double v : kde_loo_log_density(x, h)) ll += v;
    if (ll > best) {
      best = ll;
      best_h = h;
    }
  }
  return best_h;
}

MiResult kde_mutual_information(const MatD& c, const MatD& n, int bootstrap, uint64_t seed) {
  if (c.cols() != n.cols()) throw std::invalid_argument("MI: c and n need the same number of samples");
  MiResult r;
  r.samples = static_cast<int>(c.cols());
  r.bootstrap = bootstrap;
  const MatD cs = standardise(c), ns = standardise(n);
  MatD joint(cs.rows() + ns.rows(), cs.cols());
  joint << cs, ns;
  r.h_joint = kde_cv_bandwidth(joint);
  r.h_c = kde_cv_bandwidth(cs);
  r.h_n = kde_cv_bandwidth(ns);
  const auto lj = kde_loo_log_density(joint, r.h_joint), lc = kde_loo_log_density(cs, r.h_c),
             ln = kde_loo_log_density(ns, r.h_n);
  std::vector<double> t(lj.size());
  for (size_t i = 0; i < t.size(); ++i) t[i] = lj[i] - lc[i] - ln[i];
  double s = 0;
  for (double v : t) s += v;
  r.mi = s / static_cast<double>(t.size());
  if (bootstrap > 0) {
    Rng rng(seed);
    std::vector<double> means;
    for (int b = 0; b < bootstrap; ++b) {
      double m = 0;
      for (size_t i = 0; i < t.size(); ++i) m += t[rng.index(t.size())];
      means.push_back(m / static_cast<double>(t.size()));
    }
    std::sort(means.begin(), means.end());
    r.ci_low = means[static_cast<size_t>(0.025 * (means.size() - 1))];
    r.ci_high = means[static_cast<size_t>(0.975 * (means.size() - 1))];
    double mm = 0;
    for (double v : means) mm += v;
    mm /= static_cast<double>(means.size());
    double var = 0;
    for (double v : means) var += (v - mm) * (v - mm);
    r.boot_sd = std::sqrt(var / static_cast<double>(means.size()));
  }
  return r;
}

namespace {
// psi(n) for n = 0 .. N (entry 0 unused): psi(1) = -gamma, psi(n + 1) = psi(n) + 1 / n
std::vector<double> digamma_table(Eigen::Index N) {
  std::vector<double> psi(static_cast<size_t>(N + 1), 0.0);
  if (N >= 1) psi[1] = -0.57721566490153286;
  for (size_t n = 1; n + 1 < psi.size(); ++n) psi[n + 1] = psi[n] + 1.0 / static_cast<double>(n);
  return psi;
}
}  // namespace

double ksg_mutual_information(const MatD& x, const MatD& y, int k) {
  const Eigen::Index N = x.cols();
  if (y.cols() != N) throw std::invalid_argument("KSG: x and y need the same number of samples");
  if (k < 1 || N <= k) throw std::invalid_argument("KSG: need k >= 1 and more than k samples");
  const MatD xs = standardise(x), ys = standardise(y);
  // max-norm distances in x and in y, each pair once
  MatD dx(N, N), dy(N, N);
  for (Eigen::Index i = 0; i < N; ++i)
    for (Eigen::Index j = i; j < N; ++j) {
      dx(i, j) = dx(j, i) = (xs.col(i) - xs.col(j)).cwiseAbs().maxCoeff();
      dy(i, j) = dy(j, i) = (ys.col(i) - ys.col(j)).cwiseAbs().maxCoeff();
    }
  const std::vector<double> psi = digamma_table(N);
  std::vector<double> dz(static_cast<size_t>(N - 1));
  double acc = 0;
  for (Eigen::Index i = 0; i < N; ++i) {
    size_t m = 0;
    for (Eigen::Index j = 0; j < N; ++j)
      if (j != i) dz[m++] = std::max(dx(i, j), dy(i, j));
    std::nth_element(dz.begin(), dz.begin() + (k - 1), dz.end());
    const double eps = dz[static_cast<size_t>(k - 1)];
    size_t nx = 0, ny = 0;
    for (Eigen::Index j = 0; j < N; ++j) {
      if (j == i) continue;
      nx += dx(i, j) < eps;
      ny += dy(i, j) < eps;
    }
    acc += psi[nx + 1] + psi[ny + 1];  // nx, ny <= N - 1
  }
  return psi[static_cast<size_t>(k)] + psi[static_cast<size_t>(N)] - acc / static_cast<double>(N);
}

double roc_auc(const std::vector<double>& scores, const std::vector<int>& labels) {
  if (scores.size() != labels.size()) throw std::invalid_argument("ROC AUC: scores and labels differ in length");
  double pos = 0, neg = 0, wins = 0;
  for (size_t i = 0; i < scores.size(); ++i) {
    if (!labels[i]) continue;
    pos += 1;
    for (size_t j = 0; j < scores.size(); ++j) {
      if (labels[j]) continue;
      wins += scores[i] > scores[j] ? 1.0 : scores[i] == scores[j] ? 0.5 : 0.0;
    }
  }
  for (int l : labels) neg += l ? 0 : 1;
  if (pos == 0 || neg == 0) throw std::invalid_argument("ROC AUC: needs a positive and a negative label");
  return wins / (pos * neg);
}

}  // namespace rcfd
