// rcfd_core: neural-network layers on the tape (float32, one sample per column).
//
// Every layer owns its Params and lists them (with stable names) through collect(), which the
// optimiser and the model bundle use. forward() records on a Tape; the MLP also has an
// allocation-free single-sample infer() path for the runtime.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "rcfd_core/autodiff/tape.h"

namespace rcfd {

using Real = float;
using TapeF = Tape<Real>;
using ParamF = Param<Real>;

/// A named list of parameters (pointers into the layers that own them).
using ParamList = std::vector<ParamF*>;

enum class Activation { kNone, kRelu, kTanh, kElu, kLeakyRelu, kSigmoid };
Var apply_activation(TapeF& t, Var x, Activation a);
/// the activation applied in place, without the tape (as Mlp::infer applies it)
void activate(Eigen::Ref<VecF> v, Activation a);

/// Initialisation of a Linear layer, as in the reference implementations.
struct LinearInit {
  /// PyTorch nn.Linear default: W, b ~ U(-1/sqrt(fan_in), 1/sqrt(fan_in)) (kaiming_uniform a=sqrt 5)
  enum class Kind { kTorchDefault, kUniform } kind = Kind::kTorchDefault;
  double bound = 0.0;          // kUniform: W, b ~ U(-bound, bound) (e.g. 3e-3 for last layers)
  bool constant_bias = false;  // overrides the bias with bias_value (e.g. 0.1 in EDAC/RIQL critics)
  double bias_value = 0.0;
  static LinearInit torch_default() { return {}; }
  static LinearInit uniform(double bound) { return {Kind::kUniform, bound, false, 0.0}; }
  LinearInit with_constant_bias(double v) const {
    LinearInit i = *this;
    i.constant_bias = true;
    i.bias_value = v;
    return i;
  }
};

/// y = W x + b for `members` independent copies stacked along the rows (members = 1: plain layer).
class Linear {
 public:
  Linear() = default;
  Linear(std::string name, int in, int out, int members = 1);
  void init(Rng& rng, const LinearInit& init = LinearInit::torch_default());
  /// x: in x B (shared by all members) or (members*in) x B; returns (members*out) x B.
  /// frozen: use the weights as constants (no gradient), e.g. for target networks.
  Var forward(TapeF& t, Var x, bool frozen = false);
  /// relu(forward(t, x, frozen)) as one tape record (Tape::linear_relu)
  Var forward_relu(TapeF& t, Var x, bool frozen = false);
  void collect(ParamList& out);
  int in() const { return in_; }
  int out() const { return out_; }
  int members() const { return members_; }
  ParamF weight, bias;

 private:
  int in_ = 0, out_ = 0, members_ = 1;
};

struct MlpConfig {
  int in = 0;
  std::vector<int> hidden;  // e.g. {256, 256}
  int out = 0;
  Activation activation = Activation::kRelu;
  Activation output_activation = Activation::kNone;
  bool layer_norm = false;  // LayerNorm (with affine) after each hidden linear, before activation
  int members = 1;          // > 1: a vectorised ensemble of independent MLPs
};

/// LayerNorm over the rows of each column with learnable gain and bias (members stacked).
class LayerNorm {
 public:
  LayerNorm() = default;
  LayerNorm(std::string name, int dim, int members = 1);
  Var forward(TapeF& t, Var x, bool frozen = false);
  void collect(ParamList& out);
  ParamF gain, bias;

 private:
  int dim_ = 0, members_ = 1;
};

/// Multi-layer perceptron, or an ensemble of `members` MLPs evaluated as one batched op per layer.
/// Ensemble outputs are stacked: member k's output is rows [k*out, (k+1)*out).
class Mlp {
 public:
  Mlp() = default;
  Mlp(std::string name, const MlpConfig& cfg);
  /// PyTorch default init for every layer; `last` overrides the last layer's init; `hidden_bias`
  /// (if set) sets every bias to a constant first (EDAC/RIQL critics: 0.1).
  void init(Rng& rng, const LinearInit& last = LinearInit::torch_default(), bool constant_hidden_bias = false,
            double hidden_bias = 0.0);
  /// frozen: parameters enter the tape as constants (no gradient is computed for them).
  /// pre_activations, if given, receives each hidden layer's value before its activation.
  Var forward(TapeF& t, Var x, bool frozen = false, std::vector<Var>* pre_activations = nullptr);
  Linear& layer(size_t i) { return layers_.at(i); }
  const Linear& layer(size_t i) const { return layers_.at(i); }
  size_t num_layers() const { return layers_.size(); }
  void collect(ParamList& out);
  const MlpConfig& config() const { return cfg_; }
  const std::string& name() const { return name_; }

  /// Single-sample forward without the tape, into preallocated buffers: no allocation.
  /// in: cfg.in (or members*in) values; out: members*cfg.out values.
  void infer(const Eigen::Ref<const VecF>& in, Eigen::Ref<VecF> out) const;

 private:
  std::string name_;
  MlpConfig cfg_;
  std::vector<Linear> layers_;
  std::vector<LayerNorm> norms_;
  mutable std::vector<VecF> buf_;
};

/// Multi-head self-attention over one sequence: x is d x T (one token per column), causal = false.
class MultiHeadAttention {
 public:
  MultiHeadAttention() = default;
  MultiHeadAttention(std::string name, int dim, int heads);
  void init(Rng& rng);
  /// softmax(K^T Q / sqrt(d_head)) per head, output projection; returns d x T. `weights`, if given,
  /// receives each head's T x T attention (column j = weights of query j).
  Var forward(TapeF& t, Var x, std::vector<Var>* weights = nullptr);
  void collect(ParamList& out);

 private:
  int dim_ = 0, heads_ = 1;
  Linear q_, k_, v_, o_;
};

/// a = max_action * tanh(mlp(s)) (IQL/RIQL deterministic actor).
class DeterministicTanhPolicy {
 public:
  DeterministicTanhPolicy() = default;
  DeterministicTanhPolicy(std::string name, int obs_dim, int act_dim, std::vector<int> hidden, Real max_action = 1);
  void init(Rng& rng) { mlp_.init(rng); }
  Var forward(TapeF& t, Var obs);
  void act(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action) const;
  void collect(ParamList& out) { mlp_.collect(out); }
  Mlp& mlp() { return mlp_; }
  const Mlp& mlp() const { return mlp_; }
  Real max_action() const { return max_action_; }

 private:
  Mlp mlp_;
  Real max_action_ = 1;
};

/// Gaussian policy with a state-independent log-std parameter clamped to [-5, 2] and no tanh
/// (IQL's Gaussian actor); the deterministic action is the mean.
class GaussianPolicy {
 public:
  GaussianPolicy() = default;
  GaussianPolicy(std::string name, int obs_dim, int act_dim, std::vector<int> hidden);
  void init(Rng& rng) { mlp_.init(rng); }
  /// mean: act x B
  Var mean(TapeF& t, Var obs);
  /// log pi(a|s): 1 x B
  Var log_prob(TapeF& t, Var obs, Var action);
  void collect(ParamList& out);
  ParamF log_std;

 private:
  Mlp mlp_;
};

/// SAC's tanh-squashed Gaussian: the MLP outputs mean and log-std (clamped to [-20, 2]);
/// a = max_action * tanh(u), u = mean + std * eps, with the exact change-of-variables log-prob.
class TanhGaussianPolicy {
 public:
  TanhGaussianPolicy() = default;
  TanhGaussianPolicy(std::string name, int obs_dim, int act_dim, std::vector<int> hidden, Real max_action = 1);
  void init(Rng& rng) { mlp_.init(rng); }
  struct Sample {
    Var action;    // act x B
    Var log_prob;  // 1 x B
  };
  /// eps: act x B standard normal noise (a tape input), so sampling is reproducible.
  Sample sample(TapeF& t, Var obs, Var eps, bool frozen = false);
  /// deterministic action max_action * tanh(mean)
  Var mode(TapeF& t, Var obs);
  void collect(ParamList& out) { mlp_.collect(out); }
  int act_dim() const { return act_dim_; }
  /// outputs (mean, log-std) stacked: 2*act_dim values
  const Mlp& mlp() const { return mlp_; }

 private:
  Mlp mlp_;
  int act_dim_ = 0;
  Real max_action_ = 1;
};

}  // namespace rcfd
