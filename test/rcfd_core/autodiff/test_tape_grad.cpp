// Finite-difference gradient check of every differentiable op (central differences, double).
#include <gtest/gtest.h>
#include <rcfd_core/autodiff/tape.h>
#include <rcfd_core/nn/transformer.h>

#include <functional>
#include <set>

using namespace rcfd;
using TapeD = Tape<double>;
using Builder = std::function<Var(TapeD&, const std::vector<Var>&)>;

namespace {
std::set<Op>& ops_seen() {
  static std::set<Op> s;
  return s;
}

MatD rnd(int r, int c, uint64_t seed, double lo = -1, double hi = 1) {
  Rng g(seed);
  MatD m(r, c);
  g.fill_uniform(m, lo, hi);
  return m;
}

// loss = sum(f(x) .* R) with a fixed random R, so every output element matters
double eval(const std::vector<MatD>& xs, const Builder& f, MatD* R, TapeD& t, std::vector<Var>* vars = nullptr) {
  t.reset();
  std::vector<Var> v;
  for (const auto& x : xs) v.push_back(t.variable(x));
  Var y = f(t, v);
  if (R->size() == 0) *R = rnd(static_cast<int>(t.value(y).rows()), static_cast<int>(t.value(y).cols()), 99, 0.5, 1.5);
  Var loss = t.sum(t.mul(y, t.constant(*R)));
  for (int i = 0; i < t.size(); ++i) ops_seen().insert(t.op_of(Var{i}));
  if (vars) *vars = v;
  if (vars) t.backward(loss);
  return t.scalar(loss);
}

void check_grad(const std::string& name, const std::vector<MatD>& xs, const Builder& f, double eps = 1e-6,
                double tol = 1e-6) {
  SCOPED_TRACE(name);
  TapeD t;
  MatD R;
  std::vector<Var> vars;
  // a first pass on other inputs leaves stale gradients in the reused buffers: the checked pass
  // must not depend on them (gradients of intermediate records are not zeroed before backward)
  std::vector<MatD> other = xs;
  for (auto& x : other) x = x * 0.7 + MatD::Constant(x.rows(), x.cols(), 0.05);
  eval(other, f, &R, t, &vars);
  eval(xs, f, &R, t, &vars);
  std::vector<MatD> analytic;
  for (Var v : vars) analytic.push_back(t.grad(v));
  TapeD t2;
  for (size_t k = 0; k < xs.size(); ++k) {
    ASSERT_EQ(analytic[k].rows(), xs[k].rows());
    ASSERT_EQ(analytic[k].cols(), xs[k].cols());
    for (Eigen::Index i = 0; i < xs[k].size(); ++i) {
      std::vector<MatD> xp = xs, xm = xs;
      xp[k].data()[i] += eps;
      xm[k].data()[i] -= eps;
      const double numeric = (eval(xp, f, &R, t2) - eval(xm, f, &R, t2)) / (2 * eps);
      const double a = analytic[k].data()[i];
      EXPECT_NEAR(a, numeric, tol * std::max({1.0, std::abs(a), std::abs(numeric)}))
          << name << ": input " << k << " element " << i;
    }
  }
}

// a matrix whose entries stay at least `gap` away from `kink` (for relu/abs/clamp/... checks)
MatD away_from(MatD m, double kink, double gap) {
  for (Eigen::Index i = 0; i < m.size(); ++i) {
    double& v = m.data()[i];
    if (std::abs(v - kink) < gap) v = kink + (v >= kink ? gap : -gap);
  }
  return m;
}

const std::vector<std::pair<int, int>> kBcastShapes = {{3, 4}, {3, 1}, {1, 4}, {1, 1}};

// every gradient-check test registers its body, so that the coverage test below can run them all
// itself: it does not depend on the order (or the filter) the tests run in
std::vector<void (*)()>& grad_checks() {
  static std::vector<void (*)()> v;
  return v;
}
#define GRAD_TEST(name)                                                           \
  void name##_checks();                                                           \
  const bool name##_registered = (grad_checks().push_back(&name##_checks), true); \
  TEST(TapeGrad, name) { name##_checks(); }                                       \
  void name##_checks()
}  // namespace

GRAD_TEST(MatMulTransposeTrace) {
  check_grad("matmul", {rnd(3, 4, 1), rnd(4, 2, 2)}, [](TapeD& t, auto& v) { return t.matmul(v[0], v[1]); });
  check_grad("transpose", {rnd(3, 4, 3)}, [](TapeD& t, auto& v) { return t.transpose(v[0]); });
  // three members of 2 x 4 weights against 2 x 5 inputs each
  check_grad("members_matmul_tn", {rnd(6, 4, 10), rnd(6, 5, 11)},
             [](TapeD& t, auto& v) { return t.members_matmul_tn(v[0], v[1], 3); });
  // operands that also reach the loss by a later record (their gradients are added to), and one
  // value as both operands (each member's W_k^T W_k)
  check_grad("members_matmul_tn, operands used again", {rnd(6, 4, 18), rnd(6, 5, 19)}, [](TapeD& t, auto& v) {
    Var y = t.members_matmul_tn(v[0], v[1], 3);
    return t.add(t.sum(t.square(y)), t.add(t.sum(t.square(v[0])), t.sum(t.square(v[1]))));
  });
  check_grad("members_matmul_tn of itself", {rnd(6, 4, 20)},
             [](TapeD& t, auto& v) { return t.members_matmul_tn(v[0], v[0], 3); });
  check_grad("trace", {rnd(4, 4, 4)}, [](TapeD& t, auto& v) { return t.trace(v[0]); });
  // three graphs of four nodes, two feature rows
  check_grad("graph_aggregate", {rnd(2, 12, 5), rnd(4, 12, 6)},
             [](TapeD& t, auto& v) { return t.graph_aggregate(v[0], v[1], 4); });
  check_grad("graph_scores", {rnd(3, 12, 7), rnd(3, 12, 8)},
             [](TapeD& t, auto& v) { return t.graph_scores(v[0], v[1], 4); });
  // three sequences of five tokens, four rows in two heads (and one head); scores spread wide
  // enough that the softmax is far from uniform
  check_grad("causal_attention", {rnd(4, 15, 9, -2, 2), rnd(4, 15, 10, -2, 2), rnd(4, 15, 11)},
             [](TapeD& t, auto& v) { return t.causal_attention(v[0], v[1], v[2], 2, 5); });
  check_grad("causal_attention one head, shared input", {rnd(3, 8, 12, -2, 2)},
             [](TapeD& t, auto& v) { return t.causal_attention(v[0], t.tanh(v[0]), t.scale(v[0], 0.5), 1, 4); });
}

GRAD_TEST(Linear) {
  check_grad("linear", {rnd(5, 3, 1), rnd(3, 4, 2), rnd(5, 1, 3)},
             [](TapeD& t, auto& v) { return t.linear(v[0], v[1], v[2]); });
  // ensemble of 2 members, shared input
  check_grad("linear ensemble shared", {rnd(6, 3, 4), rnd(3, 4, 5), rnd(6, 1, 6)},
             [](TapeD& t, auto& v) { return t.linear(v[0], v[1], v[2], 2); });
  // ensemble of 3 members, stacked input
  check_grad("linear ensemble stacked", {rnd(6, 3, 7), rnd(9, 4, 8), rnd(6, 1, 9)},
             [](TapeD& t, auto& v) { return t.linear(v[0], v[1], v[2], 3); });
  // fused with the rectifier (inputs away from the kink at 0 of the pre-activation)
  check_grad("linear_relu", {rnd(5, 3, 1), rnd(3, 4, 2), rnd(5, 1, 3)},
             [](TapeD& t, auto& v) { return t.linear_relu(v[0], v[1], v[2]); });
  check_grad("linear_relu ensemble stacked", {rnd(6, 3, 7), rnd(9, 4, 8), rnd(6, 1, 9)},
             [](TapeD& t, auto& v) { return t.linear_relu(v[0], t.tanh(v[1]), v[2], 3); });
}

// gradients of intermediate records start unzeroed ("fresh") and take their first contribution
// by assignment: check the records that write part of an intermediate's gradient (ensemble
// blocks, slices) and one that feeds an op twice
GRAD_TEST(IntermediateGradientsStartFresh) {
  check_grad("linear ensemble stacked of tanh", {rnd(6, 3, 7), rnd(9, 4, 8), rnd(6, 1, 9)},
             [](TapeD& t, auto& v) { return t.linear(v[0], t.tanh(v[1]), v[2], 3); });
  check_grad("slices of one tanh", {rnd(5, 4, 3)}, [](TapeD& t, auto& v) {
    const Var h = t.tanh(v[0]);
    return t.add(t.slice_rows(h, 1, 3), t.slice_cols(t.slice_rows(h, 0, 3), 0, 4));
  });
  check_grad("one tanh used twice", {rnd(3, 3, 4)}, [](TapeD& t, auto& v) {
    const Var h = t.tanh(v[0]);
    return t.matmul(h, h);
  });
}

// a record that requires a gradient but does not reach the loss reads zero after backward
TEST(TapeGrad, UnreachedRecordsReadZero) {
  TapeD t;
  const Var x = t.variable(rnd(3, 2, 1));
  const Var unused = t.exp(x);
  const Var loss = t.sum(t.square(x));
  t.backward(loss);
  ASSERT_EQ(t.grad(unused).rows(), 3);
  ASSERT_EQ(t.grad(unused).cols(), 2);
  EXPECT_EQ(t.grad(unused).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_NEAR(t.grad(x)(0, 0), 2 * t.value(x)(0, 0), 1e-12);
}

// parameter gradients start fresh too (not zeroed first): backward leaves exactly this loss's
// gradient in them, whatever they held, also for a parameter recorded by two leaves (which share
// its buffer: the second contribution adds to the first) and zero for one the loss does not reach
TEST(TapeGrad, ParameterGradientsAreOverwritten) {
  Param<double> p("p", 3, 2), unused("unused", 2, 2), ens("ens", 4, 3);
  p.value = rnd(3, 2, 11);
  ens.value = rnd(4, 3, 12);
  const MatD x = rnd(6, 5, 13);  // stacked: member k's input in rows [3k, 3k + 3)
  for (int pass = 0; pass < 2; ++pass) {
    p.grad.setConstant(7.0);
    unused.grad.setConstant(-3.0);
    ens.grad.setConstant(5.0);
    TapeD t;
    const Var a = t.param(p), b = t.param(p);
    t.param(unused);
    // sum(tanh(p) .* p) + sum(an ensemble of 2 linear maps with weight ens, stacked inputs): the
    // weight gradient is written member block by member block
    const Var y = t.linear(t.param(ens), t.constant(x), t.constant(MatD::Zero(4, 1)), 2);
    const Var loss = t.add(t.sum(t.mul(t.tanh(a), b)), t.sum(y));
    t.backward(loss);
    const MatD th = p.value.array().tanh().matrix();
    const MatD expect = ((1.0 - th.array().square()) * p.value.array() + th.array()).matrix();
    EXPECT_LT((p.grad - expect).cwiseAbs().maxCoeff(), 1e-12) << "pass " << pass;
    EXPECT_EQ(unused.grad, MatD::Zero(2, 2)) << "pass " << pass;
    // d sum(W_k x_k) / dW_k = 1 x_k^T
    MatD expect_ens(4, 3);
    for (int k = 0; k < 2; ++k) expect_ens.middleRows(2 * k, 2) = MatD::Ones(2, 5) * x.middleRows(3 * k, 3).transpose();
    EXPECT_LT((ens.grad - expect_ens).cwiseAbs().maxCoeff(), 1e-12) << "pass " << pass;
  }
}

GRAD_TEST(BinaryBroadcast) {
  for (auto [r, c] : kBcastShapes) {
    const std::string s = " b " + std::to_string(r) + "x" + std::to_string(c);
    check_grad("add" + s, {rnd(3, 4, 1), rnd(r, c, 2)}, [](TapeD& t, auto& v) { return t.add(v[0], v[1]); });
    check_grad("sub" + s, {rnd(3, 4, 3), rnd(r, c, 4)}, [](TapeD& t, auto& v) { return t.sub(v[0], v[1]); });
    check_grad("mul" + s, {rnd(3, 4, 5), rnd(r, c, 6)}, [](TapeD& t, auto& v) { return t.mul(v[0], v[1]); });
    check_grad("div" + s, {rnd(3, 4, 7), rnd(r, c, 8, 0.5, 2.0)}, [](TapeD& t, auto& v) { return t.div(v[0], v[1]); });
    // min/max: a in [-1, 1], b in [2, 3] or [-3, -2] keeps them apart; mix both with an offset grid
    MatD a = rnd(3, 4, 9);
    MatD b = rnd(r, c, 10);
    for (Eigen::Index i = 0; i < b.size(); ++i) b.data()[i] = (i % 2 ? 2.5 : -2.5) + 0.3 * b.data()[i];
    check_grad("minimum" + s, {a, b}, [](TapeD& t, auto& v) { return t.minimum(v[0], v[1]); });
    check_grad("maximum" + s, {a, b}, [](TapeD& t, auto& v) { return t.maximum(v[0], v[1]); });
  }
}

GRAD_TEST(Elementwise) {
  const MatD x = away_from(rnd(3, 4, 11, -2, 2), 0.0, 0.05);
  check_grad("scale", {x}, [](TapeD& t, auto& v) { return t.scale(v[0], -1.7); });
  check_grad("add_scalar", {x}, [](TapeD& t, auto& v) { return t.add_scalar(v[0], 0.3); });
  check_grad("relu", {x}, [](TapeD& t, auto& v) { return t.relu(v[0]); });
  check_grad("leaky_relu", {x}, [](TapeD& t, auto& v) { return t.leaky_relu(v[0], 0.1); });
  check_grad("elu", {x}, [](TapeD& t, auto& v) { return t.elu(v[0], 1.3); });
  check_grad("tanh", {x}, [](TapeD& t, auto& v) { return t.tanh(v[0]); });
  check_grad("gelu", {rnd(3, 4, 15, -4, 4)}, [](TapeD& t, auto& v) { return t.gelu(v[0]); });
  check_grad("sigmoid", {x}, [](TapeD& t, auto& v) { return t.sigmoid(v[0]); });
  check_grad("softplus", {rnd(3, 4, 12, -30, 30)}, [](TapeD& t, auto& v) { return t.softplus(v[0]); });
  check_grad("exp", {x}, [](TapeD& t, auto& v) { return t.exp(v[0]); });
  check_grad("log", {rnd(3, 4, 13, 0.2, 3)}, [](TapeD& t, auto& v) { return t.log(v[0]); });
  check_grad("square", {x}, [](TapeD& t, auto& v) { return t.square(v[0]); });
  check_grad("sqrt", {rnd(3, 4, 14, 0.2, 3)}, [](TapeD& t, auto& v) { return t.sqrt(v[0]); });
  check_grad("abs", {x}, [](TapeD& t, auto& v) { return t.abs(v[0]); });
  check_grad("clamp", {away_from(away_from(x, -0.5, 0.05), 0.7, 0.05)},
             [](TapeD& t, auto& v) { return t.clamp(v[0], -0.5, 0.7); });
  check_grad("smooth_l1", {away_from(away_from(x, -0.8, 0.05), 0.8, 0.05)},
             [](TapeD& t, auto& v) { return t.smooth_l1(v[0], 0.8); });
  check_grad("huber", {away_from(away_from(x, -0.6, 0.05), 0.6, 0.05)},
             [](TapeD& t, auto& v) { return t.huber(v[0], 0.6); });
}

GRAD_TEST(Reductions) {
  const MatD x = rnd(3, 4, 21);
  check_grad("sum", {x}, [](TapeD& t, auto& v) { return t.sum(v[0]); });
  check_grad("colwise_sum", {x}, [](TapeD& t, auto& v) { return t.colwise_sum(v[0]); });
  check_grad("rowwise_sum", {x}, [](TapeD& t, auto& v) { return t.rowwise_sum(v[0]); });
  check_grad("mean", {x}, [](TapeD& t, auto& v) { return t.mean(v[0]); });
  check_grad("colwise_mean", {x}, [](TapeD& t, auto& v) { return t.colwise_mean(v[0]); });
  check_grad("rowwise_mean", {x}, [](TapeD& t, auto& v) { return t.rowwise_mean(v[0]); });
  check_grad("mse", {x, rnd(3, 4, 22)}, [](TapeD& t, auto& v) { return t.mse(v[0], v[1]); });
}

GRAD_TEST(Shape) {
  const MatD x = rnd(5, 6, 31);
  check_grad("slice_rows", {x}, [](TapeD& t, auto& v) { return t.slice_rows(v[0], 1, 3); });
  check_grad("slice_cols", {x}, [](TapeD& t, auto& v) { return t.slice_cols(v[0], 2, 3); });
  check_grad("concat_rows", {rnd(2, 3, 32), rnd(4, 3, 33)}, [](TapeD& t, auto& v) {
    return t.concat_rows({v[0], v[1], v[0]});
  });
  check_grad("concat_cols", {rnd(3, 2, 34), rnd(3, 1, 35)}, [](TapeD& t, auto& v) {
    return t.concat_cols({v[1], v[0]});
  });
  check_grad("gather_cols", {x}, [](TapeD& t, auto& v) { return t.gather_cols(v[0], {5, 0, 0, 3}); });
}

GRAD_TEST(PerColumnNormalisations) {
  const MatD x = rnd(4, 3, 41, -2, 2);
  check_grad("softmax", {x}, [](TapeD& t, auto& v) { return t.softmax(v[0]); });
  check_grad("log_softmax", {x}, [](TapeD& t, auto& v) { return t.log_softmax(v[0]); });
  check_grad("logsumexp", {x}, [](TapeD& t, auto& v) { return t.logsumexp(v[0]); });
  check_grad(
      "layer_norm", {x}, [](TapeD& t, auto& v) { return t.layer_norm(v[0]); }, 1e-6, 1e-5);
  check_grad("l2_normalize", {x}, [](TapeD& t, auto& v) { return t.l2_normalize(v[0]); });
  check_grad("cosine_similarity", {x, rnd(4, 3, 42)},
             [](TapeD& t, auto& v) { return t.cosine_similarity(v[0], v[1]); });
  check_grad("gaussian_log_prob", {rnd(3, 5, 43), rnd(3, 5, 44), rnd(3, 1, 45, -1, 0.5)},
             [](TapeD& t, auto& v) { return t.gaussian_log_prob(v[0], v[1], v[2]); });
}

GRAD_TEST(LinearAlgebraForTheScmLayer) {
  // well-conditioned: I + 0.3 * noise
  MatD a = MatD::Identity(4, 4) + 0.3 * rnd(4, 4, 51);
  check_grad("inverse", {a}, [](TapeD& t, auto& v) { return t.inverse(v[0]); });
  check_grad("solve", {a, rnd(4, 3, 52)}, [](TapeD& t, auto& v) { return t.solve(v[0], v[1]); });
  check_grad("matpow", {0.5 * rnd(4, 4, 53)}, [](TapeD& t, auto& v) { return t.matpow(v[0], 3); });
  // the DAG penalty h(A) = tr((I + A.A/m)^m) - m
  check_grad("dag penalty", {rnd(4, 4, 54)}, [](TapeD& t, auto& v) {
    const int m = 4;
    Var sq = t.scale(t.square(v[0]), 1.0 / m);
    Var eye = t.input(MatD::Identity(m, m));
    return t.add_scalar(t.trace(t.matpow(t.add(eye, sq), m)), -double(m));
  });
}

GRAD_TEST(QuantileOverEnsembleAxis) {
  MatD q = rnd(5, 4, 61);  // 5 members, 4 samples; distinct values
  for (double level : {0.0, 0.1, 0.25, 0.5, 1.0})
    check_grad("quantile " + std::to_string(level), {q},
               [level](TapeD& t, auto& v) { return t.quantile(v[0], level); });
}

GRAD_TEST(StopGradientBlocks) {
  TapeD t;
  Var x = t.variable(rnd(2, 2, 71));
  Var y = t.add(t.square(x), t.stop_gradient(t.scale(x, 5.0)));
  t.backward(t.sum(y));
  ops_seen().insert(Op::kStopGradient);
  // d/dx (x^2 + sg(5x)) = 2x
  EXPECT_TRUE(t.grad(x).isApprox(2.0 * t.value(x)));
}

TEST(TapeForward, KnownValues) {
  TapeD t;
  // torch.quantile([1, 2, 3, 4], 0.25) = 1.75 (linear interpolation)
  MatD col(4, 1);
  col << 4, 1, 3, 2;
  EXPECT_DOUBLE_EQ(t.scalar(t.quantile(t.input(col), 0.25)), 1.75);
  EXPECT_DOUBLE_EQ(t.scalar(t.quantile(t.input(col), 0.0)), 1.0);
  // RIQL's Huber with sigma: threshold 1/sigma^2 is smooth_l1 with beta = 1/sigma^2
  MatD d(1, 1);
  d << 0.5;
  EXPECT_DOUBLE_EQ(t.scalar(t.smooth_l1(t.input(d), 1.0 / 9.0)), 0.5 - 0.5 / 9.0);  // sigma = 3: |d| - b/2
  EXPECT_DOUBLE_EQ(t.scalar(t.smooth_l1(t.input(d), 1.0)), 0.125);                  // sigma = 1: 0.5 d^2
  // softmax columns sum to one, layer norm has zero mean and unit variance
  Var s = t.softmax(t.input(rnd(5, 3, 81, -3, 3)));
  EXPECT_TRUE(t.value(s).colwise().sum().isApprox(Eigen::RowVectorXd::Ones(3)));
  Var ln = t.layer_norm(t.input(rnd(6, 2, 82)), 0.0);
  EXPECT_NEAR(t.value(ln).col(0).mean(), 0.0, 1e-12);
  EXPECT_NEAR(t.value(ln).col(0).squaredNorm() / 6.0, 1.0, 1e-12);
  // softplus is stable far from zero
  MatD big(1, 2);
  big << 100.0, -100.0;
  Var sp = t.softplus(t.input(big));
  EXPECT_DOUBLE_EQ(t.value(sp)(0, 0), 100.0);
  EXPECT_NEAR(t.value(sp)(0, 1), std::exp(-100.0), 1e-50);
}

TEST(TapeForward, MembersMatMulTnIsEachMembersTransposedProduct) {
  const MatD W = rnd(6, 4, 12), G = rnd(6, 5, 13);
  TapeD t;
  const MatD y = t.value(t.members_matmul_tn(t.constant(W), t.constant(G), 3));
  ASSERT_EQ(y.rows(), 12);
  ASSERT_EQ(y.cols(), 5);
  for (int k = 0; k < 3; ++k)
    EXPECT_LT(
        (y.middleRows(4 * k, 4) - W.middleRows(2 * k, 2).transpose() * G.middleRows(2 * k, 2)).cwiseAbs().maxCoeff(),
        1e-12)
        << "member " << k;
  EXPECT_THROW(t.members_matmul_tn(t.constant(W), t.constant(G), 4), std::invalid_argument);
  EXPECT_THROW(t.members_matmul_tn(t.constant(W), t.constant(rnd(4, 5, 14)), 3), std::invalid_argument);
  // in float, at sizes the matrix-product kernels take, forward and backward
  const MatF Wf = rnd(128, 48, 15).cast<float>(), Gf = rnd(128, 40, 16).cast<float>();
  Tape<float> tf;
  Var wv = tf.variable(Wf), gv = tf.variable(Gf);
  Var yf = tf.members_matmul_tn(wv, gv, 2);
  const MatF dy = rnd(96, 40, 17).cast<float>();
  tf.backward(tf.sum(tf.mul(yf, tf.constant(dy))));
  for (int k = 0; k < 2; ++k) {
    const auto Wk = Wf.middleRows(64 * k, 64), Gk = Gf.middleRows(64 * k, 64);
    const auto dYk = dy.middleRows(48 * k, 48);
    EXPECT_LT((tf.value(yf).middleRows(48 * k, 48) - Wk.transpose() * Gk).cwiseAbs().maxCoeff(), 1e-4) << k;
    EXPECT_LT((tf.grad(wv).middleRows(64 * k, 64) - Gk * dYk.transpose()).cwiseAbs().maxCoeff(), 1e-4) << k;
    EXPECT_LT((tf.grad(gv).middleRows(64 * k, 64) - Wk * dYk).cwiseAbs().maxCoeff(), 1e-4) << k;
  }
}

// causal attention against a direct evaluation of its definition: per sequence and head, token j
// attends to tokens i <= j; a later token never changes an earlier output
TEST(TapeForward, CausalAttentionMatchesItsDefinition) {
  const int d = 6, heads = 3, len = 4, seqs = 2, dh = d / heads;
  const MatD Q = rnd(d, seqs * len, 91, -2, 2), K = rnd(d, seqs * len, 92, -2, 2), V = rnd(d, seqs * len, 93);
  TapeD t;
  Var y = t.causal_attention(t.input(Q), t.input(K), t.input(V), heads, len);
  for (int b = 0; b < seqs; ++b)
    for (int h = 0; h < heads; ++h)
      for (int j = 0; j < len; ++j) {
        const int cj = b * len + j;
        Eigen::VectorXd w(j + 1);
        for (int i = 0; i <= j; ++i)
          w(i) = std::exp(K.block(h * dh, b * len + i, dh, 1).col(0).dot(Q.block(h * dh, cj, dh, 1).col(0)) /
                          std::sqrt(double(dh)));
        w /= w.sum();
        Eigen::VectorXd expect = Eigen::VectorXd::Zero(dh);
        for (int i = 0; i <= j; ++i) expect += w(i) * V.block(h * dh, b * len + i, dh, 1).col(0);
        EXPECT_TRUE(t.value(y).block(h * dh, cj, dh, 1).col(0).isApprox(expect, 1e-12)) << b << " " << h << " " << j;
        EXPECT_NEAR(t.attention_weights(y).col((b * heads + h) * len + j).sum(), 1.0, 1e-12);
      }
  // the last token of each sequence changed: every other output stays
  MatD K2 = K, V2 = V;
  for (int b = 0; b < seqs; ++b) {
    K2.col(b * len + len - 1).setConstant(5.0);
    V2.col(b * len + len - 1).setConstant(-3.0);
  }
  TapeD t2;
  Var y2 = t2.causal_attention(t2.input(Q), t2.input(K2), t2.input(V2), heads, len);
  for (int b = 0; b < seqs; ++b)
    EXPECT_TRUE(t2.value(y2).middleCols(b * len, len - 1).isApprox(t.value(y).middleCols(b * len, len - 1), 1e-14));
  // GELU: x Phi(x)
  MatD x(1, 3);
  x << -1.0, 0.0, 2.0;
  Var g = t.gelu(t.input(x));
  EXPECT_NEAR(t.value(g)(0, 0), -0.15865525393145707, 1e-12);
  EXPECT_EQ(t.value(g)(0, 1), 0.0);
  EXPECT_NEAR(t.value(g)(0, 2), 1.9544997361036416, 1e-12);
  // large enough to run its sequences on two threads: the same values and gradients, bit for bit
  {
    const int D = 32, L = 32, S = 6;
    const MatD q = rnd(D, S * L, 94, -2, 2), k = rnd(D, S * L, 95, -2, 2), v = rnd(D, S * L, 96);
    auto run = [&](int threads, MatD& y, std::vector<MatD>& g) {
      Eigen::setNbThreads(threads);
      TapeD tt;
      std::vector<Var> in = {tt.variable(q), tt.variable(k), tt.variable(v)};
      Var out = tt.causal_attention(in[0], in[1], in[2], 2, L);
      tt.backward(tt.sum(tt.mul(out, tt.constant(rnd(D, S * L, 97)))));
      y = tt.value(out);
      g.clear();
      for (Var x : in) g.push_back(tt.grad(x));
    };
    const int saved = Eigen::nbThreads();
    MatD y1, y2;
    std::vector<MatD> g1, g2;
    run(1, y1, g1);
    run(2, y2, g2);
    Eigen::setNbThreads(saved);
    EXPECT_EQ(y1, y2);
    for (size_t i = 0; i < g1.size(); ++i) EXPECT_EQ(g1[i], g2[i]) << "input " << i;
  }
  // shapes are checked by name
  EXPECT_THROW(t.causal_attention(t.input(Q), t.input(K), t.input(V), 4, len), std::invalid_argument);
  EXPECT_THROW(t.causal_attention(t.input(Q), t.input(K), t.input(V), heads, 3), std::invalid_argument);
}

// coefficient-wise ops large enough to split their columns over two threads (forward records,
// gradients, layer norm, the dropout mask): the same values and gradients as on one thread, bit
// for bit, with an odd column count so that the ranges are uneven
TEST(TapeForward, LargeCoefficientWiseOpsAgreeOnOneAndTwoThreads) {
  using TapeF = Tape<float>;
  const int rows = 40, cols = 1001;  // 40,040 coefficients: above the split size
  Rng g(7);
  MatF x(rows, cols), y(rows, cols), col(rows, 1), row(1, cols), r(rows, cols);
  g.fill_uniform(x, -2.0, 2.0);
  g.fill_uniform(y, 0.5, 2.0);
  g.fill_uniform(col, 0.5, 1.5);
  g.fill_uniform(row, 0.5, 1.5);
  g.fill_uniform(r, 0.5, 1.5);
  auto run = [&](int threads, std::vector<MatF>& out) {
    Eigen::setNbThreads(threads);
    TapeF t;
    Var X = t.variable(x), Y = t.variable(y), C = t.variable(col), R = t.variable(row);
    MatF s(1, 1);
    s(0, 0) = 1.25f;
    Var S = t.variable(s);
    std::vector<Var> terms = {t.scale(X, 0.5f),
                              t.add_scalar(X, 0.25f),
                              t.relu(X),
                              t.leaky_relu(X, 0.1f),
                              t.elu(X),
                              t.tanh(X),
                              t.gelu(X),
                              t.sigmoid(X),
                              t.softplus(X),
                              t.exp(X),
                              t.log(Y),
                              t.square(X),
                              t.sqrt(Y),
                              t.abs(X),
                              t.clamp(X, -0.5f, 0.75f),
                              t.smooth_l1(X, 0.5f),
                              t.layer_norm(X),
                              t.add(X, Y),
                              t.sub(X, C),
                              t.mul(X, R),
                              t.div(X, Y),
                              t.mul(X, S),
                              t.minimum(X, C),
                              t.maximum(X, R),
                              t.div(X, C)};
    MatF mask;
    Rng dg(11);
    terms.push_back(dropout(t, X, 0.3, &dg, mask));
    Var total = terms[0];
    for (size_t i = 1; i < terms.size(); ++i) total = t.add(total, terms[i]);
    t.backward(t.sum(t.mul(total, t.constant(r))));
    out.clear();
    for (Var v : terms) out.push_back(t.value(v));
    for (Var v : {X, Y, C, R, S}) out.push_back(t.grad(v));
    out.push_back(mask);
  };
  const int saved = Eigen::nbThreads();
  std::vector<MatF> one, two;
  run(1, one);
  run(2, two);
  Eigen::setNbThreads(saved);
  ASSERT_EQ(one.size(), two.size());
  for (size_t i = 0; i < one.size(); ++i) EXPECT_EQ(one[i], two[i]) << "output " << i;
  // the mask drops about 30 % and scales the rest by 1 / 0.7
  const MatF& mask = one.back();
  const double dropped = (mask.array() == 0.0f).cast<double>().mean();
  EXPECT_NEAR(dropped, 0.3, 0.01);
  EXPECT_TRUE(((mask.array() == 0.0f) || (mask.array() - 1.0f / 0.7f).abs() < 1e-6f).all());
}

TEST(TapeErrors, ShapeMismatchesNameTheOp) {
  TapeD t;
  Var a = t.input(MatD::Zero(3, 4)), b = t.input(MatD::Zero(2, 4));
  try {
    t.add(a, b);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("add"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("got 2x4"), std::string::npos) << e.what();
  }
  EXPECT_THROW(t.matmul(a, a), std::invalid_argument);
  EXPECT_THROW(t.backward(t.sum(a)), std::invalid_argument);  // no parameter reached
  EXPECT_THROW(t.backward(a), std::invalid_argument);         // not a scalar
  EXPECT_THROW(t.inverse(t.input(MatD::Zero(2, 2))), std::domain_error);
}

TEST(TapeGrad, EveryOpIsChecked) {
  ops_seen().clear();
  for (auto* checks : grad_checks()) checks();
  for (int i = 0; i < static_cast<int>(Op::kCount); ++i) {
    const Op op = static_cast<Op>(i);
    EXPECT_TRUE(ops_seen().count(op)) << "no gradient check covers op '" << op_name(op) << "'";
  }
}
