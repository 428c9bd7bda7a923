// rcfd_core: float32 matrix products with AVX-512 or AVX2 + FMA, chosen at run time (see gemm.h).
//
// C (m x n, column-major) = op(A) op(B). Register blocks of C (AVX-512: 32 rows x 8 columns in 16
// vector accumulators; AVX2: 16 x 6 in 12) run the whole k loop: each step loads a column of
// op(A)'s block (two vectors) and broadcasts one element of op(B) per column. Neither factor needs
// packing when op(A)'s columns are contiguous (A not transposed): the loads read A in place, and
// the broadcasts read B in place either way (a column of B, or with tb a row of 8 contiguous
// elements per k). A transposed A is first copied into 32- (16-) row panels. The bias and
// rectifier of a linear layer are applied on the way to memory, as the bf16 kernels do.
//
// Each kernel is compiled for its instruction set by target attributes, so a portable build
// carries both; they are called only after their feature check.
#include <cpuid.h>
#include <immintrin.h>
#include <omp.h>

#include <Eigen/Core>
#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "cpu_features.h"
#include "rcfd_core/autodiff/gemm.h"

namespace rcfd {

namespace {

bool detect_avx2_fma() {
  unsigned a = 0, b = 0, c = 0, d = 0;
  if (!__get_cpuid(1, &a, &b, &c, &d) || !(c & (1u << 12))) return false;          // FMA
  if (!__get_cpuid_count(7, 0, &a, &b, &c, &d) || !(b & (1u << 5))) return false;  // AVX2
  return cpu_detail::os_saves(0x6u);                                               // SSE and AVX state
}

bool detect_avx512f() {
  unsigned a = 0, b = 0, c = 0, d = 0;
  if (!__get_cpuid_count(7, 0, &a, &b, &c, &d) || !(b & (1u << 16))) return false;  // AVX-512F
  return cpu_detail::os_saves(0xE6u);
}

#define RCFD_F32_AVX512 __attribute__((target("avx512f,fma")))
#define RCFD_F32_AVX2 __attribute__((target("avx2,fma")))

// op(A) transposed into panels of `mr` rows: panel p holds, for each k, rows p mr .. p mr + mr - 1
// (zero past m); element (i, l) of op(A) is A[l + i lda]
void pack_transposed(int m, int k, int mr, const float* A, int lda, std::vector<float>& out) {
  const int panels = (m + mr - 1) / mr;
  // k is at most 256 here (chunked): room for 1,024 rows from the start, so that steady training
  // steps do not grow it whichever thread a product lands on
  if (out.capacity() == 0) out.reserve(static_cast<size_t>(1024) * 256);
  out.resize(static_cast<size_t>(panels) * k * mr);
  for (int p = 0; p < panels; ++p) {
    float* dst = out.data() + static_cast<size_t>(p) * k * mr;
    const int rows = std::min(mr, m - p * mr);
    for (int r = 0; r < rows; ++r) {
      const float* src = A + static_cast<long>(p * mr + r) * lda;
      for (int l = 0; l < k; ++l) dst[l * mr + r] = src[l];
    }
    for (int r = rows; r < mr; ++r)
      for (int l = 0; l < k; ++l) dst[l * mr + r] = 0.0f;
  }
}

thread_local std::vector<float> t_panel;

// where op(A)'s block of rows q.. and op(B)'s columns p.. are read
struct Operands {
  const float* a;  // op(A)(q + r, l) at a[r + l a_k] (a_k: lda, or mr for a panel)
  long a_k;
  const float* b;  // op(B)(l, p + c) at b[c b_c + l b_k]
  long b_c, b_k;
};

// ---- AVX-512: 32 x 8 ----
template <int NC>
RCFD_F32_AVX512 void block_avx512(const Operands& o, int k, __mmask16 m0, __mmask16 m1, float* d, long ldc,
                                  bool accumulate, const float* bias, bool relu) {
  __m512 acc0[NC], acc1[NC];
#pragma GCC unroll 8
  for (int c = 0; c < NC; ++c) acc0[c] = acc1[c] = _mm512_setzero_ps();
  const float* a = o.a;
  const float* b = o.b;
  for (int l = 0; l < k; ++l, a += o.a_k, b += o.b_k) {
    const __m512 x0 = _mm512_maskz_loadu_ps(m0, a);
    const __m512 x1 = _mm512_maskz_loadu_ps(m1, a + 16);
#pragma GCC unroll 8
    for (int c = 0; c < NC; ++c) {
      const __m512 y = _mm512_set1_ps(b[c * o.b_c]);
      acc0[c] = _mm512_fmadd_ps(x0, y, acc0[c]);
      acc1[c] = _mm512_fmadd_ps(x1, y, acc1[c]);
    }
  }
  const __m512 zero = _mm512_setzero_ps();
  const __m512 bias0 = bias ? _mm512_maskz_loadu_ps(m0, bias) : zero;
  const __m512 bias1 = bias && m1 ? _mm512_maskz_loadu_ps(m1, bias + 16) : zero;
#pragma GCC unroll 8
  for (int c = 0; c < NC; ++c) {
    float* col = d + c * ldc;
    __m512 v0 = acc0[c], v1 = acc1[c];
    if (accumulate) {
      v0 = _mm512_add_ps(_mm512_maskz_loadu_ps(m0, col), v0);
      v1 = _mm512_add_ps(_mm512_maskz_loadu_ps(m1, col + 16), v1);
    }
    if (bias) {
      v0 = _mm512_add_ps(v0, bias0);
      v1 = _mm512_add_ps(v1, bias1);
    }
    if (relu) {
      v0 = _mm512_max_ps(zero, v0);  // NaN stays NaN, as Eigen's cwiseMax(0)
      v1 = _mm512_max_ps(zero, v1);
    }
    _mm512_mask_storeu_ps(col, m0, v0);
    if (m1) _mm512_mask_storeu_ps(col + 16, m1, v1);
  }
}

inline __mmask16 mask16(int valid) {
  return valid >= 16 ? __mmask16(0xFFFF) : __mmask16((1u << (valid > 0 ? valid : 0)) - 1u);
}

// ---- AVX2: 16 x 6 ----
RCFD_F32_AVX2 inline __m256i mask8(int valid) {
  const __m256i idx = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  return _mm256_cmpgt_epi32(_mm256_set1_epi32(valid), idx);  // lane i: i < valid
}

template <int NC>
RCFD_F32_AVX2 void block_avx2(const Operands& o, int k, int rows, float* d, long ldc, bool accumulate,
                              const float* bias, bool relu) {
  __m256 acc0[NC], acc1[NC];
#pragma GCC unroll 8
  for (int c = 0; c < NC; ++c) acc0[c] = acc1[c] = _mm256_setzero_ps();
  const __m256i k0 = mask8(rows), k1 = mask8(rows - 8);
  const bool full = rows >= 16;
  const float* a = o.a;
  const float* b = o.b;
  for (int l = 0; l < k; ++l, a += o.a_k, b += o.b_k) {
    const __m256 x0 = full ? _mm256_loadu_ps(a) : _mm256_maskload_ps(a, k0);
    const __m256 x1 = full ? _mm256_loadu_ps(a + 8) : _mm256_maskload_ps(a + 8, k1);
#pragma GCC unroll 8
    for (int c = 0; c < NC; ++c) {
      const __m256 y = _mm256_broadcast_ss(b + c * o.b_c);
      acc0[c] = _mm256_fmadd_ps(x0, y, acc0[c]);
      acc1[c] = _mm256_fmadd_ps(x1, y, acc1[c]);
    }
  }
  const __m256 zero = _mm256_setzero_ps();
  const __m256 bias0 = bias ? _mm256_maskload_ps(bias, k0) : zero;
  const __m256 bias1 = bias && rows > 8 ? _mm256_maskload_ps(bias + 8, k1) : zero;
#pragma GCC unroll 8
  for (int c = 0; c < NC; ++c) {
    float* col = d + c * ldc;
    __m256 v0 = acc0[c], v1 = acc1[c];
    if (accumulate) {
      v0 = _mm256_add_ps(_mm256_maskload_ps(col, k0), v0);
      v1 = _mm256_add_ps(_mm256_maskload_ps(col + 8, k1), v1);
    }
    if (bias) {
      v0 = _mm256_add_ps(v0, bias0);
      v1 = _mm256_add_ps(v1, bias1);
    }
    if (relu) {
      v0 = _mm256_max_ps(zero, v0);  // NaN stays NaN, as Eigen's cwiseMax(0)
      v1 = _mm256_max_ps(zero, v1);
    }
    _mm256_maskstore_ps(col, k0, v0);
    if (rows > 8) _mm256_maskstore_ps(col + 8, k1, v1);
  }
}

template <int NR, typename Block>
void run_blocks(bool ta, bool tb, int m, int n, int k, int mr, const float* A, int lda, const float* B, int ldb,
                float* C, int ldc, Block&& block) {
  const float* panels = nullptr;
  if (ta) {
    pack_transposed(m, k, mr, A, lda, t_panel);
    panels = t_panel.data();
  }
  for (int q = 0; q < m; q += mr) {
    Operands o;
    if (ta) {
      o.a = panels + static_cast<size_t>(q / mr) * k * mr;
      o.a_k = mr;
    } else {
      o.a = A + q;
      o.a_k = lda;
    }
    for (int p = 0; p < n; p += NR) {
      // op(B)(l, j) = B[l + j ldb], or with tb B[j + l ldb]
      o.b = tb ? B + p : B + static_cast<long>(p) * ldb;
      o.b_c = tb ? 1 : ldb;
      o.b_k = tb ? ldb : 1;
      block(o, q, p, std::min(NR, n - p), C + q + static_cast<long>(p) * ldc);
    }
  }
}

// k in chunks of 256 (each chunk's panel of op(A) and rows of op(B) stay in cache; the sums of
// later chunks are added to C) and, outside a parallel region with Eigen threads to spare, the
// columns of C (or its rows, where it has more) split over the threads; kernel(ta, tb, m, n, k,
// A, lda, B, ldb, C, ldc, accumulate, bias, relu) runs one piece. Every entry's sum runs in the
// same order whatever the split.
template <typename Kernel>
void chunked(bool ta, bool tb, int m, int n, int k, const float* A, int lda, const float* B, int ldb, float* C, int ldc,
             bool accumulate, const float* bias, bool relu, int mr, Kernel&& kernel) {
  constexpr int kc = 256;
  auto piece = [&](int q0, int q1, int p0, int p1) {
    for (int l0 = 0; l0 < k || l0 == 0; l0 += kc) {
      const int kl = std::min(kc, k - l0);
      const bool last = l0 + kc >= k;
      const float* a = ta ? A + l0 + static_cast<long>(q0) * lda : A + q0 + static_cast<long>(l0) * lda;
      const float* b = tb ? B + p0 + static_cast<long>(l0) * ldb : B + l0 + static_cast<long>(p0) * ldb;
      kernel(ta, tb, q1 - q0, p1 - p0, kl, a, lda, b, ldb, C + q0 + static_cast<long>(p0) * ldc, ldc,
             accumulate || l0 > 0, last && bias ? bias + q0 : nullptr, last && relu);
      if (k == 0) break;
    }
  };
  const int threads = Eigen::nbThreads();
  if (threads < 2 || omp_in_parallel() || static_cast<long>(m) * n * k < 128L * 128 * 128) {
    piece(0, m, 0, n);
    return;
  }
  // parts of whole register blocks: columns in multiples of 24 (of 6 and of 8), rows of mr
  if (n >= m) {
    const int units = (n + 23) / 24;
#pragma omp parallel for num_threads(threads) schedule(static)
    for (int t = 0; t < threads; ++t) {
      const int p0 = std::min(n, 24 * (units * t / threads)), p1 = std::min(n, 24 * (units * (t + 1) / threads));
      if (p0 < p1) piece(0, m, p0, p1);
    }
  } else {
    const int units = (m + mr - 1) / mr;
#pragma omp parallel for num_threads(threads) schedule(static)
    for (int t = 0; t < threads; ++t) {
      const int q0 = std::min(m, mr * (units * t / threads)), q1 = std::min(m, mr * (units * (t + 1) / threads));
      if (q0 < q1) piece(q0, q1, 0, n);
    }
  }
}

void kernel_avx512(bool ta, bool tb, int m, int n, int k, const float* A, int lda, const float* B, int ldb, float* C,
                   int ldc, bool accumulate, const float* row_bias, bool relu) {
  run_blocks<8>(ta, tb, m, n, k, 32, A, lda, B, ldb, C, ldc, [&](const Operands& o, int q, int, int nc, float* d) {
    const __mmask16 m0 = mask16(m - q), m1 = mask16(m - q - 16);
    const float* bias = row_bias ? row_bias + q : nullptr;
    switch (nc) {
#define RCFD_CASE(N) \
  case N:            \
    return block_avx512<N>(o, k, m0, m1, d, ldc, accumulate, bias, relu);
      RCFD_CASE(1)
      RCFD_CASE(2)
      RCFD_CASE(3)
      RCFD_CASE(4)
      RCFD_CASE(5)
      RCFD_CASE(6)
      RCFD_CASE(7)
      RCFD_CASE(8)
#undef RCFD_CASE
    }
  });
}

void kernel_avx2(bool ta, bool tb, int m, int n, int k, const float* A, int lda, const float* B, int ldb, float* C,
                 int ldc, bool accumulate, const float* row_bias, bool relu) {
  run_blocks<6>(ta, tb, m, n, k, 16, A, lda, B, ldb, C, ldc, [&](const Operands& o, int q, int, int nc, float* d) {
    const int rows = std::min(16, m - q);
    const float* bias = row_bias ? row_bias + q : nullptr;
    switch (nc) {
#define RCFD_CASE(N) \
  case N:            \
    return block_avx2<N>(o, k, rows, d, ldc, accumulate, bias, relu);
      RCFD_CASE(1)
      RCFD_CASE(2)
      RCFD_CASE(3)
      RCFD_CASE(4)
      RCFD_CASE(5)
      RCFD_CASE(6)
#undef RCFD_CASE
    }
  });
}

}  // namespace

bool avx512f_available() {
  static const bool ok = detect_avx512f();
  return ok;
}

bool avx2_fma_available() {
  static const bool ok = detect_avx2_fma();
  return ok;
}

namespace {
std::atomic<int> g_forced_f32{-1};  // -1: the best available
}

F32Kernel best_f32_kernel() {
  if (avx512f_available()) return F32Kernel::kAvx512;
  if (avx2_fma_available()) return F32Kernel::kAvx2;
  return F32Kernel::kEigen;
}

F32Kernel f32_kernel() {
  const int f = g_forced_f32.load(std::memory_order_relaxed);
  return f < 0 ? best_f32_kernel() : static_cast<F32Kernel>(f);
}

bool f32_kernel_available(F32Kernel k) {
  switch (k) {
    case F32Kernel::kAvx512:
      return avx512f_available();
    case F32Kernel::kAvx2:
      return avx2_fma_available();
    case F32Kernel::kEigen:
      return true;
  }
  return false;
}

void set_f32_kernel(F32Kernel k) {
  if (!f32_kernel_available(k))
    throw std::invalid_argument(std::string("float32 kernel ") + f32_kernel_name(k) + ": this CPU or OS lacks it");
  g_forced_f32.store(static_cast<int>(k), std::memory_order_relaxed);
}

void reset_f32_kernel() { g_forced_f32.store(-1, std::memory_order_relaxed); }

const char* f32_kernel_name(F32Kernel k) {
  switch (k) {
    case F32Kernel::kAvx512:
      return "avx512";
    case F32Kernel::kAvx2:
      return "avx2-fma";
    case F32Kernel::kEigen:
      return "eigen";
  }
  return "eigen";
}

F32Kernel parse_f32_kernel(const std::string& s) {
  if (s == "avx512") return F32Kernel::kAvx512;
  if (s == "avx2-fma") return F32Kernel::kAvx2;
  if (s == "eigen") return F32Kernel::kEigen;
  throw std::invalid_argument("float32 kernel: expected avx512, avx2-fma or eigen, got '" + s + "'");
}

bool f32_worthwhile(long m, long n, long k) { return m >= 8 && n >= 8 && k >= 1; }

void gemm_f32(bool ta, bool tb, int m, int n, int k, const float* A, int lda, const float* B, int ldb, float* C,
              int ldc, bool accumulate, const float* row_bias, bool relu) {
  switch (f32_kernel()) {
    case F32Kernel::kAvx512:
      gemm_f32_avx512(ta, tb, m, n, k, A, lda, B, ldb, C, ldc, accumulate, row_bias, relu);
      return;
    case F32Kernel::kAvx2:
      gemm_f32_avx2(ta, tb, m, n, k, A, lda, B, ldb, C, ldc, accumulate, row_bias, relu);
      return;
    case F32Kernel::kEigen:
      break;
  }
  throw std::logic_error("gemm_f32: no float32 kernel chosen (Eigen computes the product)");
}

void gemm_f32_avx512(bool ta, bool tb, int m, int n, int k, const float* A, int lda, const float* B, int ldb, float* C,
                     int ldc, bool accumulate, const float* row_bias, bool relu) {
  if (!avx512f_available()) throw std::logic_error("gemm_f32_avx512: this CPU or OS offers no AVX-512");
  if (m <= 0 || n <= 0) return;
  chunked(ta, tb, m, n, k, A, lda, B, ldb, C, ldc, accumulate, row_bias, relu, 32, kernel_avx512);
}

void gemm_f32_avx2(bool ta, bool tb, int m, int n, int k, const float* A, int lda, const float* B, int ldb, float* C,
                   int ldc, bool accumulate, const float* row_bias, bool relu) {
  if (!avx2_fma_available()) throw std::logic_error("gemm_f32_avx2: this CPU or OS offers no AVX2 with FMA");
  if (m <= 0 || n <= 0) return;
  chunked(ta, tb, m, n, k, A, lda, B, ldb, C, ldc, accumulate, row_bias, relu, 16, kernel_avx2);
}

}  // namespace rcfd
