// rcfd_core: the tape. Each op's forward (Tape::<op>) and backward (Tape::backward_node, same
// order) are written close to the math; derived ops at the end use only primitives.
#include "rcfd_core/autodiff/tape.h"

#include "rcfd_core/autodiff/gemm.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <type_traits>

namespace rcfd {

namespace {

// bf16 on the AMX tile unit applies to dst = op(a) op(b) when this is a float tape, bf16 products
// were asked for and are available, and the product is large enough (gemm.h); otherwise Eigen
// computes it (and reports any shape mismatch)
template <typename T, typename MA, typename MB, typename MD>
bool bf16_fits(bool ta, const MA& a, bool tb, const MB& b, const MD& dst) {
  if constexpr (!std::is_same_v<T, float>) {
    return false;
  } else {
    if (effective_matmul_precision() != MatmulPrecision::kBf16) return false;
    const Eigen::Index m = ta ? a.cols() : a.rows(), k = ta ? a.rows() : a.cols();
    const Eigen::Index kb = tb ? b.cols() : b.rows(), n = tb ? b.rows() : b.cols();
    if (k != kb || dst.rows() != m || dst.cols() != n) return false;
    return bf16_worthwhile(m, n, k);
  }
}

template <typename MA, typename MB, typename MD>
void bf16_run(bool ta, const MA& a, bool tb, const MB& b, MD&& dst, bool accumulate, const float* bias = nullptr,
              bool relu = false) {
  gemm_bf16_amx(ta, tb, static_cast<int>(dst.rows()), static_cast<int>(dst.cols()),
                static_cast<int>(ta ? a.rows() : a.cols()), a.data(), static_cast<int>(a.outerStride()), b.data(),
                static_cast<int>(b.outerStride()), dst.data(), static_cast<int>(dst.outerStride()), accumulate, bias,
                relu);
}

// dst = op(a) op(b), or += when accumulate, in bf16 where it fits, then + bias per row of dst
// and the rectifier when asked; false: left to Eigen (and nothing done)
template <typename T, typename MA, typename MB, typename MD>
bool bf16_product(bool ta, const MA& a, bool tb, const MB& b, MD&& dst, bool accumulate, const T* bias = nullptr,
                  bool relu = false) {
  if (!bf16_fits<T>(ta, a, tb, b, dst)) return false;
  if constexpr (std::is_same_v<T, float>) bf16_run(ta, a, tb, b, dst, accumulate, bias, relu);
  return true;
}

constexpr std::array<const char*, static_cast<size_t>(Op::kCount)> kOpNames = {
    "leaf",        "matmul",      "linear",     "add",        "sub",        "mul",
    "div",         "scale",       "add_scalar", "relu",       "leaky_relu", "elu",
    "tanh",        "sigmoid",     "softplus",   "exp",        "log",        "square",
    "sqrt",        "abs",         "clamp",      "minimum",    "maximum",    "sum",
    "colwise_sum", "rowwise_sum", "slice_rows", "slice_cols", "concat_rows", "concat_cols",
    "transpose",   "gather_cols", "softmax",    "log_softmax", "logsumexp", "layer_norm",
    "l2_normalize", "smooth_l1",  "inverse",    "solve",      "matpow",     "trace",
    "quantile",    "stop_gradient", "graph_aggregate", "linear_relu"};
static_assert(kOpNames.size() == static_cast<size_t>(Op::kCount), "op name table out of sync");
static_assert(kOpNames.back() != nullptr, "op name table has a hole");

enum Bcast : int { kSame = 0, kColVec = 1, kRowVec = 2, kScalar = 3 };

// calls f with b expanded (lazily) to r x c according to the broadcast mode
template <typename T, typename F>
void with_bcast(int mode, const Mat<T>& b, Eigen::Index r, Eigen::Index c, F&& f) {
  switch (mode) {
    case kSame: f(b.array()); break;
    case kColVec: f(b.col(0).array().replicate(1, c)); break;
    case kRowVec: f(b.row(0).array().replicate(r, 1)); break;
    case kScalar: f(Eigen::Array<T, Eigen::Dynamic, Eigen::Dynamic>::Constant(r, c, b(0, 0))); break;
    default: throw std::logic_error("bad broadcast mode");
  }
}
}  // namespace

const char* op_name(Op op) {
  const auto i = static_cast<size_t>(op);
  return i < kOpNames.size() ? kOpNames[i] : "unknown";
}

// ---------------------------------------------------------------------------------------------
// recording helpers

template <typename T>
typename Tape<T>::Node& Tape<T>::push(Op op, int a, int b) {
  if (static_cast<size_t>(size_) == nodes_.size()) nodes_.push_back(std::make_unique<Node>());
  Node& n = *nodes_[static_cast<size_t>(size_)];
  n.op = op;
  n.a = a;
  n.b = b;
  n.bcast = kSame;
  n.val = &n.own_val;
  n.grad = &n.own_grad;
  n.fresh = &n.grad_fresh;
  n.inputs.clear();
  n.index.clear();
  n.requires_grad = (a >= 0 && nodes_[static_cast<size_t>(a)]->requires_grad) ||
                    (b >= 0 && nodes_[static_cast<size_t>(b)]->requires_grad);
  return n;
}

template <typename T>
Var Tape<T>::finish(Node&) {
  return Var{size_++};
}

template <typename T>
int Tape<T>::broadcast_mode(const char* where, const Matrix& a, const Matrix& b) const {
  if (a.rows() == b.rows() && a.cols() == b.cols()) return kSame;
  if (b.rows() == 1 && b.cols() == 1) return kScalar;
  if (b.rows() == a.rows() && b.cols() == 1) return kColVec;
  if (b.cols() == a.cols() && b.rows() == 1) return kRowVec;
  shape_error(where, shape_str(a.rows(), a.cols()) + " (or a row/column vector or scalar of it)",
              b.rows(), b.cols());
}

template <typename T>
T Tape<T>::scalar(Var v) const {
  const Matrix& m = value(v);
  if (m.rows() != 1 || m.cols() != 1) shape_error("Tape::scalar", "1x1", m.rows(), m.cols());
  return m(0, 0);
}

// the one place gradients are added: whole-matrix form
template <typename T>
template <typename E>
void Tape<T>::accumulate(int id, const E& e) {
  Node& n = *nodes_[static_cast<size_t>(id)];
  if (!n.requires_grad) return;
  Matrix& g = *n.grad;
  if (g.rows() != e.rows() || g.cols() != e.cols())
    shape_error(std::string("backward of ") + op_name(n.op) + " (gradient)",
                shape_str(g.rows(), g.cols()), e.rows(), e.cols());
  if (*n.fresh) {
    g.noalias() = e;
    *n.fresh = false;
  } else {
    g.noalias() += e;
  }
}

template <typename T>
typename Tape<T>::Matrix& Tape<T>::partial_grad(Node& n) {
  if (*n.fresh) {
    n.grad->setZero();
    *n.fresh = false;
  }
  return *n.grad;
}

template <typename T>
template <typename MA, typename MB>
bool Tape<T>::accumulate_bf16(int id, bool ta, const MA& a, bool tb, const MB& b) {
  Node& n = *nodes_[static_cast<size_t>(id)];
  if (!n.requires_grad) return true;
  if (!bf16_fits<T>(ta, a, tb, b, *n.grad)) return false;
  if constexpr (std::is_same_v<T, float>) bf16_run(ta, a, tb, b, *n.grad, !*n.fresh);
  *n.fresh = false;
  return true;
}

// ... and its broadcast-reducing form: e has the full r x c shape, reduced to b's shape
template <typename T>
template <typename E>
void Tape<T>::accumulate_reduced(int id, int bcast, const E& e) {
  Node& n = *nodes_[static_cast<size_t>(id)];
  if (!n.requires_grad) return;
  switch (bcast) {
    case kSame: accumulate(id, e.matrix()); break;
    case kColVec: accumulate(id, e.rowwise().sum().matrix()); break;
    case kRowVec: accumulate(id, e.colwise().sum().matrix()); break;
    case kScalar: accumulate(id, Matrix::Constant(1, 1, e.sum())); break;
    default: throw std::logic_error("bad broadcast mode");
  }
}

// ---------------------------------------------------------------------------------------------
// leaves

template <typename T>
Var Tape<T>::input(const Eigen::Ref<const Matrix>& x) {
  Node& n = push(Op::kLeaf);
  n.own_val = x;
  return finish(n);
}

template <typename T>
Var Tape<T>::variable(const Eigen::Ref<const Matrix>& x) {
  Node& n = push(Op::kLeaf);
  n.own_val = x;
  n.requires_grad = true;
  return finish(n);
}

template <typename T>
Var Tape<T>::constant(const Matrix& x) {
  Node& n = push(Op::kLeaf);
  n.val = const_cast<Matrix*>(&x);  // leaves are never written
  return finish(n);
}

template <typename T>
Var Tape<T>::param(Param<T>& p) {
  Node& n = push(Op::kLeaf);
  n.val = &p.value;
  n.grad = &p.grad;
  n.requires_grad = true;
  return finish(n);
}

// ---------------------------------------------------------------------------------------------
// forward

template <typename T>
Var Tape<T>::matmul(Var a, Var b) {
  const Matrix &A = value(a), &B = value(b);
  if (A.cols() != B.rows())
    shape_error("matmul", "right operand with " + std::to_string(A.cols()) + " rows", B.rows(), B.cols());
  Node& n = push(Op::kMatMul, a.id, b.id);
  // c = a b
  n.own_val.resize(A.rows(), B.cols());
  if (!bf16_product<T>(false, A, false, B, n.own_val, false)) n.own_val.noalias() = A * B;
  return finish(n);
}

template <typename T>
Var Tape<T>::linear(Var w, Var x, Var b, int members) {
  return affine(Op::kLinear, w, x, b, members);
}

template <typename T>
Var Tape<T>::linear_relu(Var w, Var x, Var b, int members) {
  return affine(Op::kLinearRelu, w, x, b, members);
}

template <typename T>
Var Tape<T>::affine(Op op, Var w, Var x, Var b, int members) {
  const Matrix &W = value(w), &X = value(x), &Bv = value(b);
  if (members < 1 || W.rows() % members != 0)
    throw std::invalid_argument("linear: weight rows (" + std::to_string(W.rows()) +
                                ") not divisible by members (" + std::to_string(members) + ")");
  const Eigen::Index out = W.rows() / members, in = W.cols();
  const bool shared = X.rows() == in;
  if (!shared && X.rows() != members * in)
    shape_error("linear input", std::to_string(in) + " or " + std::to_string(members * in) + " rows",
                X.rows(), X.cols());
  if (Bv.rows() != W.rows() || Bv.cols() != 1) shape_error("linear bias", shape_str(W.rows(), 1), Bv.rows(), Bv.cols());
  Node& n = push(op, w.id, x.id);
  n.i0 = members;
  n.i1 = b.id;
  n.requires_grad = n.requires_grad || node(b).requires_grad;
  Matrix& Y = n.own_val;
  Y.resize(W.rows(), X.cols());
  // y_k = W_k x_k + b_k (the tile unit adds the bias and rectifies as it writes; Eigen: a pass)
  const bool relu = op == Op::kLinearRelu;
  bool done = true;
  if (shared) {
    if (!bf16_product<T>(false, W, false, X, Y, false, Bv.data(), relu)) {
      Y.noalias() = W * X;
      done = false;
    }
  } else {
    for (int k = 0; k < members; ++k) {
      const auto Wk = W.middleRows(k * out, out);
      const auto Xk = X.middleRows(k * in, in);
      if (!bf16_product<T>(false, Wk, false, Xk, Y.middleRows(k * out, out), false, Bv.data() + k * out, relu)) {
        Y.middleRows(k * out, out).noalias() = Wk * Xk;
        done = false;  // (every member has the same sizes: all or none on the tile unit)
      }
    }
  }
  if (!done) {
    if (relu)
      Y = (Y.colwise() + Bv.col(0)).cwiseMax(T(0));
    else
      Y.colwise() += Bv.col(0);
  }
  return finish(n);
}

template <typename T>
Var Tape<T>::transpose(Var a) {
  Node& n = push(Op::kTranspose, a.id);
  n.own_val = value(a).transpose();
  return finish(n);
}

template <typename T>
Var Tape<T>::inverse(Var a) {
  const Matrix& A = value(a);
  if (A.rows() != A.cols()) shape_error("inverse", "a square matrix", A.rows(), A.cols());
  Node& n = push(Op::kInverse, a.id);
  if (!n.lu) n.lu = std::make_unique<Eigen::PartialPivLU<Matrix>>(A.rows());
  n.lu->compute(A);
  n.own_val = n.lu->inverse();
  if (!n.own_val.allFinite()) throw std::domain_error("inverse: matrix is singular");
  return finish(n);
}

template <typename T>
Var Tape<T>::solve(Var a, Var b) {
  const Matrix &A = value(a), &B = value(b);
  if (A.rows() != A.cols()) shape_error("solve", "a square matrix", A.rows(), A.cols());
  if (B.rows() != A.rows()) shape_error("solve right-hand side", std::to_string(A.rows()) + " rows", B.rows(), B.cols());
  Node& n = push(Op::kSolve, a.id, b.id);
  if (!n.lu) n.lu = std::make_unique<Eigen::PartialPivLU<Matrix>>(A.rows());
  n.lu->compute(A);
  n.aux = n.lu->inverse();  // kept for the backward pass: d b = A^-T d x
  if (!n.aux.allFinite()) throw std::domain_error("solve: matrix is singular");
  n.own_val.resize(B.rows(), B.cols());
  n.own_val.noalias() = n.aux * B;
  return finish(n);
}

template <typename T>
Var Tape<T>::matpow(Var a, int k) {
  const Matrix& A = value(a);
  if (A.rows() != A.cols()) shape_error("matpow", "a square matrix", A.rows(), A.cols());
  if (k < 0) throw std::invalid_argument("matpow: exponent must be >= 0, got " + std::to_string(k));
  Node& n = push(Op::kMatPow, a.id);
  n.i0 = k;
  // pows[i] = a^i, i = 0..k
  n.pows.resize(static_cast<size_t>(k) + 1);
  n.pows[0].setIdentity(A.rows(), A.cols());
  for (int i = 1; i <= k; ++i) {
    n.pows[i].resize(A.rows(), A.cols());
    n.pows[i].noalias() = n.pows[i - 1] * A;
  }
  n.own_val = n.pows[static_cast<size_t>(k)];
  return finish(n);
}

template <typename T>
Var Tape<T>::trace(Var a) {
  const Matrix& A = value(a);
  if (A.rows() != A.cols()) shape_error("trace", "a square matrix", A.rows(), A.cols());
  Node& n = push(Op::kTrace, a.id);
  n.own_val.resize(1, 1);
  n.own_val(0, 0) = A.trace();
  return finish(n);
}

template <typename T>
Var Tape<T>::graph_aggregate(Var v, Var a, int nodes) {
  const Matrix &V = value(v), &A = value(a);
  if (nodes < 1 || V.cols() % nodes != 0)
    shape_error("graph_aggregate features", "a multiple of " + std::to_string(nodes) + " columns", V.rows(), V.cols());
  if (A.rows() != nodes || A.cols() != V.cols())
    shape_error("graph_aggregate adjacency", shape_str(nodes, V.cols()), A.rows(), A.cols());
  Node& n = push(Op::kGraphAggregate, v.id, a.id);
  n.i0 = nodes;
  n.own_val.resize(V.rows(), V.cols());
  for (Eigen::Index c = 0; c < V.cols(); c += nodes)
    n.own_val.middleCols(c, nodes).noalias() = V.middleCols(c, nodes) * A.middleCols(c, nodes).transpose();
  return finish(n);
}

template <typename T>
Var Tape<T>::binary(Op op, Var a, Var b) {
  const Matrix &A = value(a), &B = value(b);
  const int mode = broadcast_mode(op_name(op), A, B);
  Node& n = push(op, a.id, b.id);
  n.bcast = mode;
  n.own_val.resize(A.rows(), A.cols());
  auto Y = n.own_val.array();
  with_bcast<T>(mode, B, A.rows(), A.cols(), [&](const auto& Bx) {
    switch (op) {
      case Op::kAdd: Y = A.array() + Bx; break;
      case Op::kSub: Y = A.array() - Bx; break;
      case Op::kMul: Y = A.array() * Bx; break;
      case Op::kDiv: Y = A.array() / Bx; break;
      case Op::kMinimum: Y = A.array().min(Bx); break;
      case Op::kMaximum: Y = A.array().max(Bx); break;
      default: throw std::logic_error(std::string("not a binary op: ") + op_name(op));
    }
  });
  return finish(n);
}

template <typename T> Var Tape<T>::add(Var a, Var b) { return binary(Op::kAdd, a, b); }
template <typename T> Var Tape<T>::sub(Var a, Var b) { return binary(Op::kSub, a, b); }
template <typename T> Var Tape<T>::mul(Var a, Var b) { return binary(Op::kMul, a, b); }
template <typename T> Var Tape<T>::div(Var a, Var b) { return binary(Op::kDiv, a, b); }
template <typename T> Var Tape<T>::minimum(Var a, Var b) { return binary(Op::kMinimum, a, b); }
template <typename T> Var Tape<T>::maximum(Var a, Var b) { return binary(Op::kMaximum, a, b); }

template <typename T>
Var Tape<T>::unary(Op op, Var a, T s0, T s1) {
  const auto X = value(a).array();
  Node& n = push(op, a.id);
  n.s0 = s0;
  n.s1 = s1;
  n.own_val.resize(value(a).rows(), value(a).cols());
  auto Y = n.own_val.array();
  switch (op) {
    case Op::kScale: Y = X * s0; break;
    case Op::kAddScalar: Y = X + s0; break;
    case Op::kRelu: Y = X.max(T(0)); break;
    case Op::kLeakyRelu: Y = (X > T(0)).select(X, X * s0); break;
    case Op::kElu: Y = (X > T(0)).select(X, s0 * (X.exp() - T(1))); break;
    case Op::kTanh: Y = X.tanh(); break;
    case Op::kSigmoid: Y = T(1) / (T(1) + (-X).exp()); break;
    // softplus = max(x, 0) + log1p(exp(-|x|)), stable for large |x|
    case Op::kSoftplus: Y = X.max(T(0)) + (-X.abs()).exp().log1p(); break;
    case Op::kExp: Y = X.exp(); break;
    case Op::kLog: Y = X.log(); break;
    case Op::kSquare: Y = X.square(); break;
    case Op::kSqrt: Y = X.sqrt(); break;
    case Op::kAbs: Y = X.abs(); break;
    case Op::kClamp: Y = X.max(s0).min(s1); break;
    case Op::kSmoothL1:
      Y = (X.abs() < s0).select(T(0.5) * X.square() / s0, X.abs() - T(0.5) * s0);
      break;
    default: throw std::logic_error(std::string("not a unary op: ") + op_name(op));
  }
  return finish(n);
}

template <typename T> Var Tape<T>::scale(Var a, T s) { return unary(Op::kScale, a, s); }
template <typename T> Var Tape<T>::add_scalar(Var a, T s) { return unary(Op::kAddScalar, a, s); }
template <typename T> Var Tape<T>::relu(Var a) { return unary(Op::kRelu, a); }
template <typename T> Var Tape<T>::leaky_relu(Var a, T slope) { return unary(Op::kLeakyRelu, a, slope); }
template <typename T> Var Tape<T>::elu(Var a, T alpha) { return unary(Op::kElu, a, alpha); }
template <typename T> Var Tape<T>::tanh(Var a) { return unary(Op::kTanh, a); }
template <typename T> Var Tape<T>::sigmoid(Var a) { return unary(Op::kSigmoid, a); }
template <typename T> Var Tape<T>::softplus(Var a) { return unary(Op::kSoftplus, a); }
template <typename T> Var Tape<T>::exp(Var a) { return unary(Op::kExp, a); }
template <typename T> Var Tape<T>::log(Var a) { return unary(Op::kLog, a); }
template <typename T> Var Tape<T>::square(Var a) { return unary(Op::kSquare, a); }
template <typename T> Var Tape<T>::sqrt(Var a) { return unary(Op::kSqrt, a); }
template <typename T> Var Tape<T>::abs(Var a) { return unary(Op::kAbs, a); }
template <typename T>
Var Tape<T>::clamp(Var a, T lo, T hi) {
  if (!(lo <= hi)) throw std::invalid_argument("clamp: lo must be <= hi");
  return unary(Op::kClamp, a, lo, hi);
}
template <typename T>
Var Tape<T>::smooth_l1(Var d, T beta) {
  if (!(beta > 0)) throw std::invalid_argument("smooth_l1: beta must be > 0");
  return unary(Op::kSmoothL1, d, beta);
}

template <typename T>
Var Tape<T>::stop_gradient(Var a) {
  Node& n = push(Op::kStopGradient, a.id);
  n.val = node(a).val;  // shares the value, cuts the graph
  n.requires_grad = false;
  return finish(n);
}

template <typename T>
Var Tape<T>::sum(Var a) {
  Node& n = push(Op::kSum, a.id);
  n.own_val.resize(1, 1);
  n.own_val(0, 0) = value(a).sum();
  return finish(n);
}

template <typename T>
Var Tape<T>::colwise_sum(Var a) {
  Node& n = push(Op::kColwiseSum, a.id);
  n.own_val.resize(1, value(a).cols());
  n.own_val.noalias() = value(a).colwise().sum();
  return finish(n);
}

template <typename T>
Var Tape<T>::rowwise_sum(Var a) {
  Node& n = push(Op::kRowwiseSum, a.id);
  n.own_val.resize(value(a).rows(), 1);
  n.own_val.noalias() = value(a).rowwise().sum();
  return finish(n);
}

template <typename T>
Var Tape<T>::slice_rows(Var a, int start, int count) {
  const Matrix& A = value(a);
  if (start < 0 || count < 0 || start + count > A.rows())
    throw std::invalid_argument("slice_rows: rows [" + std::to_string(start) + ", " +
                                std::to_string(start + count) + ") outside 0.." + std::to_string(A.rows()));
  Node& n = push(Op::kSliceRows, a.id);
  n.i0 = start;
  n.own_val = A.middleRows(start, count);
  return finish(n);
}

template <typename T>
Var Tape<T>::slice_cols(Var a, int start, int count) {
  const Matrix& A = value(a);
  if (start < 0 || count < 0 || start + count > A.cols())
    throw std::invalid_argument("slice_cols: columns [" + std::to_string(start) + ", " +
                                std::to_string(start + count) + ") outside 0.." + std::to_string(A.cols()));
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
    if (value(p).cols() != cols) shape_error("concat_rows part", std::to_string(cols) + " columns", value(p).rows(), value(p).cols());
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
    if (value(p).rows() != rows) shape_error("concat_cols part", std::to_string(rows) + " rows", value(p).rows(), value(p).cols());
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
  // y = (x - mean) / sqrt(var + eps), biased variance over the rows of each column
  for (Eigen::Index j = 0; j < X.cols(); ++j) {
    const T mu = X.col(j).mean();
    Y.col(j).array() = X.col(j).array() - mu;
    const T var = Y.col(j).squaredNorm() / static_cast<T>(X.rows());
    inv_std(0, j) = T(1) / std::sqrt(var + eps);
    Y.col(j) *= inv_std(0, j);
  }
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

// ---------------------------------------------------------------------------------------------
// backward

template <typename T>
void Tape<T>::backward(Var loss) {
  const Matrix& L = value(loss);
  if (L.rows() != 1 || L.cols() != 1) shape_error("backward", "a 1x1 loss", L.rows(), L.cols());
  if (!node(loss).requires_grad)
    throw std::invalid_argument("backward: the loss does not depend on any parameter or variable");
  // every gradient starts fresh: sized, not zeroed, its first contribution written. Leaves of
  // the same parameter share its gradient buffer, and so its flag.
  grad_leaves_.clear();
  for (int i = 0; i <= loss.id; ++i) {
    Node& n = *nodes_[static_cast<size_t>(i)];
    if (!n.requires_grad) continue;
    n.grad->resize(n.val->rows(), n.val->cols());
    n.grad_fresh = true;
    n.fresh = &n.grad_fresh;
    if (n.op != Op::kLeaf) continue;
    for (int j : grad_leaves_)
      if (nodes_[static_cast<size_t>(j)]->grad == n.grad) {
        n.fresh = nodes_[static_cast<size_t>(j)]->fresh;
        break;
      }
    grad_leaves_.push_back(i);
  }
  Node& top = node(loss);
  (*top.grad)(0, 0) = T(1);
  *top.fresh = false;
  // one reverse loop: the recording order is topological, so a record's gradient is complete
  // when it is reached; one still fresh received nothing, is zero and passes nothing on
  for (int i = loss.id; i >= 0; --i) {
    Node& n = *nodes_[static_cast<size_t>(i)];
    if (!n.requires_grad || n.op == Op::kLeaf) continue;
    if (*n.fresh) {
      n.grad->setZero();  // grad() of it reads zero
      *n.fresh = false;
      continue;
    }
    backward_node(n);
  }
  // parameters (and variables) the loss does not reach: a zero gradient
  for (int i : grad_leaves_) {
    Node& n = *nodes_[static_cast<size_t>(i)];
    if (*n.fresh) {
      n.grad->setZero();
      *n.fresh = false;
    }
  }
}

template <typename T>
void Tape<T>::backward_node(Node& n) {
  const Matrix& dY = *n.grad;
  const Matrix& Y = *n.val;
  switch (n.op) {
    case Op::kMatMul: {
      const Matrix &A = *nodes_[n.a]->val, &B = *nodes_[n.b]->val;
      // da = dc b^T, db = a^T dc
      if (!accumulate_bf16(n.a, false, dY, true, B)) accumulate(n.a, dY * B.transpose());
      if (!accumulate_bf16(n.b, true, A, false, dY)) accumulate(n.b, A.transpose() * dY);
      break;
    }
    case Op::kLinearRelu:
      // through the rectifier first: dz = dy where y > 0
      n.aux.resize(Y.rows(), Y.cols());
      n.aux = (Y.array() > T(0)).select(dY.array(), T(0)).matrix();
      [[fallthrough]];
    case Op::kLinear: {
      const Matrix& dZ = n.op == Op::kLinearRelu ? n.aux : dY;
      const Matrix &W = *nodes_[n.a]->val, &X = *nodes_[n.b]->val;
      const int members = n.i0;
      const Eigen::Index out = W.rows() / members, in = W.cols();
      if (X.rows() == in) {
        // dW = dy x^T, dx = W^T dy
        if (!accumulate_bf16(n.a, false, dZ, true, X)) accumulate(n.a, dZ * X.transpose());
        if (!accumulate_bf16(n.b, true, W, false, dZ)) accumulate(n.b, W.transpose() * dZ);
      } else {
        Node &nw = *nodes_[n.a], &nx = *nodes_[n.b];
        // the members' blocks tile the input gradient exactly: a fresh one is written, not added to
        const bool x_fresh = nx.requires_grad && *nx.fresh, w_fresh = nw.requires_grad && *nw.fresh;  // (and the weight's)
        if (nx.requires_grad) *nx.fresh = false;
        if (nw.requires_grad) *nw.fresh = false;
        for (int k = 0; k < members; ++k) {
          const auto dYk = dZ.middleRows(k * out, out);
          if (nw.requires_grad) {
            auto g = nw.grad->middleRows(k * out, out);
            const auto Xk = X.middleRows(k * in, in);
            if (!bf16_product<T>(false, dYk, true, Xk, g, !w_fresh)) {
              if (w_fresh)
                g.noalias() = dYk * Xk.transpose();
              else
                g.noalias() += dYk * Xk.transpose();
            }
          }
          if (nx.requires_grad) {
            auto g = nx.grad->middleRows(k * in, in);
            const auto Wk = W.middleRows(k * out, out);
            if (!bf16_product<T>(true, Wk, false, dYk, g, !x_fresh)) {
              if (x_fresh)
                g.noalias() = Wk.transpose() * dYk;
              else
                g.noalias() += Wk.transpose() * dYk;
            }
          }
        }
        if (nw.requires_grad && (nw.grad->rows() != W.rows() || nw.grad->cols() != W.cols()))
          shape_error("backward of linear (ensemble weight)", shape_str(W.rows(), W.cols()), nw.grad->rows(), nw.grad->cols());
        if (nx.requires_grad && (nx.grad->rows() != X.rows() || nx.grad->cols() != X.cols()))
          shape_error("backward of linear (ensemble input)", shape_str(X.rows(), X.cols()), nx.grad->rows(), nx.grad->cols());
      }
      // db = sum over columns of dy
      accumulate(n.i1, dZ.rowwise().sum());
      break;
    }
    case Op::kAdd:
      accumulate(n.a, dY);
      accumulate_reduced(n.b, n.bcast, dY.array());
      break;
    case Op::kSub:
      accumulate(n.a, dY);
      accumulate_reduced(n.b, n.bcast, -dY.array());
      break;
    case Op::kMul: {
      const Matrix &A = *nodes_[n.a]->val, &B = *nodes_[n.b]->val;
      with_bcast<T>(n.bcast, B, A.rows(), A.cols(), [&](const auto& Bx) {
        accumulate(n.a, (dY.array() * Bx).matrix());
      });
      accumulate_reduced(n.b, n.bcast, dY.array() * A.array());
      break;
    }
    case Op::kDiv: {
      const Matrix &A = *nodes_[n.a]->val, &B = *nodes_[n.b]->val;
      // da = dy / b, db = -dy a / b^2 = -dy y / b
      with_bcast<T>(n.bcast, B, A.rows(), A.cols(), [&](const auto& Bx) {
        accumulate(n.a, (dY.array() / Bx).matrix());
        accumulate_reduced(n.b, n.bcast, -dY.array() * Y.array() / Bx);
      });
      break;
    }
    case Op::kMinimum:
    case Op::kMaximum: {
      const Matrix &A = *nodes_[n.a]->val, &B = *nodes_[n.b]->val;
      const bool is_min = n.op == Op::kMinimum;
      // the gradient goes to the selected operand (ties: to a)
      with_bcast<T>(n.bcast, B, A.rows(), A.cols(), [&](const auto& Bx) {
        if (is_min) {
          accumulate(n.a, (A.array() <= Bx).select(dY.array(), T(0)).matrix());
          accumulate_reduced(n.b, n.bcast, (A.array() <= Bx).select(T(0), dY.array()));
        } else {
          accumulate(n.a, (A.array() >= Bx).select(dY.array(), T(0)).matrix());
          accumulate_reduced(n.b, n.bcast, (A.array() >= Bx).select(T(0), dY.array()));
        }
      });
      break;
    }
    case Op::kScale: accumulate(n.a, dY * n.s0); break;
    case Op::kAddScalar: accumulate(n.a, dY); break;
    case Op::kRelu: accumulate(n.a, (Y.array() > T(0)).select(dY.array(), T(0)).matrix()); break;
    case Op::kLeakyRelu: {
      const Matrix& X = *nodes_[n.a]->val;
      accumulate(n.a, (X.array() > T(0)).select(dY.array(), dY.array() * n.s0).matrix());
      break;
    }
    case Op::kElu: {
      // x > 0: 1, else alpha exp(x) = y + alpha
      const Matrix& X = *nodes_[n.a]->val;
      accumulate(n.a, (X.array() > T(0)).select(dY.array(), dY.array() * (Y.array() + n.s0)).matrix());
      break;
    }
    case Op::kTanh: accumulate(n.a, (dY.array() * (T(1) - Y.array().square())).matrix()); break;
    case Op::kSigmoid: accumulate(n.a, (dY.array() * Y.array() * (T(1) - Y.array())).matrix()); break;
    case Op::kSoftplus: {
      // d softplus = sigmoid(x)
      const Matrix& X = *nodes_[n.a]->val;
      accumulate(n.a, (dY.array() / (T(1) + (-X.array()).exp())).matrix());
      break;
    }
    case Op::kExp: accumulate(n.a, (dY.array() * Y.array()).matrix()); break;
    case Op::kLog: accumulate(n.a, (dY.array() / nodes_[n.a]->val->array()).matrix()); break;
    case Op::kSquare: accumulate(n.a, (dY.array() * T(2) * nodes_[n.a]->val->array()).matrix()); break;
    case Op::kSqrt: accumulate(n.a, (dY.array() * T(0.5) / Y.array()).matrix()); break;
    case Op::kAbs: accumulate(n.a, (dY.array() * nodes_[n.a]->val->array().sign()).matrix()); break;
    case Op::kClamp: {
      const auto X = nodes_[n.a]->val->array();
      accumulate(n.a, (X >= n.s0 && X <= n.s1).select(dY.array(), T(0)).matrix());
      break;
    }
    case Op::kSmoothL1: {
      // |d| < beta: d / beta, else sign(d)
      const auto X = nodes_[n.a]->val->array();
      accumulate(n.a, (X.abs() < n.s0).select(dY.array() * X / n.s0, dY.array() * X.sign()).matrix());
      break;
    }
    case Op::kStopGradient: break;  // never reached: requires_grad is false
    case Op::kSum: {
      const Matrix& A = *nodes_[n.a]->val;
      accumulate(n.a, Matrix::Constant(A.rows(), A.cols(), dY(0, 0)));
      break;
    }
    case Op::kColwiseSum: accumulate(n.a, dY.row(0).replicate(nodes_[n.a]->val->rows(), 1)); break;
    case Op::kRowwiseSum: accumulate(n.a, dY.col(0).replicate(1, nodes_[n.a]->val->cols())); break;
    case Op::kSliceRows: {
      Node& na = *nodes_[n.a];
      if (na.requires_grad) {
        if (n.i0 + dY.rows() > na.grad->rows()) shape_error("backward of slice_rows", "rows in range", dY.rows(), dY.cols());
        partial_grad(na).middleRows(n.i0, dY.rows()) += dY;
      }
      break;
    }
    case Op::kSliceCols: {
      Node& na = *nodes_[n.a];
      if (na.requires_grad) {
        if (n.i0 + dY.cols() > na.grad->cols()) shape_error("backward of slice_cols", "columns in range", dY.rows(), dY.cols());
        partial_grad(na).middleCols(n.i0, dY.cols()) += dY;
      }
      break;
    }
    case Op::kConcatRows: {
      Eigen::Index r = 0;
      for (int id : n.inputs) {
        const Eigen::Index rows = nodes_[id]->val->rows();
        accumulate(id, dY.middleRows(r, rows));
        r += rows;
      }
      break;
    }
    case Op::kConcatCols: {
      Eigen::Index c = 0;
      for (int id : n.inputs) {
        const Eigen::Index cols = nodes_[id]->val->cols();
        accumulate(id, dY.middleCols(c, cols));
        c += cols;
      }
      break;
    }
    case Op::kTranspose: accumulate(n.a, dY.transpose()); break;
    case Op::kGatherCols: {
      // scatter-add dy's columns back to their source columns
      const Matrix& A = *nodes_[n.a]->val;
      n.aux.setZero(A.rows(), A.cols());
      for (size_t j = 0; j < n.index.size(); ++j) n.aux.col(n.index[j]) += dY.col(static_cast<Eigen::Index>(j));
      accumulate(n.a, n.aux);
      break;
    }
    case Op::kSoftmax: {
      // dx = y (dy - sum(dy y))
      n.aux.resize(1, Y.cols());
      n.aux.noalias() = (dY.array() * Y.array()).colwise().sum().matrix();
      accumulate(n.a, (Y.array() * (dY.array().rowwise() - n.aux.row(0).array())).matrix());
      break;
    }
    case Op::kLogSoftmax: {
      // dx = dy - softmax(x) sum(dy)
      n.aux.resize(1, Y.cols());
      n.aux.noalias() = dY.colwise().sum();
      accumulate(n.a, (dY.array() - Y.array().exp().rowwise() * n.aux.row(0).array()).matrix());
      break;
    }
    case Op::kLogSumExp: {
      // dx = exp(x - y) dy
      const Matrix& X = *nodes_[n.a]->val;
      accumulate(n.a, ((X.array().rowwise() - Y.row(0).array()).exp().rowwise() * dY.row(0).array()).matrix());
      break;
    }
    case Op::kLayerNorm: {
      // dx = inv_std (dy - mean(dy) - y mean(dy y)), per column
      const auto rows = static_cast<T>(Y.rows());
      n.aux.resize(1, Y.cols());
      n.aux.noalias() = dY.colwise().sum() / rows;
      if (n.pows.size() != 1) n.pows.resize(1);
      Matrix& mean_dyy = n.pows[0];
      mean_dyy.resize(1, Y.cols());
      mean_dyy.noalias() = (dY.array() * Y.array()).colwise().sum().matrix() / rows;
      accumulate(n.a, (((dY.array().rowwise() - n.aux.row(0).array()) -
                        Y.array().rowwise() * mean_dyy.row(0).array())
                           .rowwise() *
                       n.aux2.row(0).array())
                          .matrix());
      break;
    }
    case Op::kL2Normalize: {
      // dx = (dy - y sum(dy y)) / n where the norm was not clamped, dy / eps where it was
      const Matrix& X = *nodes_[n.a]->val;
      n.aux2.resize(1, Y.cols());
      for (Eigen::Index j = 0; j < Y.cols(); ++j)
        n.aux2(0, j) = X.col(j).norm() > n.s0 ? dY.col(j).dot(Y.col(j)) : T(0);
      accumulate(n.a, ((dY.array() - Y.array().rowwise() * n.aux2.row(0).array()).rowwise() /
                       n.aux.row(0).array())
                          .matrix());
      break;
    }
    case Op::kInverse: {
      // da = -y^T dy y^T
      n.aux.resize(Y.cols(), dY.cols());
      n.aux.noalias() = Y.transpose() * dY;
      accumulate(n.a, -(n.aux * Y.transpose()));
      break;
    }
    case Op::kSolve: {
      // g = a^-T dx; db = g; da = -g x^T
      n.aux2.resize(n.aux.cols(), dY.cols());
      n.aux2.noalias() = n.aux.transpose() * dY;
      accumulate(n.b, n.aux2);
      accumulate(n.a, -(n.aux2 * Y.transpose()));
      break;
    }
    case Op::kMatPow: {
      // da = sum_{i<k} (a^i)^T dy (a^(k-1-i))^T
      const int k = n.i0;
      n.aux.resize(Y.rows(), Y.cols());
      for (int i = 0; i < k; ++i) {
        n.aux.noalias() = n.pows[static_cast<size_t>(i)].transpose() * dY;
        accumulate(n.a, n.aux * n.pows[static_cast<size_t>(k - 1 - i)].transpose());
      }
      break;
    }
    case Op::kGraphAggregate: {
      const Matrix &V = *nodes_[n.a]->val, &A = *nodes_[n.b]->val;
      const int k = n.i0;
      // per graph: dV = dY A, dA = dY^T V
      n.aux.resize(V.rows(), V.cols());
      n.aux2.resize(A.rows(), A.cols());
      for (Eigen::Index c = 0; c < V.cols(); c += k) {
        n.aux.middleCols(c, k).noalias() = dY.middleCols(c, k) * A.middleCols(c, k);
        n.aux2.middleCols(c, k).noalias() = dY.middleCols(c, k).transpose() * V.middleCols(c, k);
      }
      accumulate(n.a, n.aux);
      accumulate(n.b, n.aux2);
      break;
    }
    case Op::kTrace: {
      const Matrix& A = *nodes_[n.a]->val;
      accumulate(n.a, Matrix::Identity(A.rows(), A.cols()) * dY(0, 0));
      break;
    }
    case Op::kQuantile: {
      const Matrix& A = *nodes_[n.a]->val;
      const T w = n.s0;
      n.aux.setZero(A.rows(), A.cols());
      for (Eigen::Index j = 0; j < A.cols(); ++j) {
        n.aux(n.index[2 * static_cast<size_t>(j)], j) += (T(1) - w) * dY(0, j);
        n.aux(n.index[2 * static_cast<size_t>(j) + 1], j) += w * dY(0, j);
      }
      accumulate(n.a, n.aux);
      break;
    }
    default:
      throw std::logic_error(std::string("backward: no rule for op '") + op_name(n.op) + "'");
  }
}

// ---------------------------------------------------------------------------------------------
// derived ops

template <typename T>
Var Tape<T>::mean(Var a) {
  return scale(sum(a), T(1) / static_cast<T>(value(a).size()));
}
template <typename T>
Var Tape<T>::colwise_mean(Var a) {
  return scale(colwise_sum(a), T(1) / static_cast<T>(value(a).rows()));
}
template <typename T>
Var Tape<T>::rowwise_mean(Var a) {
  return scale(rowwise_sum(a), T(1) / static_cast<T>(value(a).cols()));
}
template <typename T>
Var Tape<T>::mse(Var a, Var b) {
  return mean(square(sub(a, b)));
}
template <typename T>
Var Tape<T>::huber(Var d, T delta) {
  // huber_delta(d) = delta * smooth_l1(d; beta = delta)
  return scale(smooth_l1(d, delta), delta);
}
template <typename T>
Var Tape<T>::cosine_similarity(Var a, Var b) {
  return colwise_sum(mul(l2_normalize(a, T(1e-8)), l2_normalize(b, T(1e-8))));
}
template <typename T>
Var Tape<T>::gaussian_log_prob(Var x, Var mu, Var log_std) {
  // log N = -0.5 ((x - mu) / std)^2 - log_std - 0.5 log(2 pi), summed over rows
  const T half_log_2pi = T(0.5) * std::log(T(2) * T(M_PI));
  Var z = mul(sub(x, mu), exp(scale(log_std, T(-1))));
  Var per_dim = sub(scale(square(z), T(-0.5)), log_std);
  return add_scalar(colwise_sum(per_dim), -half_log_2pi * static_cast<T>(value(x).rows()));
}

template class Tape<float>;
template class Tape<double>;

}  // namespace rcfd
