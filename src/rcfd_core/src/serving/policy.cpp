// rcfd_core: policies loaded from bundles, and the command rule.
#include "rcfd_core/serving/policy.h"

#include "rcfd_core/env/env.h"

namespace rcfd {

namespace {

// the layers of an MLP in order; `keep_rows` > 0 keeps only the first rows of the last layer (a
// head of its output)
void append_mlp(const Mlp& mlp, const std::string& what, std::vector<FeedForward::Layer>& out, int keep_rows = 0) {
  if (mlp.config().layer_norm || mlp.config().members != 1)
    throw std::invalid_argument(what + ": an MLP with LayerNorm or ensemble members is not a plain feed-forward graph");
  for (size_t i = 0; i < mlp.num_layers(); ++i) {
    const Linear& l = mlp.layer(i);
    const bool last = i + 1 == mlp.num_layers();
    FeedForward::Layer f;
    f.weight = l.weight.value;
    f.bias = l.bias.value.col(0);
    if (last && keep_rows > 0) {
      f.weight = f.weight.topRows(keep_rows).eval();
      f.bias = f.bias.head(keep_rows).eval();
    }
    f.activation = last ? mlp.config().output_activation : mlp.config().activation;
    f.name = mlp.name() + "." + std::to_string(i);
    out.push_back(std::move(f));
  }
}

// deterministic_tanh: a = tanh(mlp(s)); tanh_gaussian: the mlp gives (mean, log-std), a = tanh(mean)
class ActorPolicy : public Policy {
 public:
  ActorPolicy(const Bundle& b, const std::string& path, PolicyMeta meta) {
    meta_ = std::move(meta);
    const int od = static_cast<int>(meta_.obs_names.size()), ad = static_cast<int>(meta_.act_names.size());
    gaussian_ = meta_.kind == "tanh_gaussian";
    std::vector<int64_t> layers{od};
    for (int h : meta_.hidden) layers.push_back(h);
    layers.push_back(gaussian_ ? 2 * ad : ad);
    b.check_layer_sizes("model bundle " + path + ": the actor's layers (rcfd.hidden)", layers);
    mlp_ = Mlp("actor", MlpConfig{od, meta_.hidden, gaussian_ ? 2 * ad : ad, Activation::kRelu,
                                  gaussian_ ? Activation::kNone : Activation::kTanh, false, 1});
    ParamList p;
    mlp_.collect(p);
    try {
      b.get(p);
    } catch (const std::exception& e) {
      throw std::runtime_error("model bundle " + path + ": " + e.what());
    }
    norm_.resize(od);
    out_.resize(gaussian_ ? 2 * ad : ad);
  }
  void act(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action) override {
    norm_ = ((obs - meta_.obs_mean).array() / meta_.obs_std.array()).matrix();
    mlp_.infer(norm_, out_);
    if (gaussian_)
      action = out_.head(action.size()).array().tanh().matrix();
    else
      action = out_;
  }
  FeedForward feed_forward() const override {
    FeedForward f;
    f.obs_mean = meta_.obs_mean;
    f.obs_std = meta_.obs_std;
    const int ad = static_cast<int>(meta_.act_names.size());
    append_mlp(mlp_, "actor", f.layers, gaussian_ ? ad : 0);
    if (gaussian_) f.layers.back().activation = Activation::kTanh;  // tanh(mean)
    return f;
  }

 private:
  bool gaussian_ = false;
  Mlp mlp_;
  VecF norm_, out_;
};

// rcfd: diagnosis, repair and causal features through the runtime, one window per policy
class RcfdPolicy : public Policy {
 public:
  RcfdPolicy(const Bundle& b, const std::string& path, const std::vector<std::string>& expected)
      : runtime_(b, path, expected), state_(runtime_.make_state()), output_(runtime_.make_output()) {
    meta_ = runtime_.meta();
  }
  void act(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action) override {
    runtime_.step(state_, obs, output_);
    action = output_.action;
  }
  void reset() override { runtime_.reset(state_); }
  void set_last_action(const Eigen::Ref<const VecF>& action) override { runtime_.set_last_action(state_, action); }
  const RuntimeOutput* diagnosis() const override { return &output_; }
  const RcfdRuntime* runtime() const override { return &runtime_; }
  FeedForward feed_forward() const override {
    FeedForward f;
    f.obs_mean = meta_.obs_mean;
    f.obs_std = meta_.obs_std;
    if (runtime_.disentangled()) {
      const CausalVae& v = runtime_.vae();
      append_mlp(v.encoder(), "encoder", f.layers, v.latent());                 // eps: the head of the encoder's output
      f.layers.push_back({v.scm_inverse(), VecF(), Activation::kNone, "scm"});  // c = (I - A^T)^-1 eps
    }
    if (runtime_.actor().max_action() != 1)
      throw std::invalid_argument("RCFD actor with max_action != 1 is not a feed-forward graph of this form");
    append_mlp(runtime_.actor().mlp(), "policy", f.layers);
    if (runtime_.has_gcan())
      f.omitted =
          "the GCAN's diagnosis and repair (they keep a window of past states): the graph acts on the observation "
          "as received, as policy_node with ~repair false";
    return f;
  }
  void set_repair(bool on) override { runtime_.set_repair(on); }
  void set_stuck_after(int n) override { runtime_.set_stuck_after(n); }
  void set_latch_offsets(bool on) override { runtime_.set_latch_offsets(on); }

 private:
  RcfdRuntime runtime_;
  RuntimeState state_;
  RuntimeOutput output_;
};

}  // namespace

LoadedPolicy::LoadedPolicy(const std::string& path, const std::vector<std::string>& expected)
    : LoadedPolicy(Bundle::load(path), path, expected) {}

LoadedPolicy::LoadedPolicy(Bundle bundle, const std::string& path, const std::vector<std::string>& expected)
    : bundle_(std::move(bundle)) {
  // every refusal names the file: the bundle's own lookups (a missing tensor or metadata key) and
  // the JSON library's type errors do not
  try {
    meta_ = read_policy_meta(bundle_, path, expected);
    complete_robot_contract(meta_);
    if (meta_.kind == "rcfd")
      impl_ = std::make_unique<RcfdPolicy>(bundle_, path, expected);
    else
      impl_ = std::make_unique<ActorPolicy>(bundle_, path, meta_);
  } catch (const std::exception& e) {
    const std::string what = e.what(), ours = "model bundle " + path;
    if (what.compare(0, ours.size(), ours) == 0) throw;
    throw std::runtime_error(ours + ": " + what);
  }
}

FeedForward Policy::feed_forward() const {
  throw std::invalid_argument("policy of kind '" + meta_.kind + "' has no feed-forward form");
}

VecF FeedForward::operator()(const Eigen::Ref<const VecF>& obs) const {
  VecF x = ((obs - obs_mean).array() / obs_std.array()).matrix();
  for (const Layer& l : layers) {
    VecF y = l.weight * x;
    if (l.bias.size() > 0) y += l.bias;
    activate(y, l.activation);
    x = std::move(y);
  }
  return x.cwiseMax(-1.0f).cwiseMin(1.0f);
}

CommandSource serve_command(Policy& policy, const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> command,
                            const CommandRules& rules) {
  policy.act(obs, command);
  CommandSource src = CommandSource::kPolicy;
  const RuntimeOutput* d = policy.diagnosis();
  if (d && rules.max_repaired >= 0 && d->flagged > rules.max_repaired) {
    command.setZero();
    src = CommandSource::kTooManyRepaired;
  } else if (!command.allFinite()) {  // never send NaN
    command.setZero();
    src = CommandSource::kNonFinite;
  } else {
    command = command.cwiseMax(-1.0f).cwiseMin(1.0f);
  }
  policy.set_last_action(command);  // the diagnoser's next step expects the command actually sent
  return src;
}

}  // namespace rcfd
