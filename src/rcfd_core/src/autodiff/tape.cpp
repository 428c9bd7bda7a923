// rcfd_core: the tape. Each op's forward (Tape::<op>, here and in tape_shape_ops.cpp) and backward
// (Tape::backward_node in tape_backward.cpp, same order) are written close to the math; derived
// ops at the end use only primitives.
#include "rcfd_core/autodiff/tape.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <type_traits>
#include <unsupported/Eigen/SpecialFunctions>

#include "tape_accumulate.h"
#include "tape_internal.h"

namespace rcfd {

using namespace tape_detail;

namespace {

constexpr std::array<const char*, static_cast<size_t>(Op::kCount)> kOpNames = {"leaf",
                                                                               "matmul",
                                                                               "linear",
                                                                               "add",
                                                                               "sub",
                                                                               "mul",
                                                                               "div",
                                                                               "scale",
                                                                               "add_scalar",
                                                                               "relu",
                                                                               "leaky_relu",
                                                                               "elu",
                                                                               "tanh",
                                                                               "sigmoid",
                                                                               "softplus",
                                                                               "exp",
                                                                               "log",
                                                                               "square",
                                                                               "sqrt",
                                                                               "abs",
                                                                               "clamp",
                                                                               "minimum",
                                                                               "maximum",
                                                                               "sum",
                                                                               "colwise_sum",
                                                                               "rowwise_sum",
                                                                               "slice_rows",
                                                                               "slice_cols",
                                                                               "concat_rows",
                                                                               "concat_cols",
                                                                               "transpose",
                                                                               "gather_cols",
                                                                               "softmax",
                                                                               "log_softmax",
                                                                               "logsumexp",
                                                                               "layer_norm",
                                                                               "l2_normalize",
                                                                               "smooth_l1",
                                                                               "inverse",
                                                                               "solve",
                                                                               "matpow",
                                                                               "trace",
                                                                               "quantile",
                                                                               "stop_gradient",
                                                                               "graph_aggregate",
                                                                               "linear_relu",
                                                                               "graph_scores",
                                                                               "gelu",
                                                                               "causal_attention",
                                                                               "members_matmul_tn"};
static_assert(kOpNames.size() == static_cast<size_t>(Op::kCount), "op name table out of sync");
static_assert(kOpNames.back() != nullptr, "op name table has a hole");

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
  shape_error(where, shape_str(a.rows(), a.cols()) + " (or a row/column vector or scalar of it)", b.rows(), b.cols());
}

template <typename T>
T Tape<T>::scalar(Var v) const {
  const Matrix& m = value(v);
  if (m.rows() != 1 || m.cols() != 1) shape_error("Tape::scalar", "1x1", m.rows(), m.cols());
  return m(0, 0);
}

// the gradient buffer of a record that is added to piece by piece (zeroed on first use)
template <typename T>
typename Tape<T>::Matrix& Tape<T>::partial_grad(Node& n) {
  if (*n.fresh) {
    n.grad->setZero();
    *n.fresh = false;
  }
  return *n.grad;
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
  count_product_flops(A.rows(), B.cols(), A.cols());
  if (!fast_product<T>(false, A, false, B, n.own_val, false)) n.own_val.noalias() = A * B;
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
    throw std::invalid_argument("linear: weight rows (" + std::to_string(W.rows()) + ") not divisible by members (" +
                                std::to_string(members) + ")");
  const Eigen::Index out = W.rows() / members, in = W.cols();
  const bool shared = X.rows() == in;
  if (!shared && X.rows() != members * in)
    shape_error("linear input", std::to_string(in) + " or " + std::to_string(members * in) + " rows", X.rows(),
                X.cols());
  if (Bv.rows() != W.rows() || Bv.cols() != 1) shape_error("linear bias", shape_str(W.rows(), 1), Bv.rows(), Bv.cols());
  Node& n = push(op, w.id, x.id);
  n.i0 = members;
  n.i1 = b.id;
  n.requires_grad = n.requires_grad || node(b).requires_grad;
  Matrix& Y = n.own_val;
  Y.resize(W.rows(), X.cols());
  // y_k = W_k x_k + b_k (the tile unit adds the bias and rectifies as it writes; Eigen: a pass)
  const bool relu = op == Op::kLinearRelu;
  count_product_flops(W.rows(), X.cols(), in);  // every member: out x B x in
  bool done = true;
  if (shared) {
    if (!fast_product<T>(false, W, false, X, Y, false, Bv.data(), relu)) {
      Y.noalias() = W * X;
      done = false;
    }
  } else {
    // every member has the same sizes: all or none go to the bf16 kernel; members on several
    // threads where Eigen has them (each writes its own rows of Y)
    done =
        fast_kind<T>(false, W.middleRows(0, out), false, X.middleRows(0, in), Y.middleRows(0, out)) != FastKind::kEigen;
    for_members(members, member_threads(members, out, X.cols(), in), [&](int k) {
      const auto Wk = W.middleRows(k * out, out);
      const auto Xk = X.middleRows(k * in, in);
      if (!fast_product<T>(false, Wk, false, Xk, Y.middleRows(k * out, out), false, Bv.data() + k * out, relu))
        Y.middleRows(k * out, out).noalias() = Wk * Xk;
    });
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
Var Tape<T>::members_matmul_tn(Var w, Var g, int members) {
  const Matrix &W = value(w), &G = value(g);
  if (members < 1 || W.rows() % members != 0)
    throw std::invalid_argument("members_matmul_tn: weight rows (" + std::to_string(W.rows()) +
                                ") not divisible by members (" + std::to_string(members) + ")");
  if (G.rows() != W.rows())
    shape_error("members_matmul_tn right operand", std::to_string(W.rows()) + " rows", G.rows(), G.cols());
  const Eigen::Index out = W.rows() / members, in = W.cols();
  Node& n = push(Op::kMembersMatMulTN, w.id, g.id);
  n.i0 = members;
  Matrix& Y = n.own_val;
  Y.resize(members * in, G.cols());
  count_product_flops(members * in, G.cols(), out);
  for_members(members, member_threads(members, in, G.cols(), out), [&](int k) {
    const auto Wk = W.middleRows(k * out, out);
    const auto Gk = G.middleRows(k * out, out);
    auto Yk = Y.middleRows(k * in, in);
    if (!fast_product<T>(true, Wk, false, Gk, Yk, false)) Yk.noalias() = Wk.transpose() * Gk;
  });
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
  if (B.rows() != A.rows())
    shape_error("solve right-hand side", std::to_string(A.rows()) + " rows", B.rows(), B.cols());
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
Var Tape<T>::graph_scores(Var q, Var k, int nodes) {
  const Matrix &Q = value(q), &K = value(k);
  if (nodes < 1 || Q.cols() % nodes != 0)
    shape_error("graph_scores queries", "a multiple of " + std::to_string(nodes) + " columns", Q.rows(), Q.cols());
  if (K.rows() != Q.rows() || K.cols() != Q.cols())
    shape_error("graph_scores keys", shape_str(Q.rows(), Q.cols()), K.rows(), K.cols());
  Node& n = push(Op::kGraphScores, q.id, k.id);
  n.i0 = nodes;
  n.own_val.resize(nodes, Q.cols());
  for (Eigen::Index c = 0; c < Q.cols(); c += nodes)
    n.own_val.middleCols(c, nodes).noalias() = Q.middleCols(c, nodes).transpose() * K.middleCols(c, nodes);
  return finish(n);
}

template <typename T>
Var Tape<T>::causal_attention(Var q, Var k, Var v, int heads, int len) {
  const Matrix &Q = value(q), &K = value(k), &V = value(v);
  if (len < 1 || Q.cols() % len != 0)
    shape_error("causal_attention queries", "a multiple of " + std::to_string(len) + " columns", Q.rows(), Q.cols());
  if (heads < 1 || Q.rows() % heads != 0)
    shape_error("causal_attention queries", "rows a multiple of " + std::to_string(heads) + " heads", Q.rows(),
                Q.cols());
  if (K.rows() != Q.rows() || K.cols() != Q.cols())
    shape_error("causal_attention keys", shape_str(Q.rows(), Q.cols()), K.rows(), K.cols());
  if (V.rows() != Q.rows() || V.cols() != Q.cols())
    shape_error("causal_attention values", shape_str(Q.rows(), Q.cols()), V.rows(), V.cols());
  Node& n = push(Op::kCausalAttention, q.id, k.id);
  n.inputs.assign({q.id, k.id, v.id});
  n.requires_grad = n.requires_grad || node(v).requires_grad;
  n.i0 = heads;
  n.i1 = len;
  const Eigen::Index dh = Q.rows() / heads, seqs = Q.cols() / len;
  n.s0 = T(1) / std::sqrt(static_cast<T>(dh));
  Matrix& W = n.aux;  // the weights, one len x len block per (sequence, head)
  W.resize(len, heads * Q.cols());
  n.own_val.resize(Q.rows(), Q.cols());
  // the sequences on Eigen's threads (each writes its own columns); their small products then
  // run single-threaded instead of forking for each
  const int threads = member_threads(static_cast<int>(seqs), dh * heads, len, len * 8);
  for_members(static_cast<int>(seqs), threads, [&](int b) {
    for (Eigen::Index h = 0; h < heads; ++h) {
      auto S = W.middleCols((b * heads + h) * len, len);
      const Eigen::Index c = b * len;
      S.noalias() = K.block(h * dh, c, dh, len).transpose() * Q.block(h * dh, c, dh, len);
      for (Eigen::Index j = 0; j < len; ++j) {
        // keys 0..j: softmax of the scaled scores; later keys: weight 0
        auto col = S.col(j).head(j + 1).array();
        col *= n.s0;
        col = (col - col.maxCoeff()).exp();
        col /= col.sum();
        S.col(j).tail(len - j - 1).setZero();
      }
      n.own_val.block(h * dh, c, dh, len).noalias() = V.block(h * dh, c, dh, len) * S;
    }
  });
  count_product_flops(len, Q.cols(), Q.rows());  // the scores, every sequence and head
  count_product_flops(Q.rows(), Q.cols(), len);  // the weighted values
  return finish(n);
}

template <typename T>
Var Tape<T>::binary(Op op, Var a, Var b) {
  const Matrix &A = value(a), &B = value(b);
  const int mode = broadcast_mode(op_name(op), A, B);
  Node& n = push(op, a.id, b.id);
  n.bcast = mode;
  n.own_val.resize(A.rows(), A.cols());
  // large inputs in column ranges on Eigen's threads
  for_column_chunks(A.rows(), A.cols(), [&](Eigen::Index c0, Eigen::Index nc) {
    const auto Ax = A.middleCols(c0, nc).array();
    auto Y = n.own_val.middleCols(c0, nc).array();
    with_bcast_cols<T>(mode, B, A.rows(), c0, nc, [&](const auto& Bx) {
      switch (op) {
        case Op::kAdd:
          Y = Ax + Bx;
          break;
        case Op::kSub:
          Y = Ax - Bx;
          break;
        case Op::kMul:
          Y = Ax * Bx;
          break;
        case Op::kDiv:
          Y = Ax / Bx;
          break;
        case Op::kMinimum:
          Y = Ax.min(Bx);
          break;
        case Op::kMaximum:
          Y = Ax.max(Bx);
          break;
        default:
          throw std::logic_error(std::string("not a binary op: ") + op_name(op));
      }
    });
  });
  return finish(n);
}

template <typename T>
Var Tape<T>::add(Var a, Var b) {
  return binary(Op::kAdd, a, b);
}
template <typename T>
Var Tape<T>::sub(Var a, Var b) {
  return binary(Op::kSub, a, b);
}
template <typename T>
Var Tape<T>::mul(Var a, Var b) {
  return binary(Op::kMul, a, b);
}
template <typename T>
Var Tape<T>::div(Var a, Var b) {
  return binary(Op::kDiv, a, b);
}
template <typename T>
Var Tape<T>::minimum(Var a, Var b) {
  return binary(Op::kMinimum, a, b);
}
template <typename T>
Var Tape<T>::maximum(Var a, Var b) {
  return binary(Op::kMaximum, a, b);
}

template <typename T>
Var Tape<T>::unary(Op op, Var a, T s0, T s1) {
  const Matrix& A = value(a);
  Node& n = push(op, a.id);
  n.s0 = s0;
  n.s1 = s1;
  n.own_val.resize(A.rows(), A.cols());
  if (op == Op::kGelu) n.aux.resize(A.rows(), A.cols());
  // large inputs in column ranges on Eigen's threads
  for_column_chunks(A.rows(), A.cols(), [&](Eigen::Index c0, Eigen::Index nc) {
    const auto X = A.middleCols(c0, nc).array();
    auto Y = n.own_val.middleCols(c0, nc).array();
    switch (op) {
      case Op::kScale:
        Y = X * s0;
        break;
      case Op::kAddScalar:
        Y = X + s0;
        break;
      case Op::kRelu:
        Y = X.max(T(0));
        break;
      case Op::kLeakyRelu:
        Y = (X > T(0)).select(X, X * s0);
        break;
      case Op::kElu:
        Y = (X > T(0)).select(X, s0 * (X.exp() - T(1)));
        break;
      case Op::kTanh:
        Y = X.tanh();
        break;
      case Op::kGelu: {
        // Phi(x) kept for the backward pass; Eigen's erf is vectorised for float
        auto Phi = n.aux.middleCols(c0, nc).array();
        Phi = T(0.5) * (T(1) + (X * T(M_SQRT1_2)).erf());
        Y = X * Phi;
        break;
      }
      case Op::kSigmoid:
        Y = T(1) / (T(1) + (-X).exp());
        break;
      // softplus = max(x, 0) + log1p(exp(-|x|)), stable for large |x|
      case Op::kSoftplus:
        Y = X.max(T(0)) + (-X.abs()).exp().log1p();
        break;
      case Op::kExp:
        Y = X.exp();
        break;
      case Op::kLog:
        Y = X.log();
        break;
      case Op::kSquare:
        Y = X.square();
        break;
      case Op::kSqrt:
        Y = X.sqrt();
        break;
      case Op::kAbs:
        Y = X.abs();
        break;
      case Op::kClamp:
        Y = X.max(s0).min(s1);
        break;
      case Op::kSmoothL1:
        Y = (X.abs() < s0).select(T(0.5) * X.square() / s0, X.abs() - T(0.5) * s0);
        break;
      default:
        throw std::logic_error(std::string("not a unary op: ") + op_name(op));
    }
  });
  return finish(n);
}

template <typename T>
Var Tape<T>::scale(Var a, T s) {
  return unary(Op::kScale, a, s);
}
template <typename T>
Var Tape<T>::add_scalar(Var a, T s) {
  return unary(Op::kAddScalar, a, s);
}
template <typename T>
Var Tape<T>::relu(Var a) {
  return unary(Op::kRelu, a);
}
template <typename T>
Var Tape<T>::leaky_relu(Var a, T slope) {
  return unary(Op::kLeakyRelu, a, slope);
}
template <typename T>
Var Tape<T>::elu(Var a, T alpha) {
  return unary(Op::kElu, a, alpha);
}
template <typename T>
Var Tape<T>::tanh(Var a) {
  return unary(Op::kTanh, a);
}
template <typename T>
Var Tape<T>::gelu(Var a) {
  return unary(Op::kGelu, a);
}
template <typename T>
Var Tape<T>::sigmoid(Var a) {
  return unary(Op::kSigmoid, a);
}
template <typename T>
Var Tape<T>::softplus(Var a) {
  return unary(Op::kSoftplus, a);
}
template <typename T>
Var Tape<T>::exp(Var a) {
  return unary(Op::kExp, a);
}
template <typename T>
Var Tape<T>::log(Var a) {
  return unary(Op::kLog, a);
}
template <typename T>
Var Tape<T>::square(Var a) {
  return unary(Op::kSquare, a);
}
template <typename T>
Var Tape<T>::sqrt(Var a) {
  return unary(Op::kSqrt, a);
}
template <typename T>
Var Tape<T>::abs(Var a) {
  return unary(Op::kAbs, a);
}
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
