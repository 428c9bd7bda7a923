// rcfd_core: disentanglement metrics for `rcfd analyze`: mutual information between the causal
// features c and the non-causal features n by Gaussian kernel density estimation (RCFD section
// 4.1: 100 state pairs, bandwidth by cross-validation, a 500-fold bootstrap confidence interval),
// and by the Kraskov-Stoegbauer-Grassberger k-nearest-neighbour estimator beside it.
#pragma once

#include <vector>

#include "rcfd_core/autodiff/tensor.h"

namespace rcfd {

struct MiResult {
  double mi = 0;                                // nats
  double ci_low = 0, ci_high = 0, boot_sd = 0;  // 95% percentile interval of the bootstrap
  double h_joint = 0, h_c = 0, h_n = 0;         // bandwidths chosen (standardised units)
  int samples = 0, bootstrap = 0;
};

/// Leave-one-out Gaussian KDE log-density of every column of x (dims x N) with bandwidth h.
std::vector<double> kde_loo_log_density(const MatD& x, double h);

/// Bandwidth maximising the leave-one-out log-likelihood over a log-spaced grid.
double kde_cv_bandwidth(const MatD& x);

/// I(c; n) = mean_i [log p(c_i, n_i) - log p(c_i) - log p(n_i)], each density a leave-one-out
/// product-Gaussian KDE on standardised features with its own cross-validated bandwidth. The
/// bootstrap resamples the per-pair terms (the densities stay fixed), `bootstrap` times.
MiResult kde_mutual_information(const MatD& c, const MatD& n, int bootstrap, uint64_t seed);

/// The k-nearest-neighbour estimator of Kraskov, Stoegbauer and Grassberger (2004, their first):
/// I(x; y) = psi(k) + psi(N) - mean_i [psi(n_x(i) + 1) + psi(n_y(i) + 1)], with eps_i the max-norm
/// distance of sample i to its k-th neighbour in the joint space and n_x(i), n_y(i) the samples
/// strictly closer than eps_i in x and in y alone; on standardised features, in nats. Unlike the
/// KDE it needs no bandwidth and its bias stays small as the dimension grows. N > k required.
double ksg_mutual_information(const MatD& x, const MatD& y, int k = 3);

/// Area under the ROC curve of `scores` against 0/1 `labels` (the probability that a random
/// positive outscores a random negative, ties counting half). Needs a positive and a negative.
double roc_auc(const std::vector<double>& scores, const std::vector<int>& labels);

}  // namespace rcfd
