// rcfd_core: the acyclicity penalty of RCFD's learned graphs (the CausalVAE's SCM adjacency and
// the GCAN's prior edges), and a linear structure learner built on it that tests it.
//
// h(A) = tr((I + A.A / m)^m) - m (CausalVAE, Yang et al., CVPR 2021; DAG-GNN, Yu et al., ICML
// 2019), taken over the edges a graph may have: `mask` zeroes the rest, at least the diagonal
// (a self-loop is not an edge of a causal graph, and a positive diagonal alone would keep h above
// 0 for every graph). h is 0 exactly when the masked graph is acyclic.
#pragma once

#include "rcfd_core/nn/layers.h"

namespace rcfd {

/// 1 - I: every edge but self-loops
MatF off_diagonal(int m);

/// h(A . mask) for a square A; eye is the identity of A's size (the caller keeps it)
Var dag_penalty(TapeF& t, Var a, const MatF& mask, const MatF& eye);

struct LinearDagConfig {
  double lambda_l1 = 0.02;  // weight of ||W||_1
  double lr = 0.01;         // Adam, inner problems
  int inner_steps = 2000;   // Adam steps per inner problem
  int max_rounds = 12;      // dual (alpha) updates
  double h_tol = 1e-7;      // stop once h(W) is below this
  double rho_max = 1e12;
  uint64_t seed = 0;
};

struct LinearDag {
  MatF w;          // d x d, W(i, j): the weight of the edge i -> j; zero diagonal
  double h = 0;    // h(W) at the end
  int rounds = 0;  // dual updates done
};

/// NOTEARS (Zheng, Aragam, Ravikumar and Xing, "DAGs with NO TEARS", NeurIPS 2018) for the linear
/// SEM x = W^T x + e on the columns of x (d x N, each row centred here): minimises
/// 0.5/N ||x - W^T x||^2 + lambda_l1 ||W||_1 subject to h(W) = 0 by the augmented Lagrangian
/// (alpha h + rho/2 h^2, rho raised tenfold while h falls by less than a quarter), each inner
/// problem by Adam from the previous solution. Returns W unthresholded: |W(i, j)| ranks the edges.
LinearDag learn_linear_dag(const MatF& x, const LinearDagConfig& cfg = {});

}  // namespace rcfd
