// rcfd_core: the tape's backward pass: one reverse loop over the records, and per op the
// gradient of its inputs (Tape::backward_node, in the order of the forward ops).
#include <algorithm>
#include <cmath>

#include "rcfd_core/autodiff/tape.h"
#include "tape_accumulate.h"
#include "tape_internal.h"

namespace rcfd {

using namespace tape_detail;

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

// One case per op, in the order of the forward ops: a table-like switch, kept as one function so
// that each record dispatches once and every op's gradient sits beside the others' (its length
// is the number of ops, about six lines each).
template <typename T>
void Tape<T>::backward_node(Node& n) {
  const Matrix& dY = *n.grad;
  const Matrix& Y = *n.val;
  switch (n.op) {
    case Op::kMatMul: {
      const Matrix &A = *nodes_[n.a]->val, &B = *nodes_[n.b]->val;
      // da = dc b^T, db = a^T dc
      if (nodes_[n.a]->requires_grad) count_product_flops(A.rows(), A.cols(), B.cols());
      if (nodes_[n.b]->requires_grad) count_product_flops(B.rows(), B.cols(), A.rows());
      if (!accumulate_fast(n.a, false, dY, true, B)) accumulate(n.a, dY * B.transpose());
      if (!accumulate_fast(n.b, true, A, false, dY)) accumulate(n.b, A.transpose() * dY);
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
      if (nodes_[n.a]->requires_grad) count_product_flops(W.rows(), in, X.cols());  // dW, every member
      if (nodes_[n.b]->requires_grad) count_product_flops(W.rows(), in, X.cols());  // dx, every member
      if (X.rows() == in) {
        // dW = dy x^T, dx = W^T dy
        if (!accumulate_fast(n.a, false, dZ, true, X)) accumulate(n.a, dZ * X.transpose());
        if (!accumulate_fast(n.b, true, W, false, dZ)) accumulate(n.b, W.transpose() * dZ);
      } else {
        Node &nw = *nodes_[n.a], &nx = *nodes_[n.b];
        // the members' blocks tile the input gradient exactly: a fresh one is written, not added to
        // (and the weight's; read in the order of the writes below, each flag cleared before the
        // next is read, so that operands sharing one buffer add to each other)
        const bool w_fresh = nw.requires_grad && *nw.fresh;
        if (nw.requires_grad) *nw.fresh = false;
        const bool x_fresh = nx.requires_grad && *nx.fresh;
        if (nx.requires_grad) *nx.fresh = false;
        // members on several threads where Eigen has them (each writes its own rows)
        for_members(members, member_threads(members, out, in, X.cols()), [&](int k) {
          const auto dYk = dZ.middleRows(k * out, out);
          if (nw.requires_grad)
            product_into<T, false, true>(dYk, X.middleRows(k * in, in), nw.grad->middleRows(k * out, out), w_fresh);
          if (nx.requires_grad)
            product_into<T, true, false>(W.middleRows(k * out, out), dYk, nx.grad->middleRows(k * in, in), x_fresh);
        });
        if (nw.requires_grad && (nw.grad->rows() != W.rows() || nw.grad->cols() != W.cols()))
          shape_error("backward of linear (ensemble weight)", shape_str(W.rows(), W.cols()), nw.grad->rows(),
                      nw.grad->cols());
        if (nx.requires_grad && (nx.grad->rows() != X.rows() || nx.grad->cols() != X.cols()))
          shape_error("backward of linear (ensemble input)", shape_str(X.rows(), X.cols()), nx.grad->rows(),
                      nx.grad->cols());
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
      with_bcast<T>(n.bcast, B, A.rows(), A.cols(),
                    [&](const auto& Bx) { accumulate(n.a, (dY.array() * Bx).matrix()); });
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
    case Op::kScale:
      accumulate(n.a, dY * n.s0);
      break;
    case Op::kAddScalar:
      accumulate(n.a, dY);
      break;
    case Op::kRelu:
      accumulate(n.a, (Y.array() > T(0)).select(dY.array(), T(0)).matrix());
      break;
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
    case Op::kTanh:
      accumulate(n.a, (dY.array() * (T(1) - Y.array().square())).matrix());
      break;
    case Op::kGelu: {
      // d/dx x Phi(x) = Phi(x) + x phi(x), Phi kept by the forward pass in aux
      const auto X = nodes_[n.a]->val->array();
      accumulate(
          n.a,
          (dY.array() * (n.aux.array() + X * (T(-0.5) * X.square()).exp() * T(0.5 * M_2_SQRTPI * M_SQRT1_2))).matrix());
      break;
    }
    case Op::kSigmoid:
      accumulate(n.a, (dY.array() * Y.array() * (T(1) - Y.array())).matrix());
      break;
    case Op::kSoftplus: {
      // d softplus = sigmoid(x)
      const Matrix& X = *nodes_[n.a]->val;
      accumulate(n.a, (dY.array() / (T(1) + (-X.array()).exp())).matrix());
      break;
    }
    case Op::kExp:
      accumulate(n.a, (dY.array() * Y.array()).matrix());
      break;
    case Op::kLog:
      accumulate(n.a, (dY.array() / nodes_[n.a]->val->array()).matrix());
      break;
    case Op::kSquare:
      accumulate(n.a, (dY.array() * T(2) * nodes_[n.a]->val->array()).matrix());
      break;
    case Op::kSqrt:
      accumulate(n.a, (dY.array() * T(0.5) / Y.array()).matrix());
      break;
    case Op::kAbs:
      accumulate(n.a, (dY.array() * nodes_[n.a]->val->array().sign()).matrix());
      break;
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
    case Op::kStopGradient:
      break;  // never reached: requires_grad is false
    case Op::kSum: {
      const Matrix& A = *nodes_[n.a]->val;
      accumulate(n.a, Matrix::Constant(A.rows(), A.cols(), dY(0, 0)));
      break;
    }
    case Op::kColwiseSum:
      accumulate(n.a, dY.row(0).colwise().replicate(nodes_[n.a]->val->rows()));
      break;
    case Op::kRowwiseSum:
      accumulate(n.a, dY.col(0).rowwise().replicate(nodes_[n.a]->val->cols()));
      break;
    case Op::kSliceRows: {
      Node& na = *nodes_[n.a];
      if (na.requires_grad) {
        if (n.i0 + dY.rows() > na.grad->rows())
          shape_error("backward of slice_rows", "rows in range", dY.rows(), dY.cols());
        partial_grad(na).middleRows(n.i0, dY.rows()) += dY;
      }
      break;
    }
    case Op::kSliceCols: {
      Node& na = *nodes_[n.a];
      if (na.requires_grad) {
        if (n.i0 + dY.cols() > na.grad->cols())
          shape_error("backward of slice_cols", "columns in range", dY.rows(), dY.cols());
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
    case Op::kTranspose:
      accumulate(n.a, dY.transpose());
      break;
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
      accumulate(
          n.a,
          (((dY.array().rowwise() - n.aux.row(0).array()) - Y.array().rowwise() * mean_dyy.row(0).array()).rowwise() *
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
      accumulate(
          n.a, ((dY.array() - Y.array().rowwise() * n.aux2.row(0).array()).rowwise() / n.aux.row(0).array()).matrix());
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
    case Op::kGraphScores: {
      const Matrix &Q = *nodes_[n.a]->val, &K = *nodes_[n.b]->val;
      const int k = n.i0;
      // per graph: dQ = K dY^T, dK = Q dY
      n.aux.resize(Q.rows(), Q.cols());
      n.aux2.resize(K.rows(), K.cols());
      for (Eigen::Index c = 0; c < Q.cols(); c += k) {
        n.aux.middleCols(c, k).noalias() = K.middleCols(c, k) * dY.middleCols(c, k).transpose();
        n.aux2.middleCols(c, k).noalias() = Q.middleCols(c, k) * dY.middleCols(c, k);
      }
      accumulate(n.a, n.aux);
      accumulate(n.b, n.aux2);
      break;
    }
    case Op::kMembersMatMulTN: {
      // y_k = W_k^T g_k: dW_k = g_k dy_k^T, dg_k = W_k dy_k; the members' blocks tile both
      // gradients exactly, so a fresh one is written, not added to
      Node &nw = *nodes_[n.a], &ng = *nodes_[n.b];
      const Matrix &W = *nw.val, &G = *ng.val;
      const int members = n.i0;
      const Eigen::Index out = W.rows() / members, in = W.cols();
      if (nw.requires_grad) count_product_flops(W.rows(), in, G.cols());
      if (ng.requires_grad) count_product_flops(G.rows(), G.cols(), in);
      // the weight's flag is cleared before the input's is read: where both share one buffer
      // (the same value, or leaves of one parameter) the second write adds to the first
      const bool w_fresh = nw.requires_grad && *nw.fresh;
      if (nw.requires_grad) *nw.fresh = false;
      const bool g_fresh = ng.requires_grad && *ng.fresh;
      if (ng.requires_grad) *ng.fresh = false;
      for_members(members, member_threads(members, out, in, G.cols()), [&](int k) {
        const auto dYk = dY.middleRows(k * in, in);
        if (nw.requires_grad)
          product_into<T, false, true>(G.middleRows(k * out, out), dYk, nw.grad->middleRows(k * out, out), w_fresh);
        if (ng.requires_grad)
          product_into<T, false, false>(W.middleRows(k * out, out), dYk, ng.grad->middleRows(k * out, out), g_fresh);
      });
      break;
    }
    case Op::kCausalAttention: {
      const int q = n.inputs[0], k = n.inputs[1], v = n.inputs[2];
      const Matrix &Q = *nodes_[q]->val, &K = *nodes_[k]->val, &V = *nodes_[v]->val, &W = n.aux;
      const Eigen::Index heads = n.i0, len = n.i1, dh = Q.rows() / heads, seqs = Q.cols() / len;
      const int threads = member_threads(static_cast<int>(seqs), dh * heads, len, len * 8);
      // dQ, dK, dV, then one len x len scratch per thread
      if (n.pows.size() != static_cast<size_t>(3 + threads)) n.pows.resize(static_cast<size_t>(3 + threads));
      Matrix &dQ = n.pows[0], &dK = n.pows[1], &dV = n.pows[2];
      dQ.resize(Q.rows(), Q.cols());
      dK.resize(K.rows(), K.cols());
      dV.resize(V.rows(), V.cols());
      for (int t = 0; t < threads; ++t) n.pows[static_cast<size_t>(3 + t)].resize(len, len);
      // per sequence and head, y = V w with w = softmax(s K^T Q) (masked): dV = dy w^T,
      // dw = V^T dy, dz = w (dw - sum_i dw w) per query, dQ = s K dz, dK = s Q dz^T
      for_members(static_cast<int>(seqs), threads, [&](int b) {
        Matrix& dZ = n.pows[static_cast<size_t>(3 + (threads > 1 ? omp_get_thread_num() : 0))];
        for (Eigen::Index h = 0; h < heads; ++h) {
          const auto Wb = W.middleCols((b * heads + h) * len, len);
          const Eigen::Index r = h * dh, c = b * len;
          const auto dYb = dY.block(r, c, dh, len);
          dV.block(r, c, dh, len).noalias() = dYb * Wb.transpose();
          dZ.noalias() = V.block(r, c, dh, len).transpose() * dYb;
          for (Eigen::Index j = 0; j < len; ++j) {
            const T dot = dZ.col(j).dot(Wb.col(j));
            dZ.col(j).array() = Wb.col(j).array() * (dZ.col(j).array() - dot) * n.s0;
          }
          dQ.block(r, c, dh, len).noalias() = K.block(r, c, dh, len) * dZ;
          dK.block(r, c, dh, len).noalias() = Q.block(r, c, dh, len) * dZ.transpose();
        }
      });
      count_product_flops(4 * Q.rows(), Q.cols(), len);  // dV, dw, dQ and dK
      accumulate(q, dQ);
      accumulate(k, dK);
      accumulate(v, dV);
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

// the members defined here, for the two tapes (the rest of Tape is instantiated in tape.cpp)
template void Tape<float>::backward(Var);
template void Tape<double>::backward(Var);
template void Tape<float>::backward_node(Tape<float>::Node&);
template void Tape<double>::backward_node(Tape<double>::Node&);

}  // namespace rcfd
