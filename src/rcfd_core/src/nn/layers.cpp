// rcfd_core: layers.
#include "rcfd_core/nn/layers.h"

#include <cmath>

namespace rcfd {

Var apply_activation(TapeF& t, Var x, Activation a) {
  switch (a) {
    case Activation::kNone:
      return x;
    case Activation::kRelu:
      return t.relu(x);
    case Activation::kTanh:
      return t.tanh(x);
    case Activation::kElu:
      return t.elu(x);
    case Activation::kLeakyRelu:
      return t.leaky_relu(x);
    case Activation::kSigmoid:
      return t.sigmoid(x);
  }
  throw std::logic_error("bad activation");
}

namespace {
template <typename V>
void activate_inplace(V&& v, Activation a) {
  switch (a) {
    case Activation::kNone:
      break;
    case Activation::kRelu:
      v = v.cwiseMax(Real(0));
      break;
    case Activation::kTanh:
      v = v.array().tanh().matrix();
      break;
    case Activation::kElu:
      v = (v.array() > 0).select(v.array(), v.array().exp() - Real(1)).matrix();
      break;
    case Activation::kLeakyRelu:
      v = (v.array() > 0).select(v.array(), v.array() * Real(0.01)).matrix();
      break;
    case Activation::kSigmoid:
      v = (Real(1) / (Real(1) + (-v.array()).exp())).matrix();
      break;
  }
}
}  // namespace

void activate(Eigen::Ref<VecF> v, Activation a) { activate_inplace(v, a); }

// ---- Linear ----

Linear::Linear(std::string name, int in, int out, int members)
    : weight(name + ".weight", static_cast<Eigen::Index>(members) * out, in),
      bias(name + ".bias", static_cast<Eigen::Index>(members) * out, 1),
      in_(in),
      out_(out),
      members_(members) {
  if (in <= 0 || out <= 0 || members <= 0)
    throw std::invalid_argument("Linear '" + name + "': in, out and members must be positive");
}

void Linear::init(Rng& rng, const LinearInit& init) {
  // kaiming_uniform(a = sqrt 5) on W and U(+-1/sqrt(fan_in)) on b both give bound 1/sqrt(fan_in)
  const double bound = init.kind == LinearInit::Kind::kUniform ? init.bound : 1.0 / std::sqrt(static_cast<double>(in_));
  rng.fill_uniform(weight.value, -bound, bound);
  rng.fill_uniform(bias.value, -bound, bound);
  if (init.constant_bias) bias.value.setConstant(static_cast<Real>(init.bias_value));
  weight.grad.setZero(weight.value.rows(), weight.value.cols());
  bias.grad.setZero(bias.value.rows(), bias.value.cols());
}

Var Linear::forward(TapeF& t, Var x, bool frozen) {
  if (frozen) return t.linear(t.constant(weight.value), x, t.constant(bias.value), members_);
  return t.linear(t.param(weight), x, t.param(bias), members_);
}

Var Linear::forward_relu(TapeF& t, Var x, bool frozen) {
  if (frozen) return t.linear_relu(t.constant(weight.value), x, t.constant(bias.value), members_);
  return t.linear_relu(t.param(weight), x, t.param(bias), members_);
}

void Linear::collect(ParamList& out) {
  out.push_back(&weight);
  out.push_back(&bias);
}

// ---- LayerNorm ----

LayerNorm::LayerNorm(std::string name, int dim, int members)
    : gain(name + ".gain", static_cast<Eigen::Index>(members) * dim, 1),
      bias(name + ".bias", static_cast<Eigen::Index>(members) * dim, 1),
      dim_(dim),
      members_(members) {
  gain.value.setOnes();
}

Var LayerNorm::forward(TapeF& t, Var x, bool frozen) {
  Var normed;
  if (members_ == 1) {
    normed = t.layer_norm(x);
  } else {
    // normalise each member's block separately
    std::vector<Var> parts;
    parts.reserve(static_cast<size_t>(members_));
    for (int k = 0; k < members_; ++k) parts.push_back(t.layer_norm(t.slice_rows(x, k * dim_, dim_)));
    normed = t.concat_rows(parts);
  }
  if (frozen) return t.add(t.mul(normed, t.constant(gain.value)), t.constant(bias.value));
  return t.add(t.mul(normed, t.param(gain)), t.param(bias));
}

void LayerNorm::collect(ParamList& out) {
  out.push_back(&gain);
  out.push_back(&bias);
}

// ---- Mlp ----

Mlp::Mlp(std::string name, const MlpConfig& cfg) : name_(std::move(name)), cfg_(cfg) {
  if (cfg.in <= 0 || cfg.out <= 0) throw std::invalid_argument("Mlp '" + name_ + "': in and out must be positive");
  int prev = cfg.in;
  for (size_t i = 0; i < cfg.hidden.size(); ++i) {
    layers_.emplace_back(name_ + ".l" + std::to_string(i), prev, cfg.hidden[i], cfg.members);
    if (cfg.layer_norm) norms_.emplace_back(name_ + ".ln" + std::to_string(i), cfg.hidden[i], cfg.members);
    prev = cfg.hidden[i];
  }
  layers_.emplace_back(name_ + ".l" + std::to_string(cfg.hidden.size()), prev, cfg.out, cfg.members);
  buf_.resize(layers_.size());
  for (size_t i = 0; i < layers_.size(); ++i) buf_[i].resize(static_cast<Eigen::Index>(cfg.members) * layers_[i].out());
}

void Mlp::init(Rng& rng, const LinearInit& last, bool constant_hidden_bias, double hidden_bias) {
  for (size_t i = 0; i + 1 < layers_.size(); ++i) {
    LinearInit li = LinearInit::torch_default();
    if (constant_hidden_bias) li = li.with_constant_bias(hidden_bias);
    layers_[i].init(rng, li);
  }
  layers_.back().init(rng, last);
}

Var Mlp::forward(TapeF& t, Var x, bool frozen, std::vector<Var>* pre_activations) {
  Var h = x;
  for (size_t i = 0; i < layers_.size(); ++i) {
    const bool last = i + 1 == layers_.size();
    const Activation act = last ? cfg_.output_activation : cfg_.activation;
    if (act == Activation::kRelu && !(!last && (cfg_.layer_norm || pre_activations))) {
      h = layers_[i].forward_relu(t, h, frozen);  // the same values as linear then relu, one record
      continue;
    }
    h = layers_[i].forward(t, h, frozen);
    if (!last && cfg_.layer_norm) h = norms_[i].forward(t, h, frozen);
    if (!last && pre_activations) pre_activations->push_back(h);
    h = apply_activation(t, h, last ? cfg_.output_activation : cfg_.activation);
  }
  return h;
}

void Mlp::collect(ParamList& out) {
  for (size_t i = 0; i < layers_.size(); ++i) {
    layers_[i].collect(out);
    if (cfg_.layer_norm && i < norms_.size()) norms_[i].collect(out);
  }
}

void Mlp::infer(const Eigen::Ref<const VecF>& in, Eigen::Ref<VecF> out) const {
  const int m = cfg_.members;
  const VecF* prev = nullptr;
  for (size_t i = 0; i < layers_.size(); ++i) {
    const Linear& l = layers_[i];
    VecF& y = buf_[i];
    const bool first = i == 0;
    const auto& W = l.weight.value;
    // y_k = W_k x_k + b_k
    for (int k = 0; k < m; ++k) {
      auto yk = y.segment(k * l.out(), l.out());
      const auto Wk = W.middleRows(k * l.out(), l.out());
      if (first) {
        const bool shared = in.size() == l.in();
        if (!shared && in.size() != static_cast<Eigen::Index>(m) * l.in())
          shape_error("Mlp::infer input", std::to_string(l.in()) + " values", in.size(), 1);
        if (shared)
          yk.noalias() = Wk * in;
        else
          yk.noalias() = Wk * in.segment(k * l.in(), l.in());
      } else {
        yk.noalias() = Wk * prev->segment(k * l.in(), l.in());
      }
    }
    y += l.bias.value.col(0);
    const bool last = i + 1 == layers_.size();
    if (!last && cfg_.layer_norm) {
      const LayerNorm& ln = norms_[i];
      for (int k = 0; k < m; ++k) {
        auto yk = y.segment(k * l.out(), l.out());
        const Real mu = yk.mean();
        yk.array() -= mu;
        const Real inv = Real(1) / std::sqrt(yk.squaredNorm() / static_cast<Real>(l.out()) + Real(1e-5));
        yk *= inv;
      }
      y.array() = y.array() * ln.gain.value.col(0).array() + ln.bias.value.col(0).array();
    }
    activate_inplace(y, last ? cfg_.output_activation : cfg_.activation);
    prev = &y;
  }
  if (out.size() != prev->size())
    shape_error("Mlp::infer output", std::to_string(prev->size()) + " values", out.size(), 1);
  out = *prev;
}

// ---- MultiHeadAttention ----

MultiHeadAttention::MultiHeadAttention(std::string name, int dim, int heads)
    : dim_(dim),
      heads_(heads),
      q_(name + ".q", dim, dim),
      k_(name + ".k", dim, dim),
      v_(name + ".v", dim, dim),
      o_(name + ".o", dim, dim) {
  if (heads <= 0 || dim % heads != 0)
    throw std::invalid_argument("MultiHeadAttention '" + name + "': dim " + std::to_string(dim) +
                                " must be divisible by heads " + std::to_string(heads));
}

void MultiHeadAttention::init(Rng& rng) {
  for (Linear* l : {&q_, &k_, &v_, &o_}) l->init(rng);
}

Var MultiHeadAttention::forward(TapeF& t, Var x, std::vector<Var>* weights) {
  const int dh = dim_ / heads_;
  Var q = q_.forward(t, x), k = k_.forward(t, x), v = v_.forward(t, x);
  std::vector<Var> heads;
  heads.reserve(static_cast<size_t>(heads_));
  for (int h = 0; h < heads_; ++h) {
    Var qh = t.slice_rows(q, h * dh, dh), kh = t.slice_rows(k, h * dh, dh), vh = t.slice_rows(v, h * dh, dh);
    // scores(i, j) = k_i . q_j / sqrt(dh); softmax over keys i for each query j
    Var att = t.softmax(t.scale(t.matmul(t.transpose(kh), qh), Real(1) / std::sqrt(static_cast<Real>(dh))));
    if (weights) weights->push_back(att);
    heads.push_back(t.matmul(vh, att));
  }
  return o_.forward(t, heads_ == 1 ? heads[0] : t.concat_rows(heads));
}

void MultiHeadAttention::collect(ParamList& out) {
  for (Linear* l : {&q_, &k_, &v_, &o_}) l->collect(out);
}

// ---- policies ----

DeterministicTanhPolicy::DeterministicTanhPolicy(std::string name, int obs_dim, int act_dim, std::vector<int> hidden,
                                                 Real max_action)
    : mlp_(std::move(name),
           MlpConfig{obs_dim, std::move(hidden), act_dim, Activation::kRelu, Activation::kTanh, false, 1}),
      max_action_(max_action) {}

Var DeterministicTanhPolicy::forward(TapeF& t, Var obs) {
  Var a = mlp_.forward(t, obs);
  return max_action_ == Real(1) ? a : t.scale(a, max_action_);
}

void DeterministicTanhPolicy::act(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action) const {
  mlp_.infer(obs, action);
  action *= max_action_;
}

GaussianPolicy::GaussianPolicy(std::string name, int obs_dim, int act_dim, std::vector<int> hidden)
    : log_std(name + ".log_std", act_dim, 1),
      mlp_(name, MlpConfig{obs_dim, std::move(hidden), act_dim, Activation::kRelu, Activation::kNone, false, 1}) {}

Var GaussianPolicy::mean(TapeF& t, Var obs) { return mlp_.forward(t, obs); }

Var GaussianPolicy::log_prob(TapeF& t, Var obs, Var action) {
  Var ls = t.clamp(t.param(log_std), Real(-5), Real(2));
  return t.gaussian_log_prob(action, mean(t, obs), ls);
}

void GaussianPolicy::collect(ParamList& out) {
  mlp_.collect(out);
  out.push_back(&log_std);
}

TanhGaussianPolicy::TanhGaussianPolicy(std::string name, int obs_dim, int act_dim, std::vector<int> hidden,
                                       Real max_action)
    : mlp_(std::move(name),
           MlpConfig{obs_dim, std::move(hidden), 2 * act_dim, Activation::kRelu, Activation::kNone, false, 1}),
      act_dim_(act_dim),
      max_action_(max_action) {}

TanhGaussianPolicy::Sample TanhGaussianPolicy::sample(TapeF& t, Var obs, Var eps, bool frozen) {
  Var out = mlp_.forward(t, obs, frozen);
  Var mu = t.slice_rows(out, 0, act_dim_);
  Var log_std = t.clamp(t.slice_rows(out, act_dim_, act_dim_), Real(-20), Real(2));
  // u = mu + std eps; a = max_action tanh(u)
  Var u = t.add(mu, t.mul(t.exp(log_std), eps));
  Var a = t.tanh(u);
  // log pi(a) = log N(u) - sum log(max_action (1 - tanh(u)^2)),
  // log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u))
  Var log_det = t.scale(t.sub(t.scale(u, Real(-1)), t.softplus(t.scale(u, Real(-2)))), Real(2));
  log_det = t.add_scalar(log_det, Real(2 * std::log(2.0)) + std::log(max_action_));
  Var lp = t.sub(t.gaussian_log_prob(u, mu, log_std), t.colwise_sum(log_det));
  return {max_action_ == Real(1) ? a : t.scale(a, max_action_), lp};
}

Var TanhGaussianPolicy::mode(TapeF& t, Var obs) {
  Var out = mlp_.forward(t, obs);
  Var a = t.tanh(t.slice_rows(out, 0, act_dim_));
  return max_action_ == Real(1) ? a : t.scale(a, max_action_);
}

}  // namespace rcfd
