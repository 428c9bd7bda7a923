// rcfd_core: policy bundles.
#include "rcfd_core/serving/policy.h"

#include "rcfd_core/rcfd/runtime.h"

#include <nlohmann/json.hpp>

namespace rcfd {

using nlohmann::json;

Bundle make_policy_bundle(const PolicyMeta& m, const ParamList& actor_params, const std::map<std::string, std::string>& extra,
                          const std::function<void(Bundle&)>& add) {
  Bundle b;
  b.put(actor_params);
  b.tensors["obs_mean"] = m.obs_mean;
  b.tensors["obs_std"] = m.obs_std;
  b.metadata = extra;
  b.metadata["rcfd.algo"] = m.algo;
  b.metadata["rcfd.env"] = m.env;
  b.metadata["rcfd.policy"] = m.kind;
  b.metadata["rcfd.obs_names"] = json(m.obs_names).dump();
  b.metadata["rcfd.act_names"] = json(m.act_names).dump();
  b.metadata["rcfd.hidden"] = json(m.hidden).dump();
  b.metadata["rcfd.producer"] = m.producer;
  if (add) add(b);
  return b;
}

void save_policy_bundle(const std::string& path, const PolicyMeta& m, const ParamList& actor_params,
                        const std::map<std::string, std::string>& extra, const std::function<void(Bundle&)>& add) {
  make_policy_bundle(m, actor_params, extra, add).save(path);
}

PolicyMeta read_policy_meta(const Bundle& bundle_, const std::string& path, const std::vector<std::string>& expected) {
  PolicyMeta meta_;
  auto parse = [&](const std::string& key) {
    try {
      return json::parse(bundle_.meta(key));
    } catch (const std::exception& e) {
      throw std::runtime_error("model bundle " + path + ": metadata '" + key + "': " + e.what());
    }
  };
  meta_.kind = bundle_.meta("rcfd.policy");
  if (meta_.kind != "deterministic_tanh" && meta_.kind != "tanh_gaussian" && meta_.kind != "rcfd")
    throw std::runtime_error("model bundle " + path + ": policy kind '" + meta_.kind +
                             "', expected deterministic_tanh, tanh_gaussian or rcfd");
  meta_.algo = bundle_.meta("rcfd.algo");
  meta_.env = bundle_.meta("rcfd.env");
  meta_.obs_names = parse("rcfd.obs_names").get<std::vector<std::string>>();
  meta_.act_names = parse("rcfd.act_names").get<std::vector<std::string>>();
  meta_.hidden = parse("rcfd.hidden").get<std::vector<int>>();
  meta_.producer = bundle_.has_meta("rcfd.producer") ? bundle_.meta("rcfd.producer") : "";
  if (!expected.empty() && expected != meta_.obs_names) {
    std::string diff;
    for (size_t i = 0; i < std::max(expected.size(), meta_.obs_names.size()); ++i) {
      const std::string a = i < expected.size() ? expected[i] : "(none)", b = i < meta_.obs_names.size() ? meta_.obs_names[i] : "(none)";
      if (a != b) diff += "\n  channel " + std::to_string(i) + ": robot has '" + a + "', model expects '" + b + "'";
    }
    throw std::runtime_error("model bundle " + path + " does not match the robot's observation channels:" + diff);
  }
  const int od = static_cast<int>(meta_.obs_names.size());
  meta_.obs_mean = bundle_.tensor("obs_mean");
  meta_.obs_std = bundle_.tensor("obs_std");
  if (meta_.obs_mean.size() != od || meta_.obs_std.size() != od)
    throw std::runtime_error("model bundle " + path + ": obs_mean/obs_std have " + std::to_string(meta_.obs_mean.size()) +
                             " values, expected " + std::to_string(od));
  if ((meta_.obs_std.array() <= 0).any()) throw std::runtime_error("model bundle " + path + ": obs_std must be positive");
  return meta_;
}

LoadedPolicy::LoadedPolicy(const std::string& path, const std::vector<std::string>& expected)
    : LoadedPolicy(Bundle::load(path), path, expected) {}

LoadedPolicy::LoadedPolicy(Bundle bundle, const std::string& path, const std::vector<std::string>& expected)
    : bundle_(std::move(bundle)) {
  meta_ = read_policy_meta(bundle_, path, expected);
  const int od = static_cast<int>(meta_.obs_names.size()), ad = static_cast<int>(meta_.act_names.size());
  if (meta_.kind == "rcfd") {
    runtime_ = std::make_shared<RcfdRuntime>(bundle_, path, expected);
    state_ = std::make_shared<RuntimeState>(runtime_->make_state());
    output_ = std::make_shared<RuntimeOutput>(runtime_->make_output());
    return;
  }
  // deterministic_tanh: a = tanh(mlp(s)); tanh_gaussian: the mlp gives (mean, log-std), a = tanh(mean)
  const bool gaussian = meta_.kind == "tanh_gaussian";
  mlp_ = Mlp("actor", MlpConfig{od, meta_.hidden, gaussian ? 2 * ad : ad, Activation::kRelu,
                                gaussian ? Activation::kNone : Activation::kTanh, false, 1});
  ParamList p;
  mlp_.collect(p);
  try {
    bundle_.get(p);
  } catch (const std::exception& e) {
    throw std::runtime_error("model bundle " + path + ": " + e.what());
  }
  norm_.resize(od);
  out_.resize(gaussian ? 2 * ad : ad);
}

void LoadedPolicy::act(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action) const {
  if (runtime_) {
    runtime_->step(*state_, obs, *output_);
    action = output_->action;
    return;
  }
  norm_ = ((obs - meta_.obs_mean).array() / meta_.obs_std.array()).matrix();
  mlp_.infer(norm_, out_);
  if (meta_.kind == "tanh_gaussian") action = out_.head(action.size()).array().tanh().matrix();
  else action = out_;
}

}  // namespace rcfd

namespace rcfd {
void LoadedPolicy::reset() const {
  if (runtime_) runtime_->reset(*state_);
}
void LoadedPolicy::set_repair(bool on) {
  if (runtime_) runtime_->set_repair(on);
}
void LoadedPolicy::set_stuck_after(int n) {
  if (runtime_) runtime_->set_stuck_after(n);
}
void LoadedPolicy::set_latch_offsets(bool on) {
  if (runtime_) runtime_->set_latch_offsets(on);
}
void LoadedPolicy::set_last_action(const Eigen::Ref<const VecF>& action) const {
  if (runtime_) runtime_->set_last_action(*state_, action);
}
}  // namespace rcfd
