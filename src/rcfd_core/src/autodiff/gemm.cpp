// rcfd_core: bf16 matrix products on the AMX tile unit or with AVX512-BF16 (see gemm.h).
//
// The column-major product C = op(A) op(B) is computed as its row-major transpose
// C^T = op(B)^T op(A)^T: rows p of C^T are columns of C, so C's own memory takes the tile stores.
// The left factor L = op(B)^T (n x k) is packed in bf16 rows, the right factor R = op(A)^T (k x m)
// in the tile unit's pair-interleaved ("VNNI") layout, both zero-padded to multiples of 32 and
// stored tile by tile (each 1 KB tile contiguous). One 32 x 32 block of C^T lives in four
// accumulator tiles for the whole k loop.
//
// The AVX512-BF16 kernel reads the same packed factors: a pair word of R holds two consecutive k
// of one row of C, and 16 of them (rows q..q+15) form one vector, so VDPBF16PS against a
// broadcast pair of L (two k of one column of C) adds two products to 16 rows of a column at
// once. A 32 x 8 block of C lives in 16 vector accumulators for the whole k loop.
//
// The AMX and AVX-512 code is enabled per function (target attributes), so a portable build
// (RCFD_NATIVE=OFF) still runs on CPUs without them: each kernel is only called after its
// feature check.
#include "rcfd_core/autodiff/gemm.h"

#include <cpuid.h>
#include <immintrin.h>
#include <omp.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <Eigen/Core>
#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <vector>

#include "cpu_features.h"
#include "rcfd_core/util/names.h"

namespace rcfd {

namespace {

std::atomic<int> g_precision{static_cast<int>(MatmulPrecision::kFloat32)};

bool detect_amx_bf16() {
  unsigned a = 0, b = 0, c = 0, d = 0;
  if (!__get_cpuid_count(7, 0, &a, &b, &c, &d)) return false;
  const bool avx512f = b & (1u << 16), avx512bw = b & (1u << 30);
  const bool amx_bf16 = d & (1u << 22), amx_tile = d & (1u << 24);
  if (!__get_cpuid_count(7, 1, &a, &b, &c, &d)) return false;
  const bool avx512_bf16 = a & (1u << 5);
  if (!(avx512f && avx512bw && amx_bf16 && amx_tile && avx512_bf16)) return false;
#ifdef SYS_arch_prctl
  // Linux hands out the (large) tile register state only on request
  constexpr long kArchReqXcompPerm = 0x1023, kXfeatureXtiledata = 18;
  return syscall(SYS_arch_prctl, kArchReqXcompPerm, kXfeatureXtiledata) == 0;
#else
  return false;
#endif
}

// AVX-512 F/BW/VL and AVX512-BF16 in CPUID, and the OS saving the vector state (XCR0: SSE, AVX,
// opmask and both halves of the 512-bit registers)
bool detect_avx512_bf16() {
  unsigned a = 0, b = 0, c = 0, d = 0;
  if (!__get_cpuid_count(7, 0, &a, &b, &c, &d)) return false;
  const bool avx512f = b & (1u << 16), avx512bw = b & (1u << 30), avx512vl = b & (1u << 31);
  if (!__get_cpuid_count(7, 1, &a, &b, &c, &d)) return false;
  const bool avx512_bf16 = a & (1u << 5);
  return avx512f && avx512bw && avx512vl && avx512_bf16 && cpu_detail::os_saves(0xE6u);
}

std::atomic<int> g_forced_kernel{-1};  // -1: the best available
std::atomic<bool> g_count_flops{false};
std::atomic<uint64_t> g_flops{0};

#define RCFD_AMX __attribute__((target("amx-tile,amx-bf16,avx512f,avx512bw,avx512bf16")))
#define RCFD_AVX512BF16 __attribute__((target("avx512f,avx512bw,avx512vl,avx512bf16")))

struct TileConfig {
  uint8_t palette = 1;
  uint8_t start_row = 0;
  uint8_t reserved[14] = {};
  uint16_t colsb[16] = {};
  uint8_t rows[16] = {};
};

// per thread: the tile configuration (part of the thread's register state) and packing buffers
struct Scratch {
  bool configured = false;
  std::vector<uint16_t> left, right;
  float block[32 * 32];
};
thread_local Scratch t_scratch;

inline int round32(int x) { return (x + 31) & ~31; }
inline __mmask16 head_mask(int valid) {
  return valid >= 16 ? __mmask16(0xFFFF) : __mmask16((1u << (valid > 0 ? valid : 0)) - 1u);
}

RCFD_AMX void configure_tiles() {
  TileConfig cfg;
  for (int t = 0; t < 8; ++t) {
    cfg.rows[t] = 16;
    cfg.colsb[t] = 64;
  }
  _tile_loadconfig(&cfg);
}

// Both factors are stored tile by tile, each tile 1 KB and contiguous (16 rows of 64 bytes), so
// every tile load reads one sequential block; with KB = kp / 32 tiles along k:
//   L: tile (p / 16, j / 32) at ((p / 16) KB + j / 32) * 512, row p % 16, element j % 32;
//   R: tile (q / 16, j / 32) at ((q / 16) KB + j / 32) * 512, row (j / 2) % 16 holding the words
//      (pairs of k) of columns q..q+15.
inline long left_tile(int p, int j, int kb) { return (static_cast<long>(p / 16) * kb + j / 32) * 512; }
inline long right_tile(int q, int j, int kb) { return (static_cast<long>(q / 16) * kb + j / 32) * 512; }

// the 16 x 16 matrix of 32-bit words in r (row i in r[i]) transposed in place
RCFD_AVX512BF16 inline void transpose16(__m512i r[16]) {
  __m512i t[16];
  for (int i = 0; i < 16; i += 2) {
    t[i] = _mm512_unpacklo_epi32(r[i], r[i + 1]);
    t[i + 1] = _mm512_unpackhi_epi32(r[i], r[i + 1]);
  }
  for (int i = 0; i < 16; i += 4) {
    r[i] = _mm512_unpacklo_epi64(t[i], t[i + 2]);
    r[i + 1] = _mm512_unpackhi_epi64(t[i], t[i + 2]);
    r[i + 2] = _mm512_unpacklo_epi64(t[i + 1], t[i + 3]);
    r[i + 3] = _mm512_unpackhi_epi64(t[i + 1], t[i + 3]);
  }
  for (int h = 0; h < 16; h += 8)
    for (int i = 0; i < 4; ++i) {
      t[h + i] = _mm512_shuffle_i32x4(r[h + i], r[h + i + 4], 0x88);
      t[h + i + 4] = _mm512_shuffle_i32x4(r[h + i], r[h + i + 4], 0xdd);
    }
  for (int i = 0; i < 8; ++i) {
    r[i] = _mm512_shuffle_i32x4(t[i], t[i + 8], 0x88);
    r[i + 8] = _mm512_shuffle_i32x4(t[i], t[i + 8], 0xdd);
  }
}

// [a0 .. a15 b0 .. b15] (16-bit) -> [a0 b0 a1 b1 ...]
RCFD_AVX512BF16 inline __m512i interleave_halves(__m512i v) {
  const __m512i idx =
      _mm512_setr_epi32(0x00100000, 0x00110001, 0x00120002, 0x00130003, 0x00140004, 0x00150005, 0x00160006, 0x00170007,
                        0x00180008, 0x00190009, 0x001A000A, 0x001B000B, 0x001C000C, 0x001D000D, 0x001E000E, 0x001F000F);
  return _mm512_permutexvar_epi16(idx, v);
}

// L from the logical rows x k matrix with element (p, j) at src[p sp + j], k contiguous
RCFD_AVX512BF16 void pack_left(int rows, int rows_p, int k, int kp, const float* src, long sp, uint16_t* out) {
  const int kb = kp / 32;
  for (int p = 0; p < rows_p; ++p) {
    const float* s = src + p * sp;
    for (int j = 0; j < kp; j += 16) {
      const __m512 v = p < rows ? _mm512_maskz_loadu_ps(head_mask(k - j), s + j) : _mm512_setzero_ps();
      uint16_t* dst = out + left_tile(p, j, kb) + (p % 16) * 32 + j % 32;
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst), (__m256i)_mm512_cvtneps_pbh(v));
    }
  }
}

// L from the logical rows x k matrix with element (p, j) at src[p + j sk], rows contiguous:
// 16 rows x 32 k at a time, as pair words, through one word transpose
RCFD_AVX512BF16 void pack_left_strided(int rows, int rows_p, int k, int kp, const float* src, long sk, uint16_t* out) {
  const int kb = kp / 32;
  __m512i w[16];
  for (int p = 0; p < rows_p; p += 16) {
    const __mmask16 pm = head_mask(rows - p);
    for (int j = 0; j < kp; j += 32) {
      for (int t = 0; t < 16; ++t) {
        const int ja = j + 2 * t;
        const __m512 a = ja < k ? _mm512_maskz_loadu_ps(pm, src + p + ja * sk) : _mm512_setzero_ps();
        const __m512 b = ja + 1 < k ? _mm512_maskz_loadu_ps(pm, src + p + (ja + 1) * sk) : _mm512_setzero_ps();
        w[t] = interleave_halves((__m512i)_mm512_cvtne2ps_pbh(b, a));  // word r: pair t of row p + r
      }
      transpose16(w);  // word t of w[r]: pair t of row p + r
      uint16_t* dst = out + left_tile(p, j, kb);
      for (int r = 0; r < 16; ++r) _mm512_storeu_si512(dst + r * 32, w[r]);
    }
  }
}

// R from the logical k x cols matrix with element (i, q) at src[i sk + q], columns contiguous
RCFD_AVX512BF16 void pack_right(int k, int kp, int cols, int cols_p, const float* src, long sk, uint16_t* out) {
  const int kb = kp / 32;
  for (int j = 0; j < kp / 2; ++j) {
    const int i = 2 * j;
    for (int q = 0; q < cols_p; q += 16) {
      const __mmask16 m = head_mask(cols - q);
      const __m512 a = i < k ? _mm512_maskz_loadu_ps(m, src + i * sk + q) : _mm512_setzero_ps();
      const __m512 b = i + 1 < k ? _mm512_maskz_loadu_ps(m, src + (i + 1) * sk + q) : _mm512_setzero_ps();
      _mm512_storeu_si512(out + right_tile(q, i, kb) + (j % 16) * 32,
                          interleave_halves((__m512i)_mm512_cvtne2ps_pbh(b, a)));
    }
  }
}

// R from the logical k x cols matrix with element (i, q) at src[i + q sq], k contiguous: the pairs
// are adjacent, 16 columns x 32 k at a time through one word transpose
RCFD_AVX512BF16 void pack_right_strided(int k, int kp, int cols, int cols_p, const float* src, long sq, uint16_t* out) {
  const int kb = kp / 32;
  __m512i w[16];
  for (int q = 0; q < cols_p; q += 16) {
    for (int i = 0; i < kp; i += 32) {
      const __mmask16 m0 = head_mask(k - i), m1 = head_mask(k - i - 16);
      for (int c = 0; c < 16; ++c) {
        if (q + c < cols) {
          const float* s = src + (q + c) * sq + i;
          w[c] = (__m512i)_mm512_cvtne2ps_pbh(_mm512_maskz_loadu_ps(m1, s + 16), _mm512_maskz_loadu_ps(m0, s));
        } else {
          w[c] = _mm512_setzero_si512();
        }
      }
      transpose16(w);  // word c of w[t]: pair i/2 + t of column q + c
      uint16_t* dst = out + right_tile(q, i, kb);
      for (int t = 0; t < 16; ++t) _mm512_storeu_si512(dst + t * 32, w[t]);
    }
  }
}

// then, while the 32 x 32 block is in cache: out(r, c) += bias[c] (bias may be null), and
// out = max(out, 0) with relu
RCFD_AMX inline void epilogue(float* dst, long dld, int valid_rows, int valid_cols, const float* bias, bool relu) {
  const __m512 zero = _mm512_setzero_ps();
  for (int h = 0; h < 32; h += 16) {
    const __mmask16 cm = head_mask(valid_cols - h);
    if (!cm) break;
    const __m512 b = bias ? _mm512_maskz_loadu_ps(cm, bias + h) : zero;
    for (int r = 0; r < valid_rows; ++r) {
      float* d = dst + r * dld + h;
      __m512 v = _mm512_add_ps(_mm512_loadu_ps(d), b);
      if (relu) v = _mm512_max_ps(zero, v);  // NaN stays NaN, as Eigen's cwiseMax(0)
      _mm512_mask_storeu_ps(d, cm, v);
    }
  }
}

// out (rows x cols, row-major, ld) (+)= L R for the packed factors, then the epilogue
RCFD_AMX void multiply(const uint16_t* L, const uint16_t* R, int rows, int cols, int kp, float* out, long ld,
                       bool accumulate, float* block, const float* bias, bool relu) {
  const int rows_p = round32(rows), cols_p = round32(cols), kb = kp / 32;
  for (int p = 0; p < rows_p; p += 32) {
    for (int q = 0; q < cols_p; q += 32) {
      const bool full = p + 32 <= rows && q + 32 <= cols;
      float* dst = full ? out + p * ld + q : block;
      const long dld = full ? ld : 32;
      if (!full) {
        for (int r = 0; r < 32; ++r)
          for (int c = 0; c < 32; ++c)
            block[r * 32 + c] = accumulate && p + r < rows && q + c < cols ? out[(p + r) * ld + q + c] : 0.0f;
      }
      if (accumulate || !full) {
        _tile_loadd(0, dst, dld * 4);
        _tile_loadd(1, dst + 16, dld * 4);
        _tile_loadd(2, dst + 16 * dld, dld * 4);
        _tile_loadd(3, dst + 16 * dld + 16, dld * 4);
      } else {
        _tile_zero(0);
        _tile_zero(1);
        _tile_zero(2);
        _tile_zero(3);
      }
      const uint16_t* l0 = L + left_tile(p, 0, kb);
      const uint16_t* l1 = L + left_tile(p + 16, 0, kb);
      const uint16_t* r0 = R + right_tile(q, 0, kb);
      const uint16_t* r1 = R + right_tile(q + 16, 0, kb);
      for (int t = 0; t < kb; ++t) {
        _tile_loadd(4, l0 + t * 512, 64);
        _tile_loadd(5, l1 + t * 512, 64);
        _tile_loadd(6, r0 + t * 512, 64);
        _tile_loadd(7, r1 + t * 512, 64);
        _tile_dpbf16ps(0, 4, 6);
        _tile_dpbf16ps(1, 4, 7);
        _tile_dpbf16ps(2, 5, 6);
        _tile_dpbf16ps(3, 5, 7);
      }
      _tile_stored(0, dst, dld * 4);
      _tile_stored(1, dst + 16, dld * 4);
      _tile_stored(2, dst + 16 * dld, dld * 4);
      _tile_stored(3, dst + 16 * dld + 16, dld * 4);
      if (bias || relu)
        epilogue(dst, dld, std::min(32, rows - p), std::min(32, cols - q), bias ? bias + q : nullptr, relu);
      if (!full) {
        for (int r = 0; r < 32 && p + r < rows; ++r)
          for (int c = 0; c < 32 && q + c < cols; ++c) out[(p + r) * ld + q + c] = block[r * 32 + c];
      }
    }
  }
}

// the AVX512-BF16 kernel: rows q0..q1-1 (q0 a multiple of 32) and columns p0..n-1 (p0 a multiple
// of 8) of out (m x n, column-major, ld)
// (+)= op(A) op(B) from the packed factors R (op(A)^T, m padded to 32) and L (op(B)^T, n padded to
// 32), kq = ceil(k / 2) pairs; each 32 x 8 block of out in 16 accumulators, then its epilogue
// (accumulate, bias per row, rectifier) on the way to memory
RCFD_AVX512BF16 void multiply_avx512(const uint16_t* L, const uint16_t* R, int m, int q0, int q1, int p0, int n, int kp,
                                     int kq, float* out, long ld, bool accumulate, const float* bias, bool relu) {
  const int kb = kp / 32;
  const __m512 zero = _mm512_setzero_ps();
  // chunks of 128 columns (their part of L, 128 x k bf16, stays in L2 while every row block of R
  // passes by), row blocks of 32, then blocks of 8 columns
  for (int pc = p0; pc < n; pc += 128) {
    const int pe = std::min(n, pc + 128);
    for (int q = q0; q < q1; q += 32) {
      // rows q..q+15 and q+16..q+31: pair t at r0 + 32 t (the tiles of one row group are consecutive)
      const uint16_t* r0 = R + right_tile(q, 0, kb);
      const uint16_t* r1 = R + right_tile(q + 16, 0, kb);
      const __mmask16 m0 = head_mask(m - q), m1 = head_mask(m - q - 16);
      const __m512 b0 = bias ? _mm512_maskz_loadu_ps(m0, bias + q) : zero;
      const __m512 b1 = bias && m1 ? _mm512_maskz_loadu_ps(m1, bias + q + 16) : zero;
      for (int p = pc; p < pe; p += 8) {
        // column p + c: pair t at lrow + (t / 16) 512 + (c * 32) + 2 (t % 16)
        const uint16_t* lrow = L + left_tile(p, 0, kb) + (p % 16) * 32;
        __m512 acc[2][8];
        for (int c = 0; c < 8; ++c) acc[0][c] = acc[1][c] = zero;
        for (int t = 0; t < kq; ++t) {
          const __m512bh a0 = (__m512bh)_mm512_loadu_si512(r0 + 32 * t);
          const __m512bh a1 = (__m512bh)_mm512_loadu_si512(r1 + 32 * t);
          const uint16_t* l = lrow + (t / 16) * 512 + 2 * (t % 16);
          for (int c = 0; c < 8; ++c) {
            uint32_t w;
            std::memcpy(&w, l + c * 32, 4);
            const __m512bh bc = (__m512bh)_mm512_set1_epi32(static_cast<int>(w));
            acc[0][c] = _mm512_dpbf16_ps(acc[0][c], a0, bc);
            acc[1][c] = _mm512_dpbf16_ps(acc[1][c], a1, bc);
          }
        }
        const int cols = std::min(8, pe - p);
        for (int c = 0; c < cols; ++c) {
          float* d = out + (p + c) * ld + q;
          for (int h = 0; h < 2; ++h) {
            const __mmask16 mk = h ? m1 : m0;
            if (!mk) break;
            __m512 v = acc[h][c];
            if (accumulate) v = _mm512_add_ps(_mm512_maskz_loadu_ps(mk, d + 16 * h), v);
            if (bias) v = _mm512_add_ps(v, h ? b1 : b0);
            if (relu) v = _mm512_max_ps(zero, v);  // NaN stays NaN, as Eigen's cwiseMax(0)
            _mm512_mask_storeu_ps(d + 16 * h, mk, v);
          }
        }
      }
    }
  }
}

}  // namespace

void set_matmul_precision(MatmulPrecision p) { g_precision.store(static_cast<int>(p), std::memory_order_relaxed); }

MatmulPrecision matmul_precision() { return static_cast<MatmulPrecision>(g_precision.load(std::memory_order_relaxed)); }

MatmulPrecision effective_matmul_precision() {
  return matmul_precision() == MatmulPrecision::kBf16 && bf16_kernel() != Bf16Kernel::kNone ? MatmulPrecision::kBf16
                                                                                            : MatmulPrecision::kFloat32;
}

namespace {
constexpr NamedValue<MatmulPrecision> kPrecisionNames[] = {{MatmulPrecision::kFloat32, "fp32"},
                                                           {MatmulPrecision::kBf16, "bf16"}};
}  // namespace

const char* matmul_precision_name(MatmulPrecision p) { return name_in(kPrecisionNames, p); }
MatmulPrecision parse_matmul_precision(const std::string& s) {
  return value_named(kPrecisionNames, s, "matmul precision");
}

bool bf16_worthwhile(long m, long n, long k) {
  if (m < 8 || n < 8 || k < 8) return false;
  auto r32 = [](long x) { return (x + 31) / 32 * 32; };
  return static_cast<double>(r32(m)) * r32(n) * r32(k) <= 4.0 * static_cast<double>(m) * n * k;
}

bool amx_bf16_available() {
  static const bool ok = detect_amx_bf16();
  return ok;
}

bool avx512_bf16_available() {
  static const bool ok = detect_avx512_bf16();
  return ok;
}

bool bf16_kernel_available(Bf16Kernel k) {
  switch (k) {
    case Bf16Kernel::kAmx:
      return amx_bf16_available();
    case Bf16Kernel::kAvx512Bf16:
      return avx512_bf16_available();
    case Bf16Kernel::kNone:
      return true;
  }
  return false;
}

Bf16Kernel best_bf16_kernel() {
  if (amx_bf16_available()) return Bf16Kernel::kAmx;
  if (avx512_bf16_available()) return Bf16Kernel::kAvx512Bf16;
  return Bf16Kernel::kNone;
}

Bf16Kernel bf16_kernel() {
  const int f = g_forced_kernel.load(std::memory_order_relaxed);
  return f < 0 ? best_bf16_kernel() : static_cast<Bf16Kernel>(f);
}

void set_bf16_kernel(Bf16Kernel k) {
  if (!bf16_kernel_available(k))
    throw std::invalid_argument(std::string("bf16 kernel ") + bf16_kernel_name(k) + ": this CPU or kernel lacks it");
  g_forced_kernel.store(static_cast<int>(k), std::memory_order_relaxed);
}

void reset_bf16_kernel() { g_forced_kernel.store(-1, std::memory_order_relaxed); }

const char* bf16_kernel_name(Bf16Kernel k) {
  switch (k) {
    case Bf16Kernel::kAmx:
      return "amx";
    case Bf16Kernel::kAvx512Bf16:
      return "avx512-bf16";
    case Bf16Kernel::kNone:
      return "none";
  }
  return "none";
}

Bf16Kernel parse_bf16_kernel(const std::string& s) {
  if (s == "amx") return Bf16Kernel::kAmx;
  if (s == "avx512-bf16") return Bf16Kernel::kAvx512Bf16;
  if (s == "none") return Bf16Kernel::kNone;
  throw std::invalid_argument("bf16 kernel: expected amx, avx512-bf16 or none, got '" + s + "'");
}

namespace {
// the widest vector instructions this build compiled Eigen's float32 products for
const char* eigen_simd() {
#if defined(__AVX512F__)
  return "avx512";
#elif defined(__AVX2__) && defined(__FMA__)
  return "avx2";
#elif defined(__AVX__)
  return "avx";
#else
  return "sse2";
#endif
}
}  // namespace

std::string matmul_kernel_name() {
  if (effective_matmul_precision() == MatmulPrecision::kBf16) return bf16_kernel_name(bf16_kernel());
  if (f32_kernel() != F32Kernel::kEigen) return f32_kernel_name(f32_kernel());
  return std::string("eigen-") + eigen_simd();
}

std::string matmul_kernel_description() {
  if (effective_matmul_precision() == MatmulPrecision::kBf16)
    return std::string("bf16 (") + bf16_kernel_name(bf16_kernel()) + ")";
  if (f32_kernel() != F32Kernel::kEigen) return std::string("fp32 (") + f32_kernel_name(f32_kernel()) + ")";
  return std::string("fp32 (Eigen, ") + eigen_simd() + ")";
}

namespace {
constexpr size_t kReservedPacking = 512 * 512;

// the calling thread's packing buffers, reserved once; the tile configuration where AMX is usable
Scratch& thread_scratch() {
  Scratch& s = t_scratch;
  if (!s.configured) {
    if (amx_bf16_available()) configure_tiles();
    s.left.reserve(kReservedPacking);
    s.right.reserve(kReservedPacking);
    s.configured = true;
  }
  return s;
}

// packs L = op(B)^T and R = op(A)^T into the thread's buffers (both kernels read this layout)
void pack(bool ta, bool tb, int m, int n, int k, const float* A, int lda, const float* B, int ldb, Scratch& s) {
  const int kp = round32(k), rows_p = round32(n), cols_p = round32(m);
  const size_t lsize = static_cast<size_t>(rows_p) * kp, rsize = static_cast<size_t>(kp) * cols_p;
  if (s.left.size() < lsize) s.left.resize(lsize);
  if (s.right.size() < rsize) s.right.resize(rsize);
  // L(p, j) = op(B)(j, p): B(j, p) = B[j + p ldb], or with tb B(p, j) = B[p + j ldb]
  if (tb)
    pack_left_strided(n, rows_p, k, kp, B, ldb, s.left.data());
  else
    pack_left(n, rows_p, k, kp, B, ldb, s.left.data());
  // R(i, q) = op(A)(q, i): A(q, i) = A[q + i lda], or with ta A(i, q) = A[i + q lda]
  if (ta)
    pack_right_strided(k, kp, m, cols_p, A, lda, s.right.data());
  else
    pack_right(k, kp, m, cols_p, A, lda, s.right.data());
}
}  // namespace

void set_product_flop_counting(bool on) { g_count_flops.store(on, std::memory_order_relaxed); }

void count_product_flops(long m, long n, long k) {
  if (g_count_flops.load(std::memory_order_relaxed))
    g_flops.fetch_add(2ull * static_cast<uint64_t>(m) * static_cast<uint64_t>(n) * static_cast<uint64_t>(k),
                      std::memory_order_relaxed);
}

uint64_t counted_product_flops() { return g_flops.load(std::memory_order_relaxed); }

void reset_counted_product_flops() { g_flops.store(0, std::memory_order_relaxed); }

void prepare_gemm_threads(int threads) {
  if (best_bf16_kernel() == Bf16Kernel::kNone) return;
#pragma omp parallel num_threads(threads)
  thread_scratch();
}

void gemm_bf16_amx(bool ta, bool tb, int m, int n, int k, const float* A, int lda, const float* B, int ldb, float* C,
                   int ldc, bool accumulate, const float* row_bias, bool relu) {
  if (!amx_bf16_available()) throw std::logic_error("gemm_bf16_amx: this CPU or kernel offers no AMX-BF16");
  if (m <= 0 || n <= 0) return;
  Scratch& s = thread_scratch();
  // C^T (n x m, row-major, ld ldc) = L R with L = op(B)^T (n x k) and R = op(A)^T (k x m)
  pack(ta, tb, m, n, k, A, lda, B, ldb, s);
  multiply(s.left.data(), s.right.data(), n, m, round32(k), C, ldc, accumulate, s.block, row_bias, relu);
}

namespace {
int bf16_product_threads(long m, long n, long k) {
  // outside a parallel region, with threads to spare, for a product worth a fork (the work of a
  // 128^3 product at least)
  const int threads = Eigen::nbThreads();
  if (threads < 2 || omp_in_parallel() || m * n * k < 128L * 128 * 128) return 1;
  return threads;
}
}  // namespace

void gemm_bf16_avx512(bool ta, bool tb, int m, int n, int k, const float* A, int lda, const float* B, int ldb, float* C,
                      int ldc, bool accumulate, const float* row_bias, bool relu) {
  if (!avx512_bf16_available()) throw std::logic_error("gemm_bf16_avx512: this CPU or OS offers no AVX512-BF16");
  if (m <= 0 || n <= 0) return;
  Scratch& s = thread_scratch();
  const int kp = round32(k), kq = (k + 1) / 2, kb = kp / 32;
  const int rows_p = round32(n), cols_p = round32(m);
  const size_t lsize = static_cast<size_t>(rows_p) * kp, rsize = static_cast<size_t>(kp) * cols_p;
  if (s.left.size() < lsize) s.left.resize(lsize);
  if (s.right.size() < rsize) s.right.resize(rsize);
  uint16_t* L = s.left.data();
  uint16_t* R = s.right.data();
  // R = op(A)^T by groups of 32 rows of C, L = op(B)^T by chunks of 128 columns of C (each part
  // lands where the whole packing would put it). R(i, q) = op(A)(q, i): A[q + i lda], or with ta
  // A[i + q lda]; L(p, j) = op(B)(j, p): B[j + p ldb], or with tb B[p + j ldb]
  auto pack_r = [&](int g) {
    const int q0 = 32 * g, cols = std::min(m, q0 + 32) - q0;
    uint16_t* Rp = R + right_tile(q0, 0, kb);
    if (ta)
      pack_right_strided(k, kp, cols, 32, A + static_cast<long>(q0) * lda, lda, Rp);
    else
      pack_right(k, kp, cols, 32, A + q0, lda, Rp);
  };
  auto pack_l = [&](int c) {
    const int p0 = 128 * c, rows = std::min(n, p0 + 128) - p0;
    uint16_t* Lp = L + left_tile(p0, 0, kb);
    if (tb)
      pack_left_strided(rows, round32(rows), k, kp, B + p0, ldb, Lp);
    else
      pack_left(rows, round32(rows), k, kp, B + static_cast<long>(p0) * ldb, ldb, Lp);
  };
  const int groups = cols_p / 32, chunks = (n + 127) / 128;
  const int threads = bf16_product_threads(m, n, k);
  if (threads == 1) {
    // R once, then each chunk of L packed and multiplied while it is in cache
    for (int g = 0; g < groups; ++g) pack_r(g);
    for (int c = 0; c < chunks; ++c) {
      pack_l(c);
      multiply_avx512(L, R, m, 0, m, 128 * c, std::min(n, 128 * c + 128), kp, kq, C, ldc, accumulate, row_bias, relu);
    }
    return;
  }
  // both factors packed by all threads, then C shared out by chunks of columns or, where it has
  // more rows than columns, by groups of rows. Every entry's sum runs in the same order whatever
  // the split, so the result does not depend on the thread count.
#pragma omp parallel num_threads(threads)
  {
#pragma omp for schedule(static)
    for (int g = 0; g < groups; ++g) pack_r(g);
#pragma omp for schedule(static)
    for (int c = 0; c < chunks; ++c) pack_l(c);
    if (n >= m) {
#pragma omp for schedule(static)
      for (int c = 0; c < chunks; ++c)
        multiply_avx512(L, R, m, 0, m, 128 * c, std::min(n, 128 * c + 128), kp, kq, C, ldc, accumulate, row_bias, relu);
    } else {
#pragma omp for schedule(static)
      for (int g = 0; g < groups; ++g)
        multiply_avx512(L, R, m, 32 * g, std::min(m, 32 * g + 32), 0, n, kp, kq, C, ldc, accumulate, row_bias, relu);
    }
  }
}

void gemm_bf16(bool ta, bool tb, int m, int n, int k, const float* A, int lda, const float* B, int ldb, float* C,
               int ldc, bool accumulate, const float* row_bias, bool relu) {
  switch (bf16_kernel()) {
    case Bf16Kernel::kAmx:
      gemm_bf16_amx(ta, tb, m, n, k, A, lda, B, ldb, C, ldc, accumulate, row_bias, relu);
      return;
    case Bf16Kernel::kAvx512Bf16:
      gemm_bf16_avx512(ta, tb, m, n, k, A, lda, B, ldb, C, ldc, accumulate, row_bias, relu);
      return;
    case Bf16Kernel::kNone:
      break;
  }
  throw std::logic_error("gemm_bf16: this CPU offers no bf16 products");
}

}  // namespace rcfd
