// rcfd_core: the precision of the engine's large matrix products.
//
// float32 (the default) runs every product through Eigen. bf16 runs the large float products of
// the tape (linear layers and matmul, forward and backward; see bf16_worthwhile) on the
// CPU's AMX tile unit: operands are rounded to bfloat16 (round to nearest even), products are
// accumulated in float32 and the result is float32, the same arithmetic as PyTorch's CPU autocast
// to bfloat16. Everything else (activations, losses, optimiser, parameters) stays float32, and
// double tapes (gradient tests) never use it. Where the CPU lacks AMX-BF16 or the kernel refuses
// tile data, bf16 falls back to float32 (amx_bf16_available() says which).
#pragma once

#include <string>

namespace rcfd {

enum class MatmulPrecision { kFloat32, kBf16 };

/// Process-wide; set it before training starts (not while a tape is recording on another thread).
void set_matmul_precision(MatmulPrecision p);
MatmulPrecision matmul_precision();
/// The precision products actually run at: kBf16 only where it was requested and AMX is usable.
MatmulPrecision effective_matmul_precision();
/// "fp32" / "bf16"; parse throws std::invalid_argument naming the accepted values.
const char* matmul_precision_name(MatmulPrecision p);
MatmulPrecision parse_matmul_precision(const std::string& s);

/// CPUID reports AMX-TILE and AMX-BF16 and the kernel granted this process tile data
/// (arch_prctl ARCH_REQ_XCOMP_PERM). Checked once.
bool amx_bf16_available();

/// Whether an m x n x k product goes to the tile unit in bf16 mode: every dimension at least 8 and
/// the padding to whole tiles (multiples of 32) at most 4x the work, so an input layer of 11-17
/// features qualifies (the tile unit is ~20x Eigen's float32 rate here) and a 1- or 3-output head
/// stays on Eigen.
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

/// Sets up the tile unit and the packing buffers (sized for products up to 512 x 512 x 512) on
/// each of `threads` OpenMP threads, so that later products on them allocate nothing whichever
/// thread a parallel section lands on. No-op without AMX-BF16.
void prepare_gemm_threads(int threads);

}  // namespace rcfd
