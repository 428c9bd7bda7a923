// rcfd_core: data corruption.
#include "rcfd_core/data/corrupt.h"

#include <cmath>
#include <sstream>

#include "rcfd_core/algorithms/edac.h"
#include "rcfd_core/util/names.h"

namespace rcfd {

namespace {
constexpr NamedValue<CorruptElement> kElementNames[] = {{CorruptElement::kObs, "obs"},
                                                        {CorruptElement::kAct, "act"},
                                                        {CorruptElement::kRew, "rew"},
                                                        {CorruptElement::kDyn, "dyn"}};
constexpr NamedValue<CorruptProtocol> kProtocolNames[] = {{CorruptProtocol::kRiql, "riql"},
                                                          {CorruptProtocol::kSensor, "sensor"}};
}  // namespace

const char* element_name(CorruptElement e) { return name_in(kElementNames, e); }

std::vector<CorruptElement> parse_elements(const std::string& list) {
  bool want[4] = {false, false, false, false};
  std::stringstream ss(list);
  std::string item;
  while (std::getline(ss, item, ',')) want[static_cast<int>(value_named(kElementNames, item, "element"))] = true;
  std::vector<CorruptElement> out;
  for (int i = 0; i < 4; ++i)
    if (want[i]) out.push_back(static_cast<CorruptElement>(i));
  if (out.empty()) throw std::invalid_argument("element: none given");
  return out;
}

const char* protocol_name(CorruptProtocol p) { return name_in(kProtocolNames, p); }

CorruptProtocol parse_protocol(const std::string& name) { return value_named(kProtocolNames, name, "protocol"); }

namespace {
const char* field_name(CorruptElement e) {
  switch (e) {
    case CorruptElement::kObs:
      return "observation";
    case CorruptElement::kAct:
      return "action";
    case CorruptElement::kRew:
      return "reward";
    case CorruptElement::kDyn:
      return "next_observation";
  }
  return "?";
}

VecF pop_std(const MatF& x) {
  const Eigen::VectorXd m = x.cast<double>().rowwise().mean();
  return ((x.cast<double>().colwise() - m).array().square().rowwise().mean().sqrt()).cast<float>().matrix();
}

// mean attacker Q and its gradient with respect to the perturbation p (std units) of one field;
// columns of `sel` are the selected transitions
double attack_grad(Edac& edac, CorruptElement e, const MatF& obs, const MatF& act, const MatF& p, const VecF& sd,
                   const MatF& eps_noise, MatF* grad) {
  TapeF t;
  const MatF sd_col = sd;  // outlives the tape, which refers to it
  Var pv = t.variable(p);
  Var delta = t.mul(pv, t.constant(sd_col));  // p . std, std broadcast over columns
  Var s, a;
  if (e == CorruptElement::kAct) {
    s = t.constant(obs);
    a = t.add(t.constant(act), delta);
  } else {
    s = t.add(t.constant(obs), delta);
    if (e == CorruptElement::kObs) {
      a = t.constant(act);
    } else {
      // dynamics: the attacker's (sampled) action at the perturbed next state
      a = edac.actor().sample(t, s, t.constant(eps_noise), /*frozen=*/true).action;
    }
  }
  Var q = t.mean(edac.critics().forward(t, t.concat_rows({s, a}), /*frozen=*/true));
  if (grad) {
    t.backward(q);
    *grad = t.grad(pv);
  }
  return t.scalar(q);
}

// The adversarial perturbation (in std units) of the selected transitions' field: projected
// gradient descent on the attacker's Q, in chunks; the attacker's mean Q before and after goes
// into the summary.
MatF adversarial_delta(const Dataset& d, CorruptElement e, const std::vector<uint32_t>& sel, const VecF& sd,
                       const CorruptionOptions& opt, Edac& attacker, Rng& rng, ElementSummary& sum) {
  const auto eps = static_cast<float>(opt.scale);
  const auto dims = static_cast<Eigen::Index>(sd.size());
  MatF delta(dims, static_cast<Eigen::Index>(sel.size()));
  double qb = 0, qa = 0;
  for (size_t c0 = 0; c0 < sel.size(); c0 += static_cast<size_t>(opt.chunk)) {
    const auto m = static_cast<Eigen::Index>(std::min(sel.size() - c0, static_cast<size_t>(opt.chunk)));
    MatF obs(d.obs_dim(), m), act(d.act_dim(), m);
    for (Eigen::Index j = 0; j < m; ++j) {
      const auto i = static_cast<Eigen::Index>(sel[c0 + static_cast<size_t>(j)]);
      obs.col(j) = e == CorruptElement::kDyn ? d.next_obs.col(i) : d.obs.col(i);
      act.col(j) = d.act.col(i);
    }
    // initial value as the reference: 2 eps std (U[0,1) - 0.5), then clamped in std units
    MatF p(dims, m), g, noise(d.act_dim(), m);
    rng.fill_uniform(p, -0.5, 0.5);
    p = (2 * eps * p.array()).colwise() * sd.array();
    p = p.cwiseMax(-eps).cwiseMin(eps);
    rng.fill_normal(noise);
    qb += attack_grad(attacker, e, obs, act, MatF::Zero(dims, m), sd, noise, nullptr) * static_cast<double>(m);
    for (int it = 0; it < opt.pgd_iterations; ++it) {
      rng.fill_normal(noise);
      attack_grad(attacker, e, obs, act, p, sd, noise, &g);
      // Adam's first step: lr g / (|g| + 1e-8), lr = 0.01 eps; then the box
      p.array() -= 0.01f * eps * g.array() / (g.array().abs() + 1e-8f);
      p = p.cwiseMax(-eps).cwiseMin(eps);
    }
    rng.fill_normal(noise);
    qa += attack_grad(attacker, e, obs, act, p, sd, noise, nullptr) * static_cast<double>(m);
    delta.middleCols(static_cast<Eigen::Index>(c0), m) = p;
  }
  if (!sel.empty()) {
    sum.q_before = qb / static_cast<double>(sel.size());
    sum.q_after = qa / static_cast<double>(sel.size());
  }
  return delta;
}

// field += delta * std on the selected transitions, each change recorded
void apply_delta(MatF& field, const MatF& delta, const VecF& sd, const std::vector<uint32_t>& sel, CorruptElement e,
                 const std::string& mode, CorruptionResult& res, ElementSummary& sum) {
  const auto dims = static_cast<Eigen::Index>(field.rows());
  double abs_sum = 0;
  for (size_t k = 0; k < sel.size(); ++k) {
    const auto i = static_cast<Eigen::Index>(sel[k]);
    CorruptionEntry rec{sel[k], field_name(e), mode, {}, {}, {}};
    for (Eigen::Index j = 0; j < dims; ++j) {
      const float before = field(j, i), after = before + delta(j, static_cast<Eigen::Index>(k)) * sd(j);
      field(j, i) = after;
      rec.dims.push_back(static_cast<uint32_t>(j));
      rec.clean.push_back(before);
      rec.corrupted.push_back(after);
      abs_sum += std::abs(delta(j, static_cast<Eigen::Index>(k)));
    }
    res.records.push_back(std::move(rec));
  }
  if (!sel.empty()) sum.mean_abs_delta_std = abs_sum / static_cast<double>(sel.size() * static_cast<size_t>(dims));
}

// sensor protocol: the corrupted readings of obs (dyn) copied into next_obs of the transition
// before (obs of the one after), where that transition is of the same episode and its clean copy
// equals the clean reading; each copy recorded
void corrupt_twins(const Dataset& clean, Dataset& d, CorruptElement e, const std::vector<uint32_t>& sel,
                   const std::string& mode, CorruptionResult& res, ElementSummary& sum) {
  const bool obs = e == CorruptElement::kObs;
  const MatF& src = obs ? d.obs : d.next_obs;
  MatF& dst = obs ? d.next_obs : d.obs;
  const MatF& src_clean = obs ? clean.obs : clean.next_obs;
  const MatF& dst_clean = obs ? clean.next_obs : clean.obs;
  const auto n = static_cast<int64_t>(d.size());
  for (uint32_t i : sel) {
    const int64_t j = obs ? static_cast<int64_t>(i) - 1 : static_cast<int64_t>(i) + 1;
    if (j < 0 || j >= n || d.episode[static_cast<size_t>(j)] != d.episode[i]) continue;
    const auto ji = static_cast<Eigen::Index>(j), ii = static_cast<Eigen::Index>(i);
    if (dst_clean.col(ji) != src_clean.col(ii)) continue;  // not the same reading
    CorruptionEntry rec{static_cast<uint32_t>(j), obs ? "next_observation" : "observation", mode, {}, {}, {}};
    for (Eigen::Index k = 0; k < dst.rows(); ++k) {
      rec.dims.push_back(static_cast<uint32_t>(k));
      rec.clean.push_back(dst_clean(k, ji));
      rec.corrupted.push_back(src(k, ii));
      dst(k, ji) = src(k, ii);
    }
    res.records.push_back(std::move(rec));
    ++sum.twins;
  }
}
}  // namespace

CorruptionResult corrupt_dataset(const Dataset& clean, const CorruptionOptions& opt, Edac* attacker) {
  if (!(opt.rate >= 0 && opt.rate <= 1)) throw std::invalid_argument("corrupt: rate must be in [0, 1]");
  if (!(opt.scale >= 0)) throw std::invalid_argument("corrupt: scale must be >= 0");
  if (opt.elements.empty()) throw std::invalid_argument("corrupt: no element to corrupt");
  CorruptionResult res;
  res.data = clean;
  Dataset& d = res.data;
  const auto n = static_cast<size_t>(d.size());
  Rng rng(opt.seed);
  const auto eps = static_cast<float>(opt.scale);
  const std::string mode = opt.adversarial ? "adversarial" : "random";
  for (CorruptElement e : opt.elements) {
    // selection: independent Bernoulli(rate) per transition, resampled per element
    std::vector<uint32_t> sel;
    for (size_t i = 0; i < n; ++i)
      if (rng.uniform() < opt.rate) sel.push_back(static_cast<uint32_t>(i));
    ElementSummary sum;
    sum.element = element_name(e);
    sum.corrupted = sel.size();
    if (e == CorruptElement::kRew) {
      for (uint32_t i : sel) {
        const float before = d.rew(0, i);
        const float after = opt.adversarial ? -eps * before : static_cast<float>(rng.uniform(-30.0 * eps, 30.0 * eps));
        d.rew(0, i) = after;
        res.records.push_back({i, field_name(e), mode, {0}, {before}, {after}});
      }
      res.summary.push_back(sum);
      continue;
    }
    MatF& field = e == CorruptElement::kObs ? d.obs : e == CorruptElement::kAct ? d.act : d.next_obs;
    const VecF sd = pop_std(field);                                   // before this field is corrupted
    MatF delta(field.rows(), static_cast<Eigen::Index>(sel.size()));  // in std units
    if (!opt.adversarial) {
      rng.fill_uniform(delta, -opt.scale, opt.scale);
    } else {
      if (!attacker)
        throw std::invalid_argument("corrupt: adversarial " + sum.element + " corruption needs an attacker");
      delta = adversarial_delta(d, e, sel, sd, opt, *attacker, rng, sum);
    }
    apply_delta(field, delta, sd, sel, e, mode, res, sum);
    if (opt.protocol == CorruptProtocol::kSensor && e != CorruptElement::kAct)
      corrupt_twins(clean, d, e, sel, mode, res, sum);
    res.summary.push_back(sum);
  }
  return res;
}

}  // namespace rcfd
