// rcfd_core: the tape's shape and normalisation ops (slices, concatenation, gather, softmax,
// layer norm, L2 normalisation, quantile); their backward is in tape_backward.cpp.
#include <algorithm>
#include <cmath>

#include "rcfd_core/autodiff/tape.h"
#include "tape_accumulate.h"
#include "tape_internal.h"

namespace rcfd {

using namespace tape_detail;

template <typename T>
Var Tape<T>::slice_rows(Var a, int start, int count) {
  const Matrix& A = value(a);
  if (start < 0 || count < 0 || start + count > A.rows())
    throw std::invalid_argument("slice_rows: rows [" + std::to_string(start) + ", " + std::to_string(start + count) +
                                ") outside 0.." + std::to_string(A.rows()));
  Node& n = push(Op::kSliceRows, a.id);
  n.i0 = start;
  n.own_val = A.middleRows(start, count);
  return finish(n);
}

template <typename T>
Var Tape<T>::slice_cols(Var a, int start, int count) {
  const Matrix& A = value(a);
  if (start < 0 || count < 0 || start + count > A.cols())
    throw std::invalid_argument("slice_cols: columns [" + std::to_string(start) + ", " + std::to_string(start + count) +
                                ") outside 0.." + std::to_string(A.cols()));
  Node& n = push(Op::kSliceCols, a.id);
  n.i0 = start;
  n.own_val = A.middleCols(start, count);
  return finish(n);
}

template <typename T>
Var Tape<T>::concat_rows(const std::vector<Var>& parts) {
  if (parts.empty()) throw std::invalid_argument("concat_rows: no parts");
  Eigen::Index rows = 0;
  const Eigen::Index cols = value(parts[0]).cols();
  for (Var p : parts) {
    if (value(p).cols() != cols)
      shape_error("concat_rows part", std::to_string(cols) + " columns", value(p).rows(), value(p).cols());
    rows += value(p).rows();
  }
  Node& n = push(Op::kConcatRows);
  n.own_val.resize(rows, cols);
  Eigen::Index r = 0;
  for (Var p : parts) {
    n.inputs.push_back(p.id);
    n.requires_grad = n.requires_grad || node(p).requires_grad;
    n.own_val.middleRows(r, value(p).rows()) = value(p);
    r += value(p).rows();
  }
  return finish(n);
}

template <typename T>
Var Tape<T>::concat_cols(const std::vector<Var>& parts) {
  if (parts.empty()) throw std::invalid_argument("concat_cols: no parts");
  Eigen::Index cols = 0;
  const Eigen::Index rows = value(parts[0]).rows();
  for (Var p : parts) {
    if (value(p).rows() != rows)
      shape_error("concat_cols part", std::to_string(rows) + " rows", value(p).rows(), value(p).cols());
    cols += value(p).cols();
  }
  Node& n = push(Op::kConcatCols);
  n.own_val.resize(rows, cols);
  Eigen::Index c = 0;
  for (Var p : parts) {
    n.inputs.push_back(p.id);
    n.requires_grad = n.requires_grad || node(p).requires_grad;
    n.own_val.middleCols(c, value(p).cols()) = value(p);
    c += value(p).cols();
  }
  return finish(n);
}

template <typename T>
Var Tape<T>::gather_cols(Var a, const std::vector<int>& index) {
  const Matrix& A = value(a);
  Node& n = push(Op::kGatherCols, a.id);
  n.own_val.resize(A.rows(), static_cast<Eigen::Index>(index.size()));
  for (size_t j = 0; j < index.size(); ++j) {
    if (index[j] < 0 || index[j] >= A.cols())
      throw std::out_of_range("gather_cols: index " + std::to_string(index[j]) + " outside 0.." +
                              std::to_string(A.cols() - 1));
    n.own_val.col(static_cast<Eigen::Index>(j)) = A.col(index[j]);
  }
  n.index.assign(index.begin(), index.end());
  return finish(n);
}

template <typename T>
Var Tape<T>::softmax(Var a) {
  const Matrix& X = value(a);
  Node& n = push(Op::kSoftmax, a.id);
  Matrix& Y = n.own_val;
  Y.resize(X.rows(), X.cols());
  // y = exp(x - max) / sum exp(x - max), per column
  for (Eigen::Index j = 0; j < X.cols(); ++j) {
    Y.col(j) = (X.col(j).array() - X.col(j).maxCoeff()).exp();
    Y.col(j) /= Y.col(j).sum();
  }
  return finish(n);
}

template <typename T>
Var Tape<T>::log_softmax(Var a) {
  const Matrix& X = value(a);
  Node& n = push(Op::kLogSoftmax, a.id);
  Matrix& Y = n.own_val;
  Y.resize(X.rows(), X.cols());
  // y = x - logsumexp(x), per column
  for (Eigen::Index j = 0; j < X.cols(); ++j) {
    const T m = X.col(j).maxCoeff();
    const T lse = m + std::log((X.col(j).array() - m).exp().sum());
    Y.col(j).array() = X.col(j).array() - lse;
  }
  return finish(n);
}

template <typename T>
Var Tape<T>::logsumexp(Var a) {
  const Matrix& X = value(a);
  Node& n = push(Op::kLogSumExp, a.id);
  n.own_val.resize(1, X.cols());
  for (Eigen::Index j = 0; j < X.cols(); ++j) {
    const T m = X.col(j).maxCoeff();
    n.own_val(0, j) = m + std::log((X.col(j).array() - m).exp().sum());
  }
  return finish(n);
}

template <typename T>
Var Tape<T>::layer_norm(Var a, T eps) {
  const Matrix& X = value(a);
  Node& n = push(Op::kLayerNorm, a.id);
  n.s0 = eps;
  Matrix &Y = n.own_val, &inv_std = n.aux2;
  Y.resize(X.rows(), X.cols());
  inv_std.resize(1, X.cols());
  // y = (x - mean) / sqrt(var + eps), biased variance over the rows of each column (large inputs
  // in column ranges on Eigen's threads)
  for_column_chunks(X.rows(), X.cols(), [&](Eigen::Index c0, Eigen::Index nc) {
    for (Eigen::Index j = c0; j < c0 + nc; ++j) {
      const T mu = X.col(j).mean();
      Y.col(j).array() = X.col(j).array() - mu;
      const T var = Y.col(j).squaredNorm() / static_cast<T>(X.rows());
      inv_std(0, j) = T(1) / std::sqrt(var + eps);
      Y.col(j) *= inv_std(0, j);
    }
  });
  return finish(n);
}

template <typename T>
Var Tape<T>::l2_normalize(Var a, T eps) {
  const Matrix& X = value(a);
  Node& n = push(Op::kL2Normalize, a.id);
  n.s0 = eps;
  Matrix &Y = n.own_val, &norm = n.aux;
  norm.resize(1, X.cols());
  // y = x / max(||x||, eps), per column
  norm.noalias() = X.colwise().norm();
  norm = norm.cwiseMax(eps);
  Y.resize(X.rows(), X.cols());
  Y.array() = X.array().rowwise() / norm.row(0).array();
  return finish(n);
}

template <typename T>
Var Tape<T>::quantile(Var a, T q) {
  const Matrix& X = value(a);
  if (!(q >= 0 && q <= 1)) throw std::invalid_argument("quantile: q must be in [0, 1]");
  const auto rows = static_cast<int>(X.rows());
  Node& n = push(Op::kQuantile, a.id);
  // pos = q (N - 1); y = (1 - w) x_(lo) + w x_(hi), lo = floor(pos), hi = lo + 1, w = pos - lo
  const T pos = q * static_cast<T>(rows - 1);
  const int lo = std::min(static_cast<int>(std::floor(pos)), rows - 1);
  const int hi = std::min(lo + 1, rows - 1);
  const T w = pos - static_cast<T>(lo);
  n.s0 = w;
  n.index.resize(2 * static_cast<size_t>(X.cols()));
  n.inputs.resize(static_cast<size_t>(rows));  // sort scratch
  n.own_val.resize(1, X.cols());
  for (Eigen::Index j = 0; j < X.cols(); ++j) {
    for (int i = 0; i < rows; ++i) n.inputs[static_cast<size_t>(i)] = i;
    // stable insertion sort of the (few) ensemble members; std::stable_sort would allocate
    for (int i = 1; i < rows; ++i) {
      const int r = n.inputs[static_cast<size_t>(i)];
      int k = i - 1;
      for (; k >= 0 && X(n.inputs[static_cast<size_t>(k)], j) > X(r, j); --k)
        n.inputs[static_cast<size_t>(k) + 1] = n.inputs[static_cast<size_t>(k)];
      n.inputs[static_cast<size_t>(k) + 1] = r;
    }
    const int rlo = n.inputs[static_cast<size_t>(lo)], rhi = n.inputs[static_cast<size_t>(hi)];
    n.index[2 * static_cast<size_t>(j)] = rlo;
    n.index[2 * static_cast<size_t>(j) + 1] = rhi;
    n.own_val(0, j) = (T(1) - w) * X(rlo, j) + w * X(rhi, j);
  }
  n.inputs.clear();
  return finish(n);
}

// the members defined here, for the two tapes (the rest of Tape is instantiated in tape.cpp)
#define RCFD_TAPE_SHAPE_OPS(T)                                     \
  template Var Tape<T>::slice_rows(Var, int, int);                 \
  template Var Tape<T>::slice_cols(Var, int, int);                 \
  template Var Tape<T>::concat_rows(const std::vector<Var>&);      \
  template Var Tape<T>::concat_cols(const std::vector<Var>&);      \
  template Var Tape<T>::gather_cols(Var, const std::vector<int>&); \
  template Var Tape<T>::softmax(Var);                              \
  template Var Tape<T>::log_softmax(Var);                          \
  template Var Tape<T>::logsumexp(Var);                            \
  template Var Tape<T>::layer_norm(Var, T);                        \
  template Var Tape<T>::l2_normalize(Var, T);                      \
  template Var Tape<T>::quantile(Var, T);
RCFD_TAPE_SHAPE_OPS(float)
RCFD_TAPE_SHAPE_OPS(double)
#undef RCFD_TAPE_SHAPE_OPS

}  // namespace rcfd
