// rcfd_core: basic numeric types shared by every module.
//
// Layout convention (stated once, used everywhere): matrices are Eigen column-major and hold ONE
// SAMPLE PER COLUMN. A minibatch of B observations of dimension d is a d x B matrix; a linear
// layer computes y = W x + b with W out x in and b out x 1. float32 in production, double in
// gradient tests.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <random>
#include <stdexcept>
#include <string>

namespace rcfd {

template <typename T>
using Mat = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
template <typename T>
using Vec = Eigen::Matrix<T, Eigen::Dynamic, 1>;
using MatF = Mat<float>;
using VecF = Vec<float>;
using MatD = Mat<double>;

/// "expected X, got Y" shape error with a hint of where it happened.
inline std::string shape_str(Eigen::Index r, Eigen::Index c) { return std::to_string(r) + "x" + std::to_string(c); }
[[noreturn]] inline void shape_error(const std::string& where, const std::string& expected, Eigen::Index r,
                                     Eigen::Index c) {
  throw std::invalid_argument(where + ": expected " + expected + ", got " + shape_str(r, c));
}

/// The one random source of a run: every component draws from an Rng seeded from --seed, so a run
/// is bit-identical on the same machine (std:: distributions are deterministic per libstdc++).
class Rng {
 public:
  explicit Rng(uint64_t seed = 0) : engine_(seed) {}
  void seed(uint64_t s) { engine_.seed(s); }
  /// uniform in [lo, hi)
  double uniform(double lo = 0.0, double hi = 1.0) {
    return lo + (hi - lo) * std::uniform_real_distribution<double>(0.0, 1.0)(engine_);
  }
  double normal(double mean = 0.0, double stddev = 1.0) {
    return std::normal_distribution<double>(mean, stddev)(engine_);
  }
  /// uniform integer in [0, n)
  uint64_t index(uint64_t n) { return std::uniform_int_distribution<uint64_t>(0, n - 1)(engine_); }
  uint64_t next() { return engine_(); }
  template <typename Derived>
  void fill_uniform(Eigen::MatrixBase<Derived>& m, double lo, double hi) {
    for (Eigen::Index j = 0; j < m.cols(); ++j)
      for (Eigen::Index i = 0; i < m.rows(); ++i) m(i, j) = static_cast<typename Derived::Scalar>(uniform(lo, hi));
  }
  template <typename Derived>
  void fill_normal(Eigen::MatrixBase<Derived>& m, double mean = 0.0, double stddev = 1.0) {
    for (Eigen::Index j = 0; j < m.cols(); ++j)
      for (Eigen::Index i = 0; i < m.rows(); ++i) m(i, j) = static_cast<typename Derived::Scalar>(normal(mean, stddev));
  }
  std::mt19937_64& engine() { return engine_; }

 private:
  std::mt19937_64 engine_;
};

}  // namespace rcfd
