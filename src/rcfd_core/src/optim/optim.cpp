// rcfd_core: optimisers.
#include "rcfd_core/optim/optim.h"

#include <cmath>

namespace rcfd {

Adam::Adam(ParamList params, const AdamConfig& cfg) : params_(std::move(params)), cfg_(cfg) {
  m_.reserve(params_.size());
  v_.reserve(params_.size());
  for (ParamF* p : params_) {
    m_.push_back(MatF::Zero(p->value.rows(), p->value.cols()));
    v_.push_back(MatF::Zero(p->value.rows(), p->value.cols()));
    if (p->grad.rows() != p->value.rows() || p->grad.cols() != p->value.cols())
      p->grad.setZero(p->value.rows(), p->value.cols());
  }
}

void Adam::step(double lr) {
  begin_step(lr);
  update(0, 1);
}

void Adam::begin_step(double lr) {
  if (lr < 0) lr = cfg_.lr;
  ++t_;
  const double bc1 = 1.0 - std::pow(cfg_.beta1, static_cast<double>(t_));
  const double bc2 = 1.0 - std::pow(cfg_.beta2, static_cast<double>(t_));
  // step size and denominator as torch.optim.Adam: p -= lr/bc1 * m / (sqrt(v)/sqrt(bc2) + eps)
  step_size_ = static_cast<Real>(lr / bc1);
  inv_sqrt_bc2_ = static_cast<Real>(1.0 / std::sqrt(bc2));
  decay_ = Real(1) - static_cast<Real>(lr) * static_cast<Real>(cfg_.weight_decay);  // AdamW: p -= lr wd p
}

namespace {
// part `part` of `parts` of a parameter's elements as a flat array. The shares start at multiples
// of 16 elements (64 bytes: the alignment of Eigen's buffers and a whole AVX-512 packet), so each
// element goes through the same vector or scalar arithmetic as in one pass over the whole matrix:
// the result is bit-identical whatever the split.
Eigen::Index share_bound(Eigen::Index n, int k, int parts) {
  return k >= parts ? n : (n * k / parts) & ~Eigen::Index(15);
}
Eigen::Map<Eigen::Array<Real, Eigen::Dynamic, 1>> share(MatF& m, int part, int parts) {
  const Eigen::Index lo = share_bound(m.size(), part, parts), hi = share_bound(m.size(), part + 1, parts);
  return {m.data() + lo, hi - lo};
}
}  // namespace

void Adam::update(int part, int parts) {
  const auto b1 = static_cast<Real>(cfg_.beta1), b2 = static_cast<Real>(cfg_.beta2);
  const auto eps = static_cast<Real>(cfg_.eps), wd = static_cast<Real>(cfg_.weight_decay);
  for (size_t i = 0; i < params_.size(); ++i) {
    auto p = share(params_[i]->value, part, parts);
    auto g = share(params_[i]->grad, part, parts);
    auto m = share(m_[i], part, parts);
    auto v = share(v_[i], part, parts);
    if (wd != 0 && cfg_.decoupled) p *= decay_;
    if (wd != 0 && !cfg_.decoupled) {
      m = b1 * m + (Real(1) - b1) * (g + wd * p);
      v = b2 * v + (Real(1) - b2) * (g + wd * p).square();
    } else {
      m = b1 * m + (Real(1) - b1) * g;
      v = b2 * v + (Real(1) - b2) * g.square();
    }
    p -= step_size_ * m / (v.sqrt() * inv_sqrt_bc2_ + eps);
  }
}

std::vector<MatF*> Adam::state() {
  std::vector<MatF*> s;
  for (size_t i = 0; i < m_.size(); ++i) {
    s.push_back(&m_[i]);
    s.push_back(&v_[i]);
  }
  return s;
}

double clip_grad_norm(const ParamList& params, double max_norm) {
  double sq = 0.0;
  for (const ParamF* p : params) sq += static_cast<double>(p->grad.squaredNorm());
  const double norm = std::sqrt(sq);
  // as torch.nn.utils.clip_grad_norm_: scale by max_norm / (norm + 1e-6) when that is < 1
  const double coef = max_norm / (norm + 1e-6);
  if (coef < 1.0)
    for (ParamF* p : params) p->grad *= static_cast<Real>(coef);
  return norm;
}

double cosine_lr(double base_lr, int64_t step, int64_t total_steps, double eta_min) {
  if (total_steps <= 0) return base_lr;
  const double t = static_cast<double>(std::min(step, total_steps));
  return eta_min + (base_lr - eta_min) * 0.5 * (1.0 + std::cos(M_PI * t / static_cast<double>(total_steps)));
}

namespace {
void check_pair(const ParamList& target, const ParamList& source, const char* where) {
  if (target.size() != source.size())
    throw std::invalid_argument(std::string(where) + ": expected " + std::to_string(source.size()) +
                                " target parameters, got " + std::to_string(target.size()));
  for (size_t i = 0; i < target.size(); ++i)
    if (target[i]->value.rows() != source[i]->value.rows() || target[i]->value.cols() != source[i]->value.cols())
      shape_error(std::string(where) + " (" + target[i]->name + ")",
                  shape_str(source[i]->value.rows(), source[i]->value.cols()), target[i]->value.rows(),
                  target[i]->value.cols());
}
}  // namespace

void polyak_update(const ParamList& target, const ParamList& source, double tau, int part, int parts) {
  check_pair(target, source, "polyak_update");
  const auto a = static_cast<Real>(tau), b = static_cast<Real>(1.0 - tau);
  for (size_t i = 0; i < target.size(); ++i) {
    auto t = share(target[i]->value, part, parts);
    t = a * share(source[i]->value, part, parts) + b * t;
  }
}

void hard_update(const ParamList& target, const ParamList& source) {
  check_pair(target, source, "hard_update");
  for (size_t i = 0; i < target.size(); ++i) target[i]->value = source[i]->value;
}

}  // namespace rcfd
