// rcfd_core (private): helpers shared by the tape's forward ops and its backward pass.
#pragma once

#include <omp.h>

#include <algorithm>
#include <exception>
#include <stdexcept>
#include <type_traits>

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

enum Bcast : int { kSame = 0, kColVec = 1, kRowVec = 2, kScalar = 3 };

// calls f with b expanded (lazily) to r x c according to the broadcast mode. The vectorwise
// replicate keeps the factor along the vector's own length at 1 at compile time: the general
// replicate(r, c) takes an integer modulo per coefficient and does not vectorise (it was 14 % of a
// Decision Transformer step, in the layer norms' gains)
template <typename T, typename F>
void with_bcast(int mode, const Mat<T>& b, Eigen::Index r, Eigen::Index c, F&& f) {
  switch (mode) {
    case kSame:
      f(b.array());
      break;
    case kColVec:
      f(b.col(0).array().rowwise().replicate(c));
      break;
    case kRowVec:
      f(b.row(0).array().colwise().replicate(r));
      break;
    case kScalar:
      f(Eigen::Array<T, Eigen::Dynamic, Eigen::Dynamic>::Constant(r, c, b(0, 0)));
      break;
    default:
      throw std::logic_error("bad broadcast mode");
  }
}

}  // namespace rcfd::tape_detail
