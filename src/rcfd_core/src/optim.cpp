// rcfd_core: optimisers.
#include "rcfd_core/optim.h"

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
  if (lr < 0) lr = cfg_.lr;
  ++t_;
  const double bc1 = 1.0 - std::pow(cfg_.beta1, static_cast<double>(t_));
  const double bc2 = 1.0 - std::pow(cfg_.beta2, static_cast<double>(t_));
  const auto b1 = static_cast<Real>(cfg_.beta1), b2 = static_cast<Real>(cfg_.beta2);
  // step size and denominator as torch.optim.Adam: p -= lr/bc1 * m / (sqrt(v)/sqrt(bc2) + eps)
  const auto step_size = static_cast<Real>(lr / bc1);
  const auto inv_sqrt_bc2 = static_cast<Real>(1.0 / std::sqrt(bc2));
  const auto eps = static_cast<Real>(cfg_.eps), wd = static_cast<Real>(cfg_.weight_decay);
  for (size_t i = 0; i < params_.size(); ++i) {
    auto p = params_[i]->value.array();
    auto g = params_[i]->grad.array();
    auto m = m_[i].array();
    auto v = v_[i].array();
    if (wd != 0 && cfg_.decoupled) p *= Real(1) - static_cast<Real>(lr) * wd;  // AdamW: p -= lr wd p
    if (wd != 0 && !cfg_.decoupled) {
      m = b1 * m + (Real(1) - b1) * (g + wd * p);
      v = b2 * v + (Real(1) - b2) * (g + wd * p).square();
    } else {
      m = b1 * m + (Real(1) - b1) * g;
      v = b2 * v + (Real(1) - b2) * g.square();
    }
    p -= step_size * m / (v.sqrt() * inv_sqrt_bc2 + eps);
  }
}

void Adam::zero_grad() {
  for (ParamF* p : params_) p->grad.setZero();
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

void polyak_update(const ParamList& target, const ParamList& source, double tau) {
  check_pair(target, source, "polyak_update");
  const auto a = static_cast<Real>(tau), b = static_cast<Real>(1.0 - tau);
  for (size_t i = 0; i < target.size(); ++i)
    target[i]->value = a * source[i]->value + b * target[i]->value;
}

void hard_update(const ParamList& target, const ParamList& source) {
  check_pair(target, source, "hard_update");
  for (size_t i = 0; i < target.size(); ++i) target[i]->value = source[i]->value;
}

}  // namespace rcfd
