// The acyclicity penalty on masked adjacencies, and linear NOTEARS recovering a known graph.
#include <gtest/gtest.h>
#include <rcfd_core/analysis/analysis.h>
#include <rcfd_core/rcfd/dag.h>

#include <algorithm>
#include <cmath>

using namespace rcfd;

TEST(Dag, PenaltyIsZeroExactlyForAcyclicGraphsWhateverTheDiagonal) {
  const MatF mask = off_diagonal(3), eye = MatF::Identity(3, 3);
  MatF a(3, 3);
  a << 0.9f, 0.7f, -0.3f, 0, 0.5f, 0.9f, 0, 0, 2.0f;  // upper triangular: a DAG, self-loops aside
  TapeF t;
  EXPECT_NEAR(t.scalar(dag_penalty(t, t.constant(a), mask, eye)), 0.0, 1e-6);
  // without the mask the diagonal alone keeps h above 0 (the GCAN's A0 = sigmoid(theta) is never 0)
  t.reset();
  EXPECT_GT(t.scalar(dag_penalty(t, t.constant(a), MatF::Ones(3, 3), eye)), 0.1);
  t.reset();
  a(2, 0) = 0.5f;  // closes the cycle 0 -> 2 -> 0
  const double cyc = t.scalar(dag_penalty(t, t.constant(a), mask, eye));
  EXPECT_GT(cyc, 0.01);
  // its gradient points at the edges of the cycle only (without 0 -> 1, edge 1 -> 2 closes none)
  a(0, 1) = 0;
  t.reset();
  ParamF p("a", 3, 3);
  p.value = a;
  t.backward(dag_penalty(t, t.param(p), mask, eye));
  EXPECT_GT(std::abs(p.grad(2, 0)), 1e-3);
  EXPECT_GT(std::abs(p.grad(0, 2)), 1e-3);
  EXPECT_EQ(p.grad(0, 0), 0.0f);          // masked
  EXPECT_NEAR(p.grad(1, 2), 0.0f, 1e-6);  // 1 -> 2 lies on no cycle
  EXPECT_THROW(dag_penalty(t, t.constant(MatF::Zero(2, 3)), mask, eye), std::invalid_argument);
}

TEST(Dag, NotearsRecoversTheEdgesOfALinearScm) {
  // x = W^T x + e on five variables, unit Gaussian noise: 0 -> 1, 0 -> 2, 1 -> 3, 2 -> 3, 3 -> 4,
  // 1 -> 4. NOTEARS is non-convex: on 13 draws of the data its edge AUC was at least 0.9 on 10
  // (the others 0.893, 0.845, 0.619), so the test asks for the median of five draws.
  const int d = 5, N = 1000;
  MatF w_true = MatF::Zero(d, d);
  w_true(0, 1) = 1.5f;
  w_true(0, 2) = -1.0f;
  w_true(1, 3) = 1.2f;
  w_true(2, 3) = 0.8f;
  w_true(3, 4) = -1.5f;
  w_true(1, 4) = 0.7f;
  std::vector<double> aucs;
  for (uint64_t seed = 1; seed <= 5; ++seed) {
    Rng rng(seed);
    MatF e(d, N);
    rng.fill_normal(e);
    const MatF x = (MatF::Identity(d, d) - w_true.transpose()).inverse() * e;
    const LinearDag dag = learn_linear_dag(x);
    EXPECT_LT(dag.h, 1e-5) << "the learned graph is acyclic (draw " << seed << ")";
    EXPECT_EQ(dag.w.diagonal().cwiseAbs().maxCoeff(), 0.0f);
    std::vector<double> score;
    std::vector<int> edge;
    for (int i = 0; i < d; ++i)
      for (int j = 0; j < d; ++j) {
        if (i == j) continue;
        score.push_back(std::abs(dag.w(i, j)));
        edge.push_back(w_true(i, j) != 0);  // a reversed edge counts as absent
      }
    aucs.push_back(roc_auc(score, edge));
    std::printf("draw %d: edge AUC %.3f, h %.2e after %d rounds\n", static_cast<int>(seed), aucs.back(), dag.h,
                dag.rounds);
    if (aucs.back() == 1.0) {
      // where the graph is found exactly, the weights come back too (less the L1 shrinkage)
      for (int i = 0; i < d; ++i)
        for (int j = 0; j < d; ++j)
          if (w_true(i, j) != 0) {
            EXPECT_NEAR(dag.w(i, j), w_true(i, j), 0.25) << i << " -> " << j;
          }
    }
  }
  std::vector<double> sorted = aucs;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_GE(sorted[2], 0.9) << "median edge AUC of five draws";
  EXPECT_GE(sorted[0], 0.8) << "worst edge AUC of five draws";
}

TEST(Dag, RocAucRanksPositivesAboveNegatives) {
  EXPECT_DOUBLE_EQ(roc_auc({0.9, 0.8, 0.1, 0.2}, {1, 1, 0, 0}), 1.0);
  EXPECT_DOUBLE_EQ(roc_auc({0.1, 0.8, 0.9, 0.2}, {1, 1, 0, 0}), 0.25);
  EXPECT_DOUBLE_EQ(roc_auc({0.5, 0.5}, {1, 0}), 0.5);
  EXPECT_THROW(roc_auc({0.5, 0.5}, {1, 1}), std::invalid_argument);
}
