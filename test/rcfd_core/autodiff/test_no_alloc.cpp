// Proves that a steady-state training step and single-sample inference do no heap allocation:
// every malloc/calloc/realloc/aligned allocation in the process is counted while they run.
#include <execinfo.h>
#include <gtest/gtest.h>
#include <rcfd_core/algorithms/iql.h>
#include <rcfd_core/autodiff/gemm.h>
#include <rcfd_core/rcfd/gcan_training.h>
#include <rcfd_core/rcfd/runtime.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <limits>

#include "linear_system.h"
#include "random_batch.h"

namespace {
std::atomic<long> g_allocs{0};
std::atomic<bool> g_counting{false};
// RCFD_ALLOC_TRACE=1 prints a backtrace of each counted allocation (to find the culprit)
inline void note_alloc() {
  if (!g_counting.load(std::memory_order_relaxed)) return;
  g_allocs.fetch_add(1, std::memory_order_relaxed);
  static const bool trace = std::getenv("RCFD_ALLOC_TRACE") != nullptr;
  if (trace && g_allocs.load() < 4) {
    g_counting = false;
    void* frames[16];
    const int n = backtrace(frames, 16);
    backtrace_symbols_fd(frames, n, 2);
    g_counting = true;
  }
}
}  // namespace

#if defined(__SANITIZE_ADDRESS__)
// under ASan the allocator is the sanitizer's: use its hooks (declared here: GCC ships no
// sanitizer/allocator_interface.h, but its libasan exports the function)
extern "C" int __sanitizer_install_malloc_and_free_hooks(void (*malloc_hook)(const volatile void*, size_t),
                                                         void (*free_hook)(const volatile void*));
extern "C" {
static void count_malloc(const volatile void*, size_t) { note_alloc(); }
static void count_free(const volatile void*) {}
}
static const int kHooks = __sanitizer_install_malloc_and_free_hooks(count_malloc, count_free);
#else
// glibc: interpose the allocation entry points and forward to glibc's implementations
extern "C" {
void* __libc_malloc(size_t);
void* __libc_calloc(size_t, size_t);
void* __libc_realloc(void*, size_t);
void* __libc_memalign(size_t, size_t);
void* malloc(size_t n) {
  note_alloc();
  return __libc_malloc(n);
}
void* calloc(size_t n, size_t s) {
  note_alloc();
  return __libc_calloc(n, s);
}
void* realloc(void* p, size_t n) {
  note_alloc();
  return __libc_realloc(p, n);
}
void* memalign(size_t a, size_t n) {
  note_alloc();
  return __libc_memalign(a, n);
}
void* aligned_alloc(size_t a, size_t n) {
  note_alloc();
  return __libc_memalign(a, n);
}
int posix_memalign(void** p, size_t a, size_t n) {
  note_alloc();
  *p = __libc_memalign(a, n);
  return *p ? 0 : 12;
}
}
static const int kHooks = 1;
#endif

using namespace rcfd;

using rcfd_test::make_batch;

TEST(NoAlloc, CounterWorks) {
  ASSERT_TRUE(kHooks);
  g_allocs = 0;
  g_counting = true;
  void* volatile p = std::malloc(64);
  std::vector<int>* volatile v = new std::vector<int>(100);
  g_counting = false;
  delete v;
  std::free(p);
  EXPECT_GE(g_allocs.load(), 2) << "the allocation counter does not see allocations";
}

class NoAllocThreads : public ::testing::TestWithParam<int> {};

// heap allocations counted in 5 steady-state IQL steps (Hopper sizes) after a 3-step warm-up that
// sizes the buffers and starts the thread pool
static long steady_state_iql_allocs(int threads) {
  Eigen::setNbThreads(threads);
  IqlConfig cfg;
  cfg.obs_dim = 11;
  cfg.act_dim = 3;
  cfg.hidden = {256, 256};
  Iql iql(cfg, 7);
  const Batch b1 = make_batch(11, 3, 256, 1), b2 = make_batch(11, 3, 256, 2);
  for (int i = 0; i < 3; ++i) iql.update(i % 2 ? b1 : b2);
  g_allocs = 0;
  g_counting = true;
  for (int i = 0; i < 5; ++i) iql.update(i % 2 ? b1 : b2);
  g_counting = false;
  return g_allocs.load();
}

TEST_P(NoAllocThreads, SteadyStateIqlStep) {
  EXPECT_EQ(steady_state_iql_allocs(GetParam()), 0)
      << "heap allocations in 5 steady-state IQL steps with " << GetParam() << " thread(s)";
}

INSTANTIATE_TEST_SUITE_P(Threads, NoAllocThreads, ::testing::Values(1, 2));

// the same with bf16 products on the CPU's best bf16 kernel (packing buffers grow in the warm-up
// only)
TEST_P(NoAllocThreads, SteadyStateIqlStepBf16) {
  if (best_bf16_kernel() == Bf16Kernel::kNone) GTEST_SKIP() << "no bf16 kernel (AMX-BF16 or AVX512-BF16) on this CPU";
  set_matmul_precision(MatmulPrecision::kBf16);
  const long allocs = steady_state_iql_allocs(GetParam());
  set_matmul_precision(MatmulPrecision::kFloat32);
  EXPECT_EQ(allocs, 0) << "heap allocations in 5 steady-state bf16 IQL steps with " << GetParam() << " thread(s)";
}

TEST(NoAlloc, SingleSampleInference) {
  Rng rng(3);
  DeterministicTanhPolicy pi("actor", 11, 3, {256, 256});
  pi.init(rng);
  VecF obs = VecF::Random(11), act(3);
  pi.act(obs, act);
  g_allocs = 0;
  g_counting = true;
  for (int i = 0; i < 100; ++i) {
    obs(0) = static_cast<float>(i) * 0.01f;
    pi.act(obs, act);
  }
  g_counting = false;
  EXPECT_EQ(g_allocs.load(), 0);
  EXPECT_TRUE(act.allFinite());
}

TEST(NoAlloc, RcfdRuntimeStep) {
  // a small trained diagnoser and an untrained RCFD policy: the work per call is what counts
  Dataset d = rcfd_test::linear_system_log(20, 60, 4);
  GcanConfig gc;
  gc.steps = 200;
  gc.batch = 32;
  const Gcan g = train_gcan(d, gc, 1);
  RcfdConfig cfg;
  cfg.iql.obs_dim = 4;
  cfg.iql.act_dim = 2;
  RcfdAlgorithm algo(cfg, 2);
  PolicyMeta meta;
  meta.algo = "rcfd";
  meta.env = "linear";
  meta.obs_names = d.info.observation_names;
  meta.act_names = d.info.action_names;
  meta.obs_mean = VecF::Zero(4);
  meta.obs_std = VecF::Ones(4);
  const std::string path =
      (std::filesystem::temp_directory_path() / ("rcfd_noalloc_" + std::to_string(::getpid()) + ".rcfd")).string();
  save_rcfd_bundle(path, meta, algo, &g);
  RcfdRuntime rt(path);
  rt.set_latch_offsets(true);  // every runtime path, the opt-in ones too
  std::filesystem::remove(path);
  auto st = rt.make_state();
  auto out = rt.make_output();
  VecF obs(4);
  for (int t = 0; t < 5; ++t) rt.step(st, d.obs.col(t), out);  // warm-up
  g_allocs = 0;
  g_counting = true;
  int flagged = 0;
  for (int t = 5; t < 60; ++t) {
    obs = d.obs.col(t);
    if (t % 7 <= 1) obs(1) += 3.0f;  // a corrupted channel, two states in a row (the second is diagnosed twice)
    if (t % 11 == 0) obs(2) = std::numeric_limits<float>::quiet_NaN();  // a missing one
    rt.step(st, obs, out);
    flagged += out.flagged > 0;
    if (t == 30) rt.reset(st);
  }
  g_counting = false;
  EXPECT_EQ(g_allocs.load(), 0) << "heap allocations in 55 runtime steps";
  EXPECT_GT(flagged, 5) << "the repair path must have run";
}

TEST(NoAlloc, GcanPredictOnEveryFloat32Kernel) {
  // 16 nodes: the per-step products take rcfd's float32 kernels where the CPU has them (the
  // linear system above has 7 and stays on Eigen)
  GcanConfig cfg;
  cfg.embed = 64;
  cfg.hidden = 128;
  Gcan g(cfg, 12, 3, {}, 3);
  g.freeze();
  const MatF feats = MatF::Random(cfg.window + 1, g.nodes()), mask = g.edge_mask();
  // on one thread and on two (policy_node runs with the process's default thread count)
  const int saved = Eigen::nbThreads();
  for (int threads : {1, 2})
    for (F32Kernel k : {F32Kernel::kEigen, F32Kernel::kAvx2, F32Kernel::kAvx512}) {
      if (!f32_kernel_available(k)) continue;
      Eigen::setNbThreads(threads);
      set_f32_kernel(k);
      GcanWorkspace w;
      g.predict(feats, mask, w);  // sizes the workspace and the kernel's panel once
      g_allocs = 0;
      g_counting = true;
      for (int i = 0; i < 50; ++i) g.predict(feats, mask, w);
      g_counting = false;
      EXPECT_EQ(g_allocs.load(), 0) << "heap allocations in 50 predictions on " << f32_kernel_name(k) << ", " << threads
                                    << " thread(s)";
    }
  Eigen::setNbThreads(saved);
  reset_f32_kernel();
}
