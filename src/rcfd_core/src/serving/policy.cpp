// rcfd_core: policies loaded from bundles, and the command rule.
#include "rcfd_core/serving/policy.h"

#include <cmath>
#include <deque>

#include "rcfd_core/env/env.h"
#include "rcfd_core/nn/transformer.h"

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

// decision_transformer: the network over a context of the last K steps (states, the commands
// sent, returns-to-go counted down from the target by the rewards received, timesteps)
class DtPolicy : public Policy {
 public:
  DtPolicy(const Bundle& b, const std::string& path, PolicyMeta meta) {
    meta_ = std::move(meta);
    auto num = [&](const char* key) {
      const std::string& v = b.meta(key);
      try {
        size_t used = 0;
        const double x = std::stod(v, &used);
        if (used != v.size() || !std::isfinite(x)) throw std::invalid_argument(v);
        return x;
      } catch (const std::exception&) {
        throw std::runtime_error("model bundle " + path + ": metadata " + key + " is '" + v + "', expected a number");
      }
    };
    DecisionTransformerConfig c;
    c.obs_dim = static_cast<int>(meta_.obs_names.size());
    c.act_dim = static_cast<int>(meta_.act_names.size());
    const double embed = num("rcfd.dt.embed"), layers = num("rcfd.dt.layers"), heads = num("rcfd.dt.heads"),
                 context = num("rcfd.dt.context"), steps = num("rcfd.dt.max_steps");
    for (double v : {embed, layers, heads, context, steps})
      if (v < 1 || v > (1 << 24) || v != std::floor(v))
        throw std::runtime_error("model bundle " + path + ": rcfd.dt sizes must be whole numbers in [1, 2^24]");
    c.embed = static_cast<int>(embed);
    c.layers = static_cast<int>(layers);
    c.heads = static_cast<int>(heads);
    c.context = static_cast<int>(context);
    c.max_steps = static_cast<int>(steps);
    if (c.embed % c.heads != 0)
      throw std::runtime_error("model bundle " + path + ": rcfd.dt.heads does not divide rcfd.dt.embed");
    // sizes against the values held before anything is allocated with them
    if (12.0 * c.layers * c.embed * c.embed > static_cast<double>(b.num_values()))
      throw std::runtime_error("model bundle " + path + ": " + std::to_string(c.layers) + " layers of width " +
                               std::to_string(c.embed) + " need more values than the bundle's " +
                               std::to_string(b.num_values()));
    b.check_layer_sizes("model bundle " + path + ": the transformer's widths", {c.embed, 4 * int64_t{c.embed}});
    b.check_layer_sizes("model bundle " + path + ": the timestep table", {c.embed, int64_t{c.max_steps} + c.context});
    c.reward_head = b.meta("rcfd.dt.reward_head") == "true";
    c.embedding_dropout = c.residual_dropout = c.prediction_dropout = 0;
    scale_ = num("rcfd.dt.reward_scale");
    target_ = num("rcfd.dt.target_return");
    net_ = DecisionTransformerNet("dt", c);
    ParamList p;
    net_.collect(p);
    try {
      b.get(p);
    } catch (const std::exception& e) {
      throw std::runtime_error("model bundle " + path + ": " + e.what());
    }
    reset();
  }
  void reset() override {
    steps_.clear();
    rtg_ = target_ * scale_;
    t_ = 0;
  }
  void act(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action) override {
    const int K = net_.config().context, od = net_.config().obs_dim, ad = net_.config().act_dim;
    Step s;
    s.obs = ((obs - meta_.obs_mean).array() / meta_.obs_std.array()).matrix();
    s.act = VecF::Zero(ad);  // the current step's action is what is predicted (a placeholder of zeros)
    s.rtg = static_cast<float>(rtg_);
    s.t = t_++;
    steps_.push_back(std::move(s));
    while (static_cast<int>(steps_.size()) > K) steps_.pop_front();
    const int len = static_cast<int>(steps_.size());
    S_.resize(od, len);
    A_.resize(ad, len);
    G_.resize(1, len);
    T_.resize(static_cast<size_t>(len));
    for (int i = 0; i < len; ++i) {
      S_.col(i) = steps_[static_cast<size_t>(i)].obs;
      A_.col(i) = steps_[static_cast<size_t>(i)].act;
      G_(0, i) = steps_[static_cast<size_t>(i)].rtg;
      T_[static_cast<size_t>(i)] = steps_[static_cast<size_t>(i)].t;
    }
    tape_.reset();
    const auto out = net_.forward(tape_, tape_.constant(G_), tape_.constant(S_), tape_.constant(A_), T_, len);
    action = tape_.value(out.action).col(len - 1);
  }
  void set_last_action(const Eigen::Ref<const VecF>& action) override {
    if (!steps_.empty()) steps_.back().act = action;
  }
  void set_last_reward(double reward) override {
    if (std::isfinite(reward)) rtg_ -= reward * scale_;
  }
  bool needs_reward() const override { return true; }

 private:
  struct Step {
    VecF obs, act;
    float rtg = 0;
    int t = 0;
  };
  DecisionTransformerNet net_;
  TapeF tape_;
  std::deque<Step> steps_;
  MatF S_, A_, G_;
  std::vector<int> T_;
  double scale_ = 0.001, target_ = 0, rtg_ = 0;
  int t_ = 0;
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
    else if (meta_.kind == "decision_transformer")
      impl_ = std::make_unique<DtPolicy>(bundle_, path, meta_);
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
