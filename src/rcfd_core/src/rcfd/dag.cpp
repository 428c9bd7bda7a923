// rcfd_core: acyclicity penalty and linear NOTEARS (see dag.h).
#include "rcfd_core/rcfd/dag.h"

#include <cmath>
#include <limits>
#include <stdexcept>

#include "rcfd_core/nn/layers.h"
#include "rcfd_core/optim/optim.h"

namespace rcfd {

MatF off_diagonal(int m) {
  MatF o = MatF::Ones(m, m);
  o.diagonal().setZero();
  return o;
}

Var dag_penalty(TapeF& t, Var a, const MatF& mask, const MatF& eye) {
  const auto& av = t.value(a);
  const auto m = static_cast<int>(av.rows());
  if (av.cols() != m || mask.rows() != m || mask.cols() != m || eye.rows() != m || eye.cols() != m)
    shape_error("DAG penalty adjacency, mask and identity", shape_str(m, m), mask.rows(), mask.cols());
  Var masked = t.mul(a, t.constant(mask));
  const auto mf = static_cast<Real>(m);
  return t.add_scalar(t.trace(t.matpow(t.add(t.constant(eye), t.scale(t.square(masked), Real(1) / mf)), m)), -mf);
}

LinearDag learn_linear_dag(const MatF& x, const LinearDagConfig& cfg) {
  const auto d = static_cast<int>(x.rows());
  const Eigen::Index N = x.cols();
  if (d < 2 || N < 2) throw std::invalid_argument("linear DAG: need at least 2 variables and 2 samples");
  if (!x.allFinite()) throw std::invalid_argument("linear DAG: the data hold NaN or infinite values");
  const MatF xc = x.colwise() - x.rowwise().mean();
  const MatF mask = off_diagonal(d), eye = MatF::Identity(d, d);
  ParamF w("dag.w", d, d);
  Rng rng(cfg.seed);
  rng.fill_uniform(w.value, -1e-3, 1e-3);
  w.value = w.value.cwiseProduct(mask);
  Adam opt(ParamList{&w}, AdamConfig{cfg.lr});
  TapeF t;
  double rho = 1.0, alpha = 0.0, h_prev = std::numeric_limits<double>::infinity(), h = 0;
  const auto inv_n = static_cast<Real>(0.5 / static_cast<double>(N));
  auto solve_inner = [&] {
    for (int s = 0; s < cfg.inner_steps; ++s) {
      t.reset();
      Var wv = t.mul(t.param(w), t.constant(mask));
      Var resid = t.sub(t.constant(xc), t.matmul(t.transpose(wv), t.constant(xc)));
      Var fit = t.scale(t.sum(t.square(resid)), inv_n);
      Var hv = dag_penalty(t, wv, mask, eye);
      Var l1 = t.scale(t.sum(t.abs(wv)), static_cast<Real>(cfg.lambda_l1));
      Var aug = t.add(t.scale(hv, static_cast<Real>(alpha)), t.scale(t.square(hv), static_cast<Real>(0.5 * rho)));
      t.backward(t.add(t.add(fit, l1), aug));
      opt.step();  // the diagonal gets no gradient through the mask, so it stays 0
    }
    t.reset();
    return static_cast<double>(t.scalar(dag_penalty(t, t.constant(w.value), mask, eye)));
  };
  LinearDag out;
  for (int r = 0; r < cfg.max_rounds; ++r) {
    for (;;) {
      h = solve_inner();
      if (h > 0.25 * h_prev && rho < cfg.rho_max)
        rho *= 10;
      else
        break;
    }
    alpha += rho * h;
    h_prev = h;
    out.rounds = r + 1;
    if (h <= cfg.h_tol || rho >= cfg.rho_max) break;
  }
  out.w = w.value;
  out.h = h;
  return out;
}

}  // namespace rcfd
