// rcfd_core: the precision of the engine's large matrix products.
//
// float32 (the default) runs every product through Eigen. bf16 runs the large float products of
// the tape (linear layers and matmul, forward and backward; see bf16_worthwhile) with bfloat16
// operands: rounded to nearest even, products accumulated in float32, a float32 result, the same
// arithmetic as PyTorch's CPU autocast to bfloat16. Two kernels, chosen at run time from the CPU's
// features: the AMX tile unit (Intel Xeon 4th generation on), else AVX512-BF16's VDPBF16PS (AMD
// Zen 4 and later, Intel Cooper Lake); without either, bf16 falls back to float32
// (bf16_kernel() says which). Everything else (activations, losses, optimiser, parameters) stays
// float32, and double tapes (gradient tests) never use it.
#pragma once

#include <string>

namespace rcfd {

enum class MatmulPrecision { kFloat32, kBf16 };

/// Process-wide; set it before training starts (not while a tape is recording on another thread).
void set_matmul_precision(MatmulPrecision p);
MatmulPrecision matmul_precision();
/// The precision products actually run at: kBf16 only where it was requested and a bf16 kernel is
/// usable.
MatmulPrecision effective_matmul_precision();
/// "fp32" / "bf16"; parse throws std::invalid_argument naming the accepted values.
const char* matmul_precision_name(MatmulPrecision p);
MatmulPrecision parse_matmul_precision(const std::string& s);

/// CPUID reports AMX-TILE and AMX-BF16 and the kernel granted this process tile data
/// (arch_prctl ARCH_REQ_XCOMP_PERM). Checked once.
bool amx_bf16_available();
/// CPUID reports AVX-512 F, BW, VL and AVX512-BF16 and the OS saves the 512-bit state. Checked once.
bool avx512_bf16_available();

enum class Bf16Kernel { kNone, kAvx512Bf16, kAmx };
/// The fastest kernel this CPU offers: AMX, else AVX512-BF16, else none.
Bf16Kernel best_bf16_kernel();
/// The kernel bf16 products use: best_bf16_kernel() unless set_bf16_kernel chose another.
Bf16Kernel bf16_kernel();
bool bf16_kernel_available(Bf16Kernel k);
/// Process-wide, for tests and benchmarks (an AMX machine can then time and test AVX512-BF16);
/// throws std::invalid_argument where the CPU lacks k. reset_bf16_kernel returns to the best.
void set_bf16_kernel(Bf16Kernel k);
void reset_bf16_kernel();
/// "amx" / "avx512-bf16" / "none"; parse throws std::invalid_argument naming the accepted values.
const char* bf16_kernel_name(Bf16Kernel k);
Bf16Kernel parse_bf16_kernel(const std::string& s);
/// What the products of a float tape run on now: "fp32 (avx512)", "fp32 (Eigen, avx2)",
/// "bf16 (avx512-bf16)"... (printed by every command that trains) and its short form, "avx512" /
/// "avx2-fma" / "eigen-avx512" / "avx512-bf16" / "amx" (recorded in checkpoints and bundles as
/// rcfd.matmul_kernel).
std::string matmul_kernel_description();
std::string matmul_kernel_name();

/// Whether an m x n x k product goes to a bf16 kernel in bf16 mode: every dimension at least 8 and
/// the padding to whole tiles (multiples of 32) at most 4x the work, so an input layer of 11-17
/// features qualifies and a 1- or 3-output head stays on Eigen.
bool bf16_worthwhile(long m, long n, long k);

/// C (m x n, column-major, leading dimension ldc) = op(A) op(B), or += when accumulate; op(A) is
/// m x k, op(B) is k x n; A and B are column-major with leading dimensions lda, ldb and are read
/// transposed where ta / tb. Operands are rounded to bfloat16, sums are float32. Requires
/// amx_bf16_available(). Deterministic: the same inputs give bit-identical outputs. Uses
/// thread-local packing buffers that grow once and are then reused (no steady-state allocation).
/// Then, with row_bias (m values), C(i, j) += row_bias[i], and with relu C = max(C, 0): a linear
/// layer's bias and rectifier applied to each block of C while it is in cache, the same float
/// operations as a separate pass.
void gemm_bf16_amx(bool ta, bool tb, int m, int n, int k, const float* A, int lda, const float* B, int ldb, float* C,
                   int ldc, bool accumulate, const float* row_bias = nullptr, bool relu = false);
/// The same product with AVX512-BF16 (requires avx512_bf16_available()); same contract, its own
/// (deterministic) order of float32 sums.
void gemm_bf16_avx512(bool ta, bool tb, int m, int n, int k, const float* A, int lda, const float* B, int ldb, float* C,
                      int ldc, bool accumulate, const float* row_bias = nullptr, bool relu = false);
/// The same product on bf16_kernel() (which must not be kNone).
void gemm_bf16(bool ta, bool tb, int m, int n, int k, const float* A, int lda, const float* B, int ldb, float* C,
               int ldc, bool accumulate, const float* row_bias = nullptr, bool relu = false);

/// float32 products on rcfd's own kernels, chosen at run time from the CPU's features whatever
/// the build: AVX-512 (32 x 8 register blocks), else AVX2 with FMA (16 x 6), else Eigen. They
/// run the float tapes' float32 products of at least 8 rows and 8 columns (f32_worthwhile; smaller
/// ones and double tapes stay on Eigen): C (m x n, column-major, ldc) = op(A) op(B), or += when
/// accumulate, then + row_bias per row and the rectifier, as gemm_bf16_amx. Float32 sums in a
/// fixed order: deterministic, and the same on any thread count. Each requires its feature check.
bool avx512f_available();
bool avx2_fma_available();
enum class F32Kernel { kEigen, kAvx2, kAvx512 };
F32Kernel best_f32_kernel();
/// The kernel float32 products use: best_f32_kernel() unless set_f32_kernel chose another
/// (kEigen: Eigen for every product, as builds before these kernels did).
F32Kernel f32_kernel();
bool f32_kernel_available(F32Kernel k);
/// Process-wide, for tests and benchmarks; throws std::invalid_argument where the CPU lacks k.
void set_f32_kernel(F32Kernel k);
void reset_f32_kernel();
/// "eigen" / "avx2-fma" / "avx512"; parse throws std::invalid_argument naming the accepted values.
const char* f32_kernel_name(F32Kernel k);
F32Kernel parse_f32_kernel(const std::string& s);
bool f32_worthwhile(long m, long n, long k);
/// The same product on f32_kernel() (which must not be kEigen).
void gemm_f32(bool ta, bool tb, int m, int n, int k, const float* A, int lda, const float* B, int ldb, float* C,
              int ldc, bool accumulate, const float* row_bias = nullptr, bool relu = false);
void gemm_f32_avx512(bool ta, bool tb, int m, int n, int k, const float* A, int lda, const float* B, int ldb, float* C,
                     int ldc, bool accumulate, const float* row_bias = nullptr, bool relu = false);
void gemm_f32_avx2(bool ta, bool tb, int m, int n, int k, const float* A, int lda, const float* B, int ldb, float* C,
                   int ldc, bool accumulate, const float* row_bias = nullptr, bool relu = false);

/// Counting of the tapes' matrix-product FLOPs (linear layers and matmul, forward and backward,
/// 2 m n k each; other ops are not counted), for benchmarks. Off by default: then one relaxed load
/// per product. count_product_flops adds while counting is on (safe from several threads).
void set_product_flop_counting(bool on);
void count_product_flops(long m, long n, long k);
uint64_t counted_product_flops();
void reset_counted_product_flops();

/// Sets up the tile unit and the packing buffers (sized for products up to 512 x 512 x 512) on
/// each of `threads` OpenMP threads, so that later products on them allocate nothing whichever
/// thread a parallel section lands on. No-op without a bf16 kernel.
void prepare_gemm_threads(int threads);

}  // namespace rcfd
