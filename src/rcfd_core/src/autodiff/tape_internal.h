// rcfd_core (private): helpers shared by the tape's forward ops and its backward pass.
#pragma once

#include <omp.h>

#include <algorithm>
#include <exception>
#include <stdexcept>
#include <type_traits>
#include <utility>

#include "rcfd_core/autodiff/gemm.h"
#include "rcfd_core/autodiff/tensor.h"

namespace rcfd::tape_detail {

// rcfd's own kernels take dst = op(a) op(b) on a float tape: a bf16 kernel where bf16 products
// were asked for and the product is large enough (gemm.h), else the float32 kernel of the CPU
// where it fits; otherwise Eigen computes it (and reports any shape mismatch)
enum class FastKind { kEigen, kBf16, kF32 };

template <typename T, typename MA, typename MB, typename MD>
FastKind fast_kind(bool ta, const MA& a, bool tb, const MB& b, const MD& dst) {
  if constexpr (!std::is_same_v<T, float>) {
    return FastKind::kEigen;
  } else {
    const Eigen::Index m = ta ? a.cols() : a.rows(), k = ta ? a.rows() : a.cols();
    const Eigen::Index kb = tb ? b.cols() : b.rows(), n = tb ? b.rows() : b.cols();
    if (k != kb || dst.rows() != m || dst.cols() != n) return FastKind::kEigen;
    if (effective_matmul_precision() == MatmulPrecision::kBf16 && bf16_worthwhile(m, n, k)) return FastKind::kBf16;
    if (f32_kernel() != F32Kernel::kEigen && f32_worthwhile(m, n, k)) return FastKind::kF32;
    return FastKind::kEigen;
  }
}

template <typename MA, typename MB, typename MD>
void fast_run(FastKind kind, bool ta, const MA& a, bool tb, const MB& b, MD&& dst, bool accumulate,
              const float* bias = nullptr, bool relu = false) {
  auto* f = kind == FastKind::kBf16 ? &gemm_bf16 : &gemm_f32;
  f(ta, tb, static_cast<int>(dst.rows()), static_cast<int>(dst.cols()), static_cast<int>(ta ? a.rows() : a.cols()),
    a.data(), static_cast<int>(a.outerStride()), b.data(), static_cast<int>(b.outerStride()), dst.data(),
    static_cast<int>(dst.outerStride()), accumulate, bias, relu);
}

// dst = op(a) op(b), or += when accumulate, on rcfd's kernels where it fits, then + bias per row
// of dst and the rectifier when asked; false: left to Eigen (and nothing done)
template <typename T, typename MA, typename MB, typename MD>
bool fast_product(bool ta, const MA& a, bool tb, const MB& b, MD&& dst, bool accumulate, const T* bias = nullptr,
                  bool relu = false) {
  const FastKind kind = fast_kind<T>(ta, a, tb, b, dst);
  if (kind == FastKind::kEigen) return false;
  if constexpr (std::is_same_v<T, float>) fast_run(kind, ta, a, tb, b, dst, accumulate, bias, relu);
  return true;
}

// dst = op(a) op(b), written when fresh, else added to: on rcfd's kernels where they fit, else
// Eigen (the ensemble layers' per-member gradient blocks)
template <typename T, bool TA, bool TB, typename MA, typename MB, typename MD>
void product_into(const MA& a, const MB& b, MD&& dst, bool fresh) {
  if (fast_product<T>(TA, a, TB, b, dst, !fresh)) return;
  auto eigen = [&](const auto& x, const auto& y) {
    if (fresh)
      dst.noalias() = x * y;
    else
      dst.noalias() += x * y;
  };
  if constexpr (TA && TB)
    eigen(a.transpose(), b.transpose());
  else if constexpr (TA)
    eigen(a.transpose(), b);
  else if constexpr (TB)
    eigen(a, b.transpose());
  else
    eigen(a, b);
}

// threads for a loop over `members` independent m x n x k products (an ensemble's layers): Eigen's
// thread count outside a parallel region, for products worth a fork (64^3 and up); else 1
inline int member_threads(int members, Eigen::Index m, Eigen::Index n, Eigen::Index k) {
  if (members < 2 || m * n * k < 64 * 64 * 64 || omp_in_parallel()) return 1;
  return std::min(members, Eigen::nbThreads());
}

// runs f(0) .. f(count - 1) on `threads` OpenMP threads (serially, without OpenMP, for one)
template <typename F>
void for_members(int count, int threads, F&& f) {
  if (threads <= 1) {
    for (int i = 0; i < count; ++i) f(i);
    return;
  }
  // an exception must not leave an OpenMP region: the first is kept and rethrown after it
  std::exception_ptr first;
#pragma omp parallel for num_threads(threads) schedule(static)
  for (int i = 0; i < count; ++i) {
    try {
      f(i);
    } catch (...) {
#pragma omp critical(rcfd_for_members)
      if (!first) first = std::current_exception();
    }
  }
  if (first) std::rethrow_exception(first);
}

// coefficient-wise ops split their columns over Eigen's threads from this many coefficients on
// (a fork of two spinning OpenMP threads costs a few microseconds; 32k coefficients of the
// cheapest op take about ten)
constexpr Eigen::Index kColumnChunkCoefficients = Eigen::Index{1} << 15;

// threads for a coefficient-wise pass over a rows x cols matrix: 1 below the size above, inside a
// parallel region or with one Eigen thread
inline int column_threads(Eigen::Index rows, Eigen::Index cols) {
  if (cols < 2 || rows * cols < kColumnChunkCoefficients || omp_in_parallel()) return 1;
  return static_cast<int>(std::min<Eigen::Index>(Eigen::nbThreads(), cols));
}

// f(first column, column count) over contiguous column ranges, one per thread of column_threads:
// every coefficient is computed as the one-thread pass computes it, so the result does not depend
// on the thread count
template <typename F>
void for_column_chunks(Eigen::Index rows, Eigen::Index cols, F&& f) {
  const int threads = column_threads(rows, cols);
  if (threads <= 1) {
    f(Eigen::Index{0}, cols);
    return;
  }
  for_members(threads, threads, [&](int t) {
    const Eigen::Index c0 = cols * t / threads, c1 = cols * (t + 1) / threads;
    f(c0, c1 - c0);
  });
}

// whether an Eigen expression is coefficient-wise (each coefficient reads only coefficients, no
// product or reduction is evaluated on access), so that a block of it may be evaluated alone
template <typename E>
struct coefficient_wise : std::false_type {};
template <typename E>
struct coefficient_wise<const E> : coefficient_wise<E> {};
template <typename S, int R, int C, int O, int MR, int MC>
struct coefficient_wise<Eigen::Matrix<S, R, C, O, MR, MC>> : std::true_type {};
template <typename S, int R, int C, int O, int MR, int MC>
struct coefficient_wise<Eigen::Array<S, R, C, O, MR, MC>> : std::true_type {};
template <typename X>
struct coefficient_wise<Eigen::MatrixWrapper<X>> : coefficient_wise<X> {};
template <typename X>
struct coefficient_wise<Eigen::ArrayWrapper<X>> : coefficient_wise<X> {};
template <typename X>
struct coefficient_wise<Eigen::Transpose<X>> : coefficient_wise<X> {};
template <typename X, int R, int C, bool I>
struct coefficient_wise<Eigen::Block<X, R, C, I>> : coefficient_wise<X> {};
template <typename X, int R, int C>
struct coefficient_wise<Eigen::Replicate<X, R, C>> : coefficient_wise<X> {};
template <typename Op, typename X>
struct coefficient_wise<Eigen::CwiseNullaryOp<Op, X>> : std::true_type {};
template <typename Op, typename X>
struct coefficient_wise<Eigen::CwiseUnaryOp<Op, X>> : coefficient_wise<X> {};
template <typename Op, typename L, typename R>
struct coefficient_wise<Eigen::CwiseBinaryOp<Op, L, R>>
    : std::bool_constant<coefficient_wise<L>::value && coefficient_wise<R>::value> {};
template <typename C, typename A, typename B>
struct coefficient_wise<Eigen::Select<C, A, B>>
    : std::bool_constant<coefficient_wise<C>::value && coefficient_wise<A>::value && coefficient_wise<B>::value> {};

enum Bcast : int { kSame = 0, kColVec = 1, kRowVec = 2, kScalar = 3 };

// calls f with columns [c0, c0 + n) of b expanded (lazily) to the r-row result according to the
// broadcast mode. The vectorwise replicate keeps the factor along the vector's own length at 1 at
// compile time: the general replicate(r, c) takes an integer modulo per coefficient and does not
// vectorise (it was 14 % of a Decision Transformer step, in the layer norms' gains)
template <typename T, typename F>
void with_bcast_cols(int mode, const Mat<T>& b, Eigen::Index r, Eigen::Index c0, Eigen::Index n, F&& f) {
  switch (mode) {
    case kSame:
      f(b.middleCols(c0, n).array());
      break;
    case kColVec:
      f(b.col(0).array().rowwise().replicate(n));
      break;
    case kRowVec:
      f(b.row(0).segment(c0, n).array().colwise().replicate(r));
      break;
    case kScalar:
      f(Eigen::Array<T, Eigen::Dynamic, Eigen::Dynamic>::Constant(r, n, b(0, 0)));
      break;
    default:
      throw std::logic_error("bad broadcast mode");
  }
}

// ... and with all c columns
template <typename T, typename F>
void with_bcast(int mode, const Mat<T>& b, Eigen::Index r, Eigen::Index c, F&& f) {
  with_bcast_cols<T>(mode, b, r, 0, c, std::forward<F>(f));
}

}  // namespace rcfd::tape_detail
