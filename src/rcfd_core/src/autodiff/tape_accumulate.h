// rcfd_core (private): how gradients reach a record's inputs (the first contribution written,
// later ones added; bf16 products where they fit; broadcast inputs reduced), shared by the
// forward ops and the backward pass.
#pragma once

#include "rcfd_core/autodiff/tape.h"
#include "tape_internal.h"

namespace rcfd {

// the one place gradients are added: whole-matrix form
template <typename T>
template <typename E>
void Tape<T>::accumulate(int id, const E& e) {
  Node& n = *nodes_[static_cast<size_t>(id)];
  if (!n.requires_grad) return;
  Matrix& g = *n.grad;
  if (g.rows() != e.rows() || g.cols() != e.cols())
    shape_error(std::string("backward of ") + op_name(n.op) + " (gradient)", shape_str(g.rows(), g.cols()), e.rows(),
                e.cols());
  const bool fresh = *n.fresh;
  *n.fresh = false;
  if constexpr (tape_detail::coefficient_wise<E>::value) {
    // large coefficient-wise gradients in column ranges on Eigen's threads
    tape_detail::for_column_chunks(g.rows(), g.cols(), [&](Eigen::Index c0, Eigen::Index nc) {
      if (fresh)
        g.middleCols(c0, nc).noalias() = e.middleCols(c0, nc);
      else
        g.middleCols(c0, nc).noalias() += e.middleCols(c0, nc);
    });
  } else if (fresh) {
    g.noalias() = e;
  } else {
    g.noalias() += e;
  }
}

template <typename T>
template <typename MA, typename MB>
bool Tape<T>::accumulate_fast(int id, bool ta, const MA& a, bool tb, const MB& b) {
  Node& n = *nodes_[static_cast<size_t>(id)];
  if (!n.requires_grad) return true;
  const tape_detail::FastKind kind = tape_detail::fast_kind<T>(ta, a, tb, b, *n.grad);
  if (kind == tape_detail::FastKind::kEigen) return false;
  if constexpr (std::is_same_v<T, float>) tape_detail::fast_run(kind, ta, a, tb, b, *n.grad, !*n.fresh);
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
    case tape_detail::kSame:
      accumulate(id, e.matrix());
      break;
    case tape_detail::kColVec:
      accumulate(id, e.rowwise().sum().matrix());
      break;
    case tape_detail::kRowVec:
      accumulate(id, e.colwise().sum().matrix());
      break;
    case tape_detail::kScalar:
      accumulate(id, Matrix::Constant(1, 1, e.sum()));
      break;
    default:
      throw std::logic_error("bad broadcast mode");
  }
}

}  // namespace rcfd
