// bf16 products (gemm.h), on each kernel the CPU offers (the AMX tile unit, AVX512-BF16): every
// transpose combination and edge size against a reference that rounds the operands to bf16 the
// same way and sums in double; the tape's products in bf16 mode against float32; determinism; the
// run-time choice of kernel. A kernel the CPU lacks is skipped, naming it.
#include <gtest/gtest.h>
#include <rcfd_core/algorithms/iql.h>
#include <rcfd_core/autodiff/gemm.h>
#include <rcfd_core/autodiff/tape.h>

#include <cmath>
#include <cstring>
#include <limits>

#include "random_batch.h"

using namespace rcfd;

namespace {

float to_bf16(float x) {  // round to nearest even, as the kernel's conversion
  uint32_t u;
  std::memcpy(&u, &x, 4);
  u += 0x7FFFu + ((u >> 16) & 1u);
  u &= 0xFFFF0000u;
  std::memcpy(&x, &u, 4);
  return x;
}

MatF random_mat(int r, int c, uint64_t seed) {
  Rng rng(seed);
  std::uniform_real_distribution<float> u(-2.0f, 2.0f);
  MatF m(r, c);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = u(rng.engine());
  return m;
}

struct PrecisionGuard {
  explicit PrecisionGuard(MatmulPrecision p) : old(matmul_precision()) { set_matmul_precision(p); }
  ~PrecisionGuard() { set_matmul_precision(old); }
  MatmulPrecision old;
};

// selects a bf16 kernel for the tape for one scope
struct KernelGuard {
  explicit KernelGuard(Bf16Kernel k) { set_bf16_kernel(k); }
  ~KernelGuard() { reset_bf16_kernel(); }
};

#define REQUIRE_KERNEL(k) \
  if (!bf16_kernel_available(k)) GTEST_SKIP() << "this CPU or kernel offers no " << bf16_kernel_name(k)

void gemm_on(Bf16Kernel k, bool ta, bool tb, int m, int n, int k_dim, const float* A, int lda, const float* B, int ldb,
             float* C, int ldc, bool acc, const float* bias = nullptr, bool relu = false) {
  if (k == Bf16Kernel::kAmx)
    gemm_bf16_amx(ta, tb, m, n, k_dim, A, lda, B, ldb, C, ldc, acc, bias, relu);
  else
    gemm_bf16_avx512(ta, tb, m, n, k_dim, A, lda, B, ldb, C, ldc, acc, bias, relu);
}

const auto kKernels = ::testing::Values(Bf16Kernel::kAmx, Bf16Kernel::kAvx512Bf16);

std::string kernel_param_name(const ::testing::TestParamInfo<Bf16Kernel>& info) {
  return info.param == Bf16Kernel::kAmx ? "amx" : "avx512bf16";
}

}  // namespace

// the kernel in use is the best the CPU offers unless one is chosen; a kernel the CPU lacks is
// refused by name
TEST(Gemm, ChoosesTheBestKernelAtRunTime) {
  const Bf16Kernel best = best_bf16_kernel();
  EXPECT_EQ(bf16_kernel(), best);
  if (amx_bf16_available())
    EXPECT_EQ(best, Bf16Kernel::kAmx);
  else if (avx512_bf16_available())
    EXPECT_EQ(best, Bf16Kernel::kAvx512Bf16);
  else
    EXPECT_EQ(best, Bf16Kernel::kNone);
  for (Bf16Kernel k : {Bf16Kernel::kAmx, Bf16Kernel::kAvx512Bf16}) {
    EXPECT_EQ(parse_bf16_kernel(bf16_kernel_name(k)), k);
    if (bf16_kernel_available(k)) {
      set_bf16_kernel(k);
      EXPECT_EQ(bf16_kernel(), k);
      reset_bf16_kernel();
    } else {
      try {
        set_bf16_kernel(k);
        FAIL() << bf16_kernel_name(k) << " chosen on a CPU without it";
      } catch (const std::invalid_argument& e) {
        EXPECT_NE(std::string(e.what()).find(bf16_kernel_name(k)), std::string::npos) << e.what();
      }
    }
  }
  EXPECT_EQ(bf16_kernel(), best);
  EXPECT_THROW(parse_bf16_kernel("avx2"), std::invalid_argument);
  // without bf16 asked for, products are float32 on any CPU, on the best float32 kernel
  EXPECT_EQ(effective_matmul_precision(), MatmulPrecision::kFloat32);
  if (best_f32_kernel() == F32Kernel::kEigen)
    EXPECT_EQ(matmul_kernel_name().rfind("eigen-", 0), 0u) << matmul_kernel_name();
  else
    EXPECT_EQ(matmul_kernel_name(), f32_kernel_name(best_f32_kernel()));
  set_f32_kernel(F32Kernel::kEigen);
  EXPECT_EQ(matmul_kernel_name().rfind("eigen-", 0), 0u) << matmul_kernel_name();
  reset_f32_kernel();
  if (best != Bf16Kernel::kNone) {
    PrecisionGuard g(MatmulPrecision::kBf16);
    EXPECT_EQ(effective_matmul_precision(), MatmulPrecision::kBf16);
    EXPECT_EQ(matmul_kernel_name(), bf16_kernel_name(best));
  }
}

TEST(Gemm, ParsesPrecisionNames) {
  EXPECT_EQ(parse_matmul_precision("fp32"), MatmulPrecision::kFloat32);
  EXPECT_EQ(parse_matmul_precision("bf16"), MatmulPrecision::kBf16);
  EXPECT_STREQ(matmul_precision_name(MatmulPrecision::kBf16), "bf16");
  try {
    parse_matmul_precision("fp16");
    FAIL() << "fp16 accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'fp16', expected fp32 or bf16"), std::string::npos) << e.what();
  }
}

class GemmShapes
    : public ::testing::TestWithParam<std::tuple<Bf16Kernel, std::tuple<bool, bool, int, int, int, bool>>> {};

TEST_P(GemmShapes, MatchesBf16RoundedReference) {
  const Bf16Kernel kernel = std::get<0>(GetParam());
  REQUIRE_KERNEL(kernel);
  const auto [ta, tb, m, n, k, acc] = std::get<1>(GetParam());
  // operands stored with a leading dimension larger than their rows (as blocks of a larger matrix)
  const MatF Abig = ta ? random_mat(k + 3, m, 1) : random_mat(m + 5, k, 1);
  const MatF Bbig = tb ? random_mat(n + 2, k, 2) : random_mat(k + 7, n, 2);
  MatF Cbig = random_mat(m + 4, n, 3);
  const MatF C0 = Cbig;
  gemm_on(kernel, ta, tb, m, n, k, Abig.data(), static_cast<int>(Abig.rows()), Bbig.data(),
          static_cast<int>(Bbig.rows()), Cbig.data(), static_cast<int>(Cbig.rows()), acc);
  double worst = 0;
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < n; ++j) {
      double ref = acc ? C0(i, j) : 0.0, mag = std::abs(ref);
      for (int l = 0; l < k; ++l) {
        const float a = ta ? Abig(l, i) : Abig(i, l), b = tb ? Bbig(j, l) : Bbig(l, j);
        const double p = static_cast<double>(to_bf16(a)) * to_bf16(b);
        ref += p;
        mag += std::abs(p);
      }
      // float32 accumulation of k products: error well under k * 2^-24 of the magnitude
      worst = std::max(worst, std::abs(Cbig(i, j) - ref) / (mag + 1e-30));
    }
  EXPECT_LT(worst, 1e-5) << "ta " << ta << " tb " << tb << " " << m << "x" << n << "x" << k;
  // rows past m of each column are not touched
  for (int j = 0; j < n; ++j)
    for (int i = m; i < Cbig.rows(); ++i)
      ASSERT_EQ(Cbig(i, j), C0(i, j)) << "wrote outside the block at " << i << "," << j;
  // and the rounding is what bf16 costs, not more: against the exact float product
  MatF exact = (ta ? MatF(Abig.topRows(k).transpose()) : MatF(Abig.topRows(m))) *
               (tb ? MatF(Bbig.topRows(n).transpose()) : MatF(Bbig.topRows(k)));
  if (acc) exact += C0.topRows(m);
  EXPECT_LT((Cbig.topRows(m) - exact).norm() / exact.norm(), 1e-2);
}

INSTANTIATE_TEST_SUITE_P(Shapes, GemmShapes,
                         ::testing::Combine(kKernels,
                                            ::testing::Values(std::make_tuple(false, false, 256, 256, 256, false),
                                                              std::make_tuple(false, true, 256, 256, 256, true),
                                                              std::make_tuple(true, false, 256, 256, 256, true),
                                                              std::make_tuple(true, true, 64, 96, 128, false),
                                                              std::make_tuple(false, false, 33, 47, 65, true),
                                                              std::make_tuple(false, true, 50, 31, 77, false),
                                                              std::make_tuple(true, false, 45, 70, 33, true),
                                                              std::make_tuple(true, true, 17, 40, 15, true),
                                                              std::make_tuple(false, false, 8, 9, 1, true),
                                                              std::make_tuple(true, false, 100, 3, 300, false))));

// the epilogue (bias per row of C, rectifier) gives exactly the product followed by a separate
// pass, on full and partial blocks, with and without accumulation, and writes nothing outside C
class GemmKernel : public ::testing::TestWithParam<Bf16Kernel> {};
INSTANTIATE_TEST_SUITE_P(Kernels, GemmKernel, kKernels, kernel_param_name);

TEST_P(GemmKernel, BiasAndRectifierEpilogueEqualsASeparatePass) {
  const Bf16Kernel kernel = GetParam();
  REQUIRE_KERNEL(kernel);
  for (auto [m, n, k, acc] :
       {std::tuple{256, 256, 256, false}, std::tuple{45, 70, 33, true}, std::tuple{33, 17, 14, false}}) {
    const MatF A = random_mat(m, k, 6), B = random_mat(k, n, 7), bias = random_mat(m, 1, 8);
    MatF Cbig = random_mat(m + 3, n, 9);
    for (bool relu : {false, true}) {
      MatF plain = Cbig, fused = Cbig;
      gemm_on(kernel, false, false, m, n, k, A.data(), m, B.data(), k, plain.data(), m + 3, acc);
      plain.topRows(m).colwise() += bias.col(0);
      if (relu) plain.topRows(m) = plain.topRows(m).cwiseMax(0.0f);
      gemm_on(kernel, false, false, m, n, k, A.data(), m, B.data(), k, fused.data(), m + 3, acc, bias.data(), relu);
      EXPECT_EQ(std::memcmp(plain.data(), fused.data(), sizeof(float) * plain.size()), 0)
          << m << "x" << n << "x" << k << (relu ? " relu" : "") << (acc ? " accumulate" : "");
      if (relu) {
        EXPECT_GT((fused.topRows(m).array() == 0.0f).count(), 0);  // the rectifier did something
      }
    }
    // the rectifier alone
    MatF plain = Cbig, fused = Cbig;
    gemm_on(kernel, false, false, m, n, k, A.data(), m, B.data(), k, plain.data(), m + 3, acc);
    plain.topRows(m) = plain.topRows(m).cwiseMax(0.0f);
    gemm_on(kernel, false, false, m, n, k, A.data(), m, B.data(), k, fused.data(), m + 3, acc, nullptr, true);
    EXPECT_EQ(std::memcmp(plain.data(), fused.data(), sizeof(float) * plain.size()), 0) << "relu without bias";
  }
}

TEST_P(GemmKernel, IsDeterministic) {
  const Bf16Kernel kernel = GetParam();
  REQUIRE_KERNEL(kernel);
  const MatF A = random_mat(256, 256, 4), B = random_mat(256, 256, 5);
  MatF C1(256, 256), C2(256, 256);
  gemm_on(kernel, false, true, 256, 256, 256, A.data(), 256, B.data(), 256, C1.data(), 256, false);
  gemm_on(kernel, false, true, 256, 256, 256, A.data(), 256, B.data(), 256, C2.data(), 256, false);
  EXPECT_EQ(std::memcmp(C1.data(), C2.data(), sizeof(float) * C1.size()), 0);
}

// a large product split over threads by columns (AVX512-BF16) gives the single-threaded result
// bit for bit, for every transpose combination and ragged sizes
TEST(Gemm, ThreadedAvx512ProductEqualsTheSingleThreadedOne) {
  REQUIRE_KERNEL(Bf16Kernel::kAvx512Bf16);
  const int saved = Eigen::nbThreads();
  for (auto [ta, tb, m, n, k] : {std::tuple{false, false, 256, 1000, 14}, std::tuple{false, true, 100, 333, 257},
                                 std::tuple{true, false, 130, 290, 200}, std::tuple{true, true, 64, 4100, 96}}) {
    const MatF A = ta ? random_mat(k, m, 11) : random_mat(m, k, 11);
    const MatF B = tb ? random_mat(n, k, 12) : random_mat(k, n, 12);
    const MatF bias = random_mat(m, 1, 13);
    MatF one = random_mat(m, n, 14), two = one;
    Eigen::setNbThreads(1);
    gemm_bf16_avx512(ta, tb, m, n, k, A.data(), static_cast<int>(A.rows()), B.data(), static_cast<int>(B.rows()),
                     one.data(), m, true, bias.data(), true);
    Eigen::setNbThreads(2);
    gemm_bf16_avx512(ta, tb, m, n, k, A.data(), static_cast<int>(A.rows()), B.data(), static_cast<int>(B.rows()),
                     two.data(), m, true, bias.data(), true);
    EXPECT_EQ(std::memcmp(one.data(), two.data(), sizeof(float) * one.size()), 0) << m << "x" << n << "x" << k;
  }
  Eigen::setNbThreads(saved);
}

// an ensemble layer's members run on two threads where Eigen has two: forward and backward equal
// the single-threaded pass bit for bit, in float32 and (where the CPU has a kernel) bf16
TEST(Gemm, EnsembleLayersOnTwoThreadsEqualOneThread) {
  const int saved = Eigen::nbThreads();
  const int members = 5, out = 96, in = 80, B = 130;
  const MatF W = random_mat(members * out, in, 21) * 0.1f, X = random_mat(members * in, B, 22);
  const MatF bias = random_mat(members * out, 1, 23);
  auto pass = [&](int threads, MatmulPrecision p) {
    PrecisionGuard guard(p);
    Eigen::setNbThreads(threads);
    Tape<float> t;
    Param<float> w("w", W.rows(), W.cols()), b("b", bias.rows(), 1), x("x", X.rows(), X.cols());
    w.value = W;
    b.value = bias;
    x.value = X;
    const Var y = t.linear_relu(t.param(w), t.param(x), t.param(b), members);
    t.backward(t.sum(t.square(y)));
    return std::vector<MatF>{t.value(y), w.grad, x.grad};
  };
  std::vector<MatmulPrecision> precisions = {MatmulPrecision::kFloat32};
  if (best_bf16_kernel() != Bf16Kernel::kNone) precisions.push_back(MatmulPrecision::kBf16);
  for (MatmulPrecision p : precisions) {
    const auto one = pass(1, p), two = pass(2, p);
    for (size_t i = 0; i < one.size(); ++i)
      EXPECT_EQ(std::memcmp(one[i].data(), two[i].data(), sizeof(float) * one[i].size()), 0)
          << matmul_precision_name(p) << " output " << i;
  }
  Eigen::setNbThreads(saved);
}

// the tape's linear layers (shared and ensemble) and matmul, forward and backward, in bf16 mode
// agree with float32 to bf16's precision, and small products stay exact float32
TEST_P(GemmKernel, TapeProductsInBf16MatchFloat32) {
  REQUIRE_KERNEL(GetParam());
  KernelGuard kernel(GetParam());
  const MatF W = random_mat(2 * 64, 48, 6) * 0.2f, X = random_mat(2 * 48, 40, 7), Xs = random_mat(48, 40, 8);
  const MatF bias = random_mat(2 * 64, 1, 9), M = random_mat(40, 36, 10);
  auto run = [&](MatmulPrecision p, std::vector<MatF>& grads) {
    PrecisionGuard guard(p);
    Tape<float> t;
    Param<float> w("w", W.rows(), W.cols()), b("b", bias.rows(), 1), x("x", X.rows(), X.cols()),
        xs("xs", Xs.rows(), Xs.cols());
    w.value = W;
    b.value = bias;
    x.value = X;
    xs.value = Xs;
    Param<float> w1("w1", 64, 48), b1("b1", 64, 1);
    w1.value = W.topRows(64);
    b1.value = bias.topRows(64);
    const Var ens = t.linear(t.param(w), t.param(x), t.param(b), 2);
    const Var sh = t.linear(t.param(w1), t.param(xs), t.param(b1));
    const Var mm = t.matmul(t.tanh(sh), t.constant(M));
    const Var loss = t.add(t.sum(t.square(ens)), t.sum(t.square(mm)));
    t.backward(loss);
    grads = {w.grad, x.grad, w1.grad, xs.grad};
    MatF out(1, 1);
    out(0, 0) = t.scalar(loss);
    return out;
  };
  std::vector<MatF> g32, g16;
  const float l32 = run(MatmulPrecision::kFloat32, g32)(0, 0), l16 = run(MatmulPrecision::kBf16, g16)(0, 0);
  EXPECT_NEAR(l16, l32, 1e-2 * std::abs(l32));
  EXPECT_NE(l16, l32) << "bf16 mode did not reach the bf16 kernel";
  for (size_t i = 0; i < g32.size(); ++i) EXPECT_LT((g16[i] - g32[i]).norm() / g32[i].norm(), 2e-2) << "gradient " << i;
}

// a run in bf16 is bit-identical when repeated, and an IQL step stays close to float32's
TEST_P(GemmKernel, IqlStepInBf16IsReproducibleAndCloseToFloat32) {
  REQUIRE_KERNEL(GetParam());
  KernelGuard kernel(GetParam());
  IqlConfig cfg;
  cfg.obs_dim = 11;
  cfg.act_dim = 3;
  cfg.hidden = {256, 256};
  const Batch b = rcfd_test::make_batch(11, 3, 256, 1);
  auto losses = [&](MatmulPrecision p) {
    PrecisionGuard guard(p);
    Iql iql(cfg, 7);
    std::vector<double> out;
    for (int i = 0; i < 5; ++i) {
      const IqlLosses s = iql.update(b);
      out.insert(out.end(), {s.q, s.value, s.actor});
    }
    return out;
  };
  const std::vector<double> a = losses(MatmulPrecision::kBf16), a2 = losses(MatmulPrecision::kBf16),
                            f = losses(MatmulPrecision::kFloat32);
  EXPECT_EQ(a, a2);
  for (size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(a[i], f[i], 0.02 * std::abs(f[i]) + 1e-4) << "loss " << i;
}

// ---- float32 kernels (AVX2 + FMA, AVX-512) ----
namespace {
struct F32Guard {
  explicit F32Guard(F32Kernel k) { set_f32_kernel(k); }
  ~F32Guard() { reset_f32_kernel(); }
};

void f32_on(F32Kernel k, bool ta, bool tb, int m, int n, int k_dim, const float* A, int lda, const float* B, int ldb,
            float* C, int ldc, bool acc, const float* bias = nullptr, bool relu = false) {
  if (k == F32Kernel::kAvx512)
    gemm_f32_avx512(ta, tb, m, n, k_dim, A, lda, B, ldb, C, ldc, acc, bias, relu);
  else
    gemm_f32_avx2(ta, tb, m, n, k_dim, A, lda, B, ldb, C, ldc, acc, bias, relu);
}

#define REQUIRE_F32_KERNEL(k) \
  if (!f32_kernel_available(k)) GTEST_SKIP() << "this CPU or OS offers no " << f32_kernel_name(k)
}  // namespace

class F32Shapes : public ::testing::TestWithParam<std::tuple<F32Kernel, std::tuple<bool, bool, int, int, int, bool>>> {
};

// every transpose combination, ragged and long-k sizes, strided blocks, against a double
// reference; nothing written outside C; the result does not depend on the thread count
TEST_P(F32Shapes, MatchesADoubleReference) {
  const F32Kernel kernel = std::get<0>(GetParam());
  REQUIRE_F32_KERNEL(kernel);
  const auto [ta, tb, m, n, k, acc] = std::get<1>(GetParam());
  const MatF Abig = ta ? random_mat(k + 3, m, 31) : random_mat(m + 5, k, 31);
  const MatF Bbig = tb ? random_mat(n + 2, k, 32) : random_mat(k + 7, n, 32);
  const MatF bias = random_mat(m, 1, 34);
  MatF Cbig = random_mat(m + 4, n, 33);
  const MatF C0 = Cbig;
  const int saved = Eigen::nbThreads();
  Eigen::setNbThreads(1);
  f32_on(kernel, ta, tb, m, n, k, Abig.data(), static_cast<int>(Abig.rows()), Bbig.data(),
         static_cast<int>(Bbig.rows()), Cbig.data(), static_cast<int>(Cbig.rows()), acc, bias.data(), false);
  double worst = 0;
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < n; ++j) {
      double ref = (acc ? C0(i, j) : 0.0) + bias(i, 0), mag = std::abs(ref);
      for (int l = 0; l < k; ++l) {
        const double p =
            static_cast<double>(ta ? Abig(l, i) : Abig(i, l)) * static_cast<double>(tb ? Bbig(j, l) : Bbig(l, j));
        ref += p;
        mag += std::abs(p);
      }
      worst = std::max(worst, std::abs(Cbig(i, j) - ref) / (mag + 1e-30));
    }
  EXPECT_LT(worst, 2e-6) << "ta " << ta << " tb " << tb << " " << m << "x" << n << "x" << k;
  for (int j = 0; j < n; ++j)
    for (int i = m; i < Cbig.rows(); ++i)
      ASSERT_EQ(Cbig(i, j), C0(i, j)) << "wrote outside the block at " << i << "," << j;
  MatF two = C0;
  Eigen::setNbThreads(2);
  f32_on(kernel, ta, tb, m, n, k, Abig.data(), static_cast<int>(Abig.rows()), Bbig.data(),
         static_cast<int>(Bbig.rows()), two.data(), static_cast<int>(two.rows()), acc, bias.data(), false);
  Eigen::setNbThreads(saved);
  EXPECT_EQ(std::memcmp(two.data(), Cbig.data(), sizeof(float) * two.size()), 0) << "two threads differ";
}

INSTANTIATE_TEST_SUITE_P(Shapes, F32Shapes,
                         ::testing::Combine(::testing::Values(F32Kernel::kAvx2, F32Kernel::kAvx512),
                                            ::testing::Values(std::make_tuple(false, false, 256, 256, 256, false),
                                                              std::make_tuple(false, true, 256, 256, 256, true),
                                                              std::make_tuple(true, false, 256, 256, 256, true),
                                                              std::make_tuple(true, true, 64, 96, 128, false),
                                                              std::make_tuple(false, false, 33, 47, 65, true),
                                                              std::make_tuple(false, true, 50, 31, 77, false),
                                                              std::make_tuple(true, false, 45, 70, 600, true),
                                                              std::make_tuple(true, true, 17, 40, 15, true),
                                                              std::make_tuple(false, false, 8, 9, 1, true),
                                                              std::make_tuple(false, false, 300, 130, 520, false))));

class F32Kernels : public ::testing::TestWithParam<F32Kernel> {};
INSTANTIATE_TEST_SUITE_P(Kernels, F32Kernels, ::testing::Values(F32Kernel::kAvx2, F32Kernel::kAvx512),
                         [](const ::testing::TestParamInfo<F32Kernel>& i) {
                           return i.param == F32Kernel::kAvx2 ? std::string("avx2") : std::string("avx512");
                         });

// the epilogue gives exactly the product followed by a separate pass
TEST_P(F32Kernels, BiasAndRectifierEpilogueEqualsASeparatePass) {
  REQUIRE_F32_KERNEL(GetParam());
  for (auto [m, n, k, acc] :
       {std::tuple{256, 256, 256, false}, std::tuple{45, 70, 33, true}, std::tuple{33, 17, 14, false}}) {
    const MatF A = random_mat(m, k, 36), B = random_mat(k, n, 37), bias = random_mat(m, 1, 38);
    const MatF Cbig = random_mat(m + 3, n, 39);
    for (bool relu : {false, true}) {
      MatF plain = Cbig, fused = Cbig;
      f32_on(GetParam(), false, false, m, n, k, A.data(), m, B.data(), k, plain.data(), m + 3, acc);
      plain.topRows(m).colwise() += bias.col(0);
      if (relu) plain.topRows(m) = plain.topRows(m).cwiseMax(0.0f);
      f32_on(GetParam(), false, false, m, n, k, A.data(), m, B.data(), k, fused.data(), m + 3, acc, bias.data(), relu);
      EXPECT_EQ(std::memcmp(plain.data(), fused.data(), sizeof(float) * plain.size()), 0)
          << m << "x" << n << "x" << k << (relu ? " relu" : "") << (acc ? " accumulate" : "");
    }
  }
}

// the tape's layers on the kernel agree with Eigen's products to float32 rounding, and an IQL
// step repeats bit for bit
TEST_P(F32Kernels, TapeProductsMatchEigen) {
  REQUIRE_F32_KERNEL(GetParam());
  const MatF W = random_mat(2 * 64, 48, 6) * 0.2f, X = random_mat(2 * 48, 40, 7);
  const MatF bias = random_mat(2 * 64, 1, 9);
  auto run = [&](F32Kernel k, std::vector<MatF>& grads) {
    F32Guard g(k);
    Tape<float> t;
    Param<float> w("w", W.rows(), W.cols()), b("b", bias.rows(), 1), x("x", X.rows(), X.cols());
    w.value = W;
    b.value = bias;
    x.value = X;
    const Var ens = t.linear_relu(t.param(w), t.param(x), t.param(b), 2);
    const Var loss = t.sum(t.square(t.matmul(t.transpose(ens), ens)));
    t.backward(loss);
    grads = {w.grad, x.grad};
    return t.scalar(loss);
  };
  std::vector<MatF> ge, gk;
  const float le = run(F32Kernel::kEigen, ge), lk = run(GetParam(), gk);
  EXPECT_NEAR(lk, le, 1e-5 * std::abs(le));
  for (size_t i = 0; i < ge.size(); ++i) EXPECT_LT((gk[i] - ge[i]).norm() / ge[i].norm(), 1e-5) << "gradient " << i;
  IqlConfig cfg;
  cfg.obs_dim = 11;
  cfg.act_dim = 3;
  cfg.hidden = {64, 64};
  const Batch bt = rcfd_test::make_batch(11, 3, 64, 1);
  auto losses = [&] {
    F32Guard g(GetParam());
    Iql iql(cfg, 7);
    std::vector<double> out;
    for (int i = 0; i < 3; ++i) {
      const IqlLosses s = iql.update(bt);
      out.insert(out.end(), {s.q, s.value, s.actor});
    }
    return out;
  };
  EXPECT_EQ(losses(), losses());
}

// a NaN reaching the fused rectifier stays NaN, as Eigen's cwiseMax(0) in the separate pass keeps
// it (a diverged layer must not turn into zeros that hide it), on every kernel the CPU offers
TEST(Gemm, FusedRectifierKeepsNaN) {
  const int m = 40, n = 20, k = 16;
  MatF A = random_mat(m, k, 41), B = random_mat(k, n, 42);
  A(3, 5) = std::numeric_limits<float>::quiet_NaN();  // row 3 of C is NaN in every column
  MatF plain = A * B;
  plain = plain.cwiseMax(0.0f);
  auto check = [&](const char* name, auto&& gemm) {
    MatF fused(m, n);
    gemm(fused);
    for (int i = 0; i < m; ++i)
      for (int j = 0; j < n; ++j)
        EXPECT_EQ(std::isnan(fused(i, j)), std::isnan(plain(i, j))) << name << " at " << i << "," << j;
    EXPECT_TRUE(std::isnan(fused(3, 0))) << name;
  };
  for (F32Kernel kern : {F32Kernel::kAvx2, F32Kernel::kAvx512})
    if (f32_kernel_available(kern))
      check(f32_kernel_name(kern), [&](MatF& C) {
        f32_on(kern, false, false, m, n, k, A.data(), m, B.data(), k, C.data(), m, false, nullptr, true);
      });
  for (Bf16Kernel kern : {Bf16Kernel::kAmx, Bf16Kernel::kAvx512Bf16})
    if (bf16_kernel_available(kern))
      check(bf16_kernel_name(kern), [&](MatF& C) {
        gemm_on(kern, false, false, m, n, k, A.data(), m, B.data(), k, C.data(), m, false, nullptr, true);
      });
}
