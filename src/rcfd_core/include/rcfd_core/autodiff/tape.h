// rcfd_core: reverse-mode automatic differentiation over Eigen matrices.
//
// A Tape records operations eagerly (each op computes its value when called) in an order that is
// already topological, so backward() is one reverse loop over the records. Every gradient flows
// through one helper (Tape::accumulate), which also checks shapes.
//
// Buffer reuse: reset() rewinds the tape without freeing anything. When the next step records the
// same sequence of ops with the same shapes (the normal case in training), every value, gradient
// and scratch buffer is reused and a steady-state step performs no heap allocation
// (test/rcfd_core/autodiff/test_no_alloc.cpp proves it).
//
// Layout: one sample per column (see tensor.h). "colwise" reductions reduce each column to one
// value (result 1 x cols), "rowwise" reductions reduce each row (result rows x 1), as in Eigen.
//
// Broadcasting: binary ops (add, sub, mul, div, minimum, maximum) accept a second operand of the
// same shape, a column vector (rows x 1, repeated over columns), a row vector (1 x cols, repeated
// over rows) or a scalar (1 x 1).
#pragma once

#include <Eigen/LU>
#include <memory>
#include <string>
#include <vector>

#include "rcfd_core/autodiff/tensor.h"

namespace rcfd {

/// A trainable tensor: its value and the gradient backward() accumulates into it.
template <typename T>
struct Param {
  Mat<T> value;
  Mat<T> grad;
  std::string name;
  Param() = default;
  Param(std::string n, Eigen::Index rows, Eigen::Index cols)
      : value(Mat<T>::Zero(rows, cols)), grad(Mat<T>::Zero(rows, cols)), name(std::move(n)) {}
};

/// Every primitive. The name table in tape.cpp is checked against Op::kCount by static_assert.
enum class Op : uint8_t {
  kLeaf,  // input, constant or parameter
  kMatMul,
  kLinear,  // (ensemble) affine map, see Tape::linear
  kAdd,
  kSub,
  kMul,
  kDiv,
  kScale,
  kAddScalar,
  kRelu,
  kLeakyRelu,
  kElu,
  kTanh,
  kSigmoid,
  kSoftplus,
  kExp,
  kLog,
  kSquare,
  kSqrt,
  kAbs,
  kClamp,
  kMinimum,
  kMaximum,
  kSum,
  kColwiseSum,
  kRowwiseSum,
  kSliceRows,
  kSliceCols,
  kConcatRows,
  kConcatCols,
  kTranspose,
  kGatherCols,
  kSoftmax,
  kLogSoftmax,
  kLogSumExp,
  kLayerNorm,
  kL2Normalize,
  kSmoothL1,
  kInverse,
  kSolve,
  kMatPow,
  kTrace,
  kQuantile,
  kStopGradient,
  kGraphAggregate,
  kLinearRelu,   // relu(linear(...)) as one record, see Tape::linear_relu
  kGraphScores,  // pairwise scores inside each graph of a batch, see Tape::graph_scores
  kGelu,
  kCausalAttention,  // masked multi-head attention inside each sequence, see Tape::causal_attention
  kMembersMatMulTN,  // W_k^T g_k for every member of a stacked ensemble, see Tape::members_matmul_tn
  kCount
};
const char* op_name(Op op);

/// Handle to a recorded value; only meaningful for the tape (and step) that produced it.
struct Var {
  int id = -1;
};

template <typename T>
class Tape {
 public:
  using Matrix = Mat<T>;

  Tape() = default;
  Tape(const Tape&) = delete;
  Tape& operator=(const Tape&) = delete;

  /// Rewinds the tape for the next step; keeps every buffer.
  void reset() { size_ = 0; }
  int size() const { return size_; }

  // ---- leaves ----
  /// Copies x into a tape-owned buffer; no gradient.
  Var input(const Eigen::Ref<const Matrix>& x);
  /// Refers to x without copying (x must outlive the step); no gradient.
  Var constant(const Matrix& x);
  /// Refers to p.value; backward() accumulates into p.grad.
  Var param(Param<T>& p);
  /// Like input() but records gradient into the tape (for tests and input-gradient queries).
  Var variable(const Eigen::Ref<const Matrix>& x);

  // ---- linear algebra ----
  Var matmul(Var a, Var b);
  /// y = W x + b. With members = N > 1 this is N independent affine maps evaluated as one op:
  /// W is (N*out) x in, b is (N*out) x 1, and x is either shared (in x B) or stacked per member
  /// ((N*in) x B); y is (N*out) x B, member k in rows [k*out, (k+1)*out).
  Var linear(Var w, Var x, Var b, int members = 1);
  /// relu(linear(w, x, b, members)) as one record: the bias and the rectifier in one pass over
  /// the output, and one buffer fewer (the values are those of the two ops in sequence).
  Var linear_relu(Var w, Var x, Var b, int members = 1);
  /// W_k^T g_k for each of `members` stacked members: w is (members*out) x in, g is
  /// (members*out) x B, y is (members*in) x B with member k in rows [k*in, (k+1)*in); the input
  /// gradient of an ensemble's layer taken as a value (EDAC's per-critic action gradients), one
  /// record for every member, without copying or transposing their weights.
  Var members_matmul_tn(Var w, Var g, int members);
  Var transpose(Var a);
  Var inverse(Var a);
  /// x = a^-1 b
  Var solve(Var a, Var b);
  /// a^k for integer k >= 0
  Var matpow(Var a, int k);
  Var trace(Var a);
  /// Message passing over a batch of graphs of `nodes` nodes each, one graph per block of
  /// `nodes` consecutive columns: v is r x (B*nodes) (node features), a is nodes x (B*nodes)
  /// with a.block(b)(i, j) the weight of edge j -> i in graph b; y.block(b) = v.block(b) a.block(b)^T,
  /// i.e. y_i = sum_j a_ij v_j in every graph.
  Var graph_aggregate(Var v, Var a, int nodes);
  /// Pairwise scores inside each graph of a batch: q and k are r x (B*nodes) (a query and a key
  /// per node), y is nodes x (B*nodes) with y.block(b) = q.block(b)^T k.block(b), i.e.
  /// y_ij = q_i . k_j in every graph (the layout graph_aggregate takes as its adjacency).
  Var graph_scores(Var q, Var k, int nodes);
  /// Causal multi-head scaled dot-product attention inside each sequence of a batch: q, k and v
  /// are d x (B*len), one token per column, sequence b in columns [b*len, (b+1)*len); the rows
  /// split into `heads` heads of d/heads rows. Per sequence and head, query j attends to keys
  /// i <= j with weights softmax_i(k_i . q_j / sqrt(d/heads)), and y_j = sum_i w_ij v_i: the
  /// attention of a GPT block (Decision Transformer) before its output projection. The weights
  /// are kept (attention_weights) for inspection.
  Var causal_attention(Var q, Var k, Var v, int heads, int len);
  /// causal_attention's weights: len x (heads*B*len), block (b*heads + h) holding w_ij at (i, j)
  const Matrix& attention_weights(Var attention) const { return node(attention).aux; }

  // ---- elementwise (binary ops broadcast b, see top) ----
  Var add(Var a, Var b);
  Var sub(Var a, Var b);
  Var mul(Var a, Var b);
  Var div(Var a, Var b);
  Var minimum(Var a, Var b);
  Var maximum(Var a, Var b);
  Var scale(Var a, T s);
  Var add_scalar(Var a, T s);
  Var relu(Var a);
  Var leaky_relu(Var a, T slope = T(0.01));
  Var elu(Var a, T alpha = T(1));
  Var tanh(Var a);
  /// x Phi(x) with the exact normal CDF (PyTorch's nn.GELU default)
  Var gelu(Var a);
  Var sigmoid(Var a);
  Var softplus(Var a);
  Var exp(Var a);
  Var log(Var a);
  Var square(Var a);
  Var sqrt(Var a);
  Var abs(Var a);
  Var clamp(Var a, T lo, T hi);
  /// PyTorch's smooth_l1(d, beta): 0.5 d^2 / beta if |d| < beta, else |d| - 0.5 beta.
  Var smooth_l1(Var d, T beta);
  Var stop_gradient(Var a);

  // ---- reductions ----
  Var sum(Var a);          // 1 x 1
  Var colwise_sum(Var a);  // 1 x cols
  Var rowwise_sum(Var a);  // rows x 1

  // ---- shape ----
  Var slice_rows(Var a, int start, int count);
  Var slice_cols(Var a, int start, int count);
  Var concat_rows(const std::vector<Var>& parts);
  Var concat_cols(const std::vector<Var>& parts);
  /// y.col(j) = a.col(index[j]) (minibatch gather: samples are columns)
  Var gather_cols(Var a, const std::vector<int>& index);

  // ---- per-column (per-sample) normalisations ----
  Var softmax(Var a);                      // over rows, each column separately
  Var log_softmax(Var a);                  // over rows, each column separately
  Var logsumexp(Var a);                    // 1 x cols
  Var layer_norm(Var a, T eps = T(1e-5));  // (x - mean) / sqrt(var + eps) per column, no affine
  Var l2_normalize(Var a, T eps = T(1e-12));
  /// q-quantile over the rows of each column (the ensemble axis), linear interpolation as in
  /// torch.quantile: 1 x cols.
  Var quantile(Var a, T q);

  // ---- derived ops (built from primitives; no backward of their own) ----
  Var mean(Var a);
  Var colwise_mean(Var a);
  Var rowwise_mean(Var a);
  Var mse(Var a, Var b);
  Var huber(Var d, T delta);            // standard Huber with threshold delta
  Var cosine_similarity(Var a, Var b);  // per column: 1 x cols
  /// log N(x; mean, exp(log_std)^2) summed over rows: 1 x cols (log_std may broadcast)
  Var gaussian_log_prob(Var x, Var mean, Var log_std);

  // ---- access ----
  const Matrix& value(Var v) const { return *node(v).val; }
  /// Gradient after backward(); zero-sized for values that need no gradient.
  const Matrix& grad(Var v) const { return *node(v).grad; }
  bool requires_grad(Var v) const { return node(v).requires_grad; }
  Op op_of(Var v) const { return node(v).op; }
  T scalar(Var v) const;

  /// Reverse pass from a 1 x 1 value: overwrites every gradient this tape reaches (parameter
  /// gradients included: they hold this loss's gradient afterwards, zero where it does not
  /// depend on them), seeds d loss = 1 and runs the records in reverse once. Records that
  /// receive no gradient are skipped (their gradient is zero).
  void backward(Var loss);

 private:
  struct Node {
    Op op = Op::kLeaf;
    int a = -1, b = -1;
    int i0 = 0, i1 = 0;
    T s0 = 0, s1 = 0;
    int bcast = 0;  // broadcast mode of b for binary ops
    bool requires_grad = false;
    // during backward(): the gradient buffer holds no value yet and stands for zero, so the first
    // contribution is written instead of added (saves zeroing every gradient). `fresh` points to
    // the flag of the buffer: this node's own, or for a parameter used by several leaves, the
    // first such leaf's (they share the buffer).
    bool grad_fresh = false;
    bool* fresh = &grad_fresh;
    Matrix own_val, own_grad, aux, aux2;
    Matrix* val = &own_val;
    Matrix* grad = &own_grad;
    std::vector<int> inputs;  // concat parts
    std::vector<int> index;   // gather / quantile indices
    std::vector<Matrix> pows;
    std::unique_ptr<Eigen::PartialPivLU<Matrix>> lu;
  };

  Node& node(Var v) { return *nodes_.at(static_cast<size_t>(v.id)); }
  const Node& node(Var v) const { return *nodes_.at(static_cast<size_t>(v.id)); }
  Node& push(Op op, int a = -1, int b = -1);
  Var finish(Node& n);
  Var unary(Op op, Var a, T s0 = 0, T s1 = 0);
  Var affine(Op op, Var w, Var x, Var b, int members);
  Var binary(Op op, Var a, Var b);
  int broadcast_mode(const char* where, const Matrix& a, const Matrix& b) const;
  void backward_node(Node& n);
  template <typename E>
  void accumulate(int id, const E& e);
  // the gradient of n for a write to part of it (zeroed first where it is still fresh)
  Matrix& partial_grad(Node& n);
  // grad(id) (+)= op(a) op(b) on rcfd's bf16 or float32 kernels where gemm.h's conditions hold;
  // false: not done (Eigen computes it)
  template <typename MA, typename MB>
  bool accumulate_fast(int id, bool ta, const MA& a, bool tb, const MB& b);
  template <typename E>
  void accumulate_reduced(int id, int bcast, const E& e);

  std::vector<std::unique_ptr<Node>> nodes_;
  std::vector<int> grad_leaves_;  // backward(): the leaves it reached that need a gradient
  int size_ = 0;
};

extern template class Tape<float>;
extern template class Tape<double>;

}  // namespace rcfd
