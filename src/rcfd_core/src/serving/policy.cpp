// rcfd_core: policies loaded from bundles, and the command rule.
#include "rcfd_core/serving/policy.h"

namespace rcfd {

namespace {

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
