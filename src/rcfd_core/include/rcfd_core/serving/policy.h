// rcfd_core: deployable policies in model bundles: weights, channel names, normalisation.
#pragma once

#include "rcfd_core/data/bundle.h"
#include "rcfd_core/algorithms/offline.h"

#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace rcfd {

struct PolicyMeta {
  std::string algo, env;
  std::string kind = "deterministic_tanh";  // "tanh_gaussian" (SAC, EDAC: acts with tanh(mean)), or "rcfd"
  std::vector<std::string> obs_names, act_names;
  std::vector<int> hidden;
  VecF obs_mean, obs_std;  // the policy sees (obs - mean) / std
  std::string producer;
};

/// The bundle of an actor with its normalisation and channel names (and extra metadata/tensors).
Bundle make_policy_bundle(const PolicyMeta& meta, const ParamList& actor_params,
                          const std::map<std::string, std::string>& extra = {},
                          const std::function<void(Bundle&)>& add = {});

/// Writes make_policy_bundle(...) to path (atomic).
void save_policy_bundle(const std::string& path, const PolicyMeta& meta, const ParamList& actor_params,
                        const std::map<std::string, std::string>& extra = {},
                        const std::function<void(Bundle&)>& add = {});

/// Reads and checks the policy metadata of a bundle (kind, env, channel names, normalisation).
PolicyMeta read_policy_meta(const Bundle& b, const std::string& path, const std::vector<std::string>& expected_obs_names);

class RcfdRuntime;
struct RuntimeState;
struct RuntimeOutput;

/// A policy loaded from a bundle, acting deterministically; act() takes raw observations. An RCFD
/// bundle acts through its runtime (diagnosis, repair, causal features), keeping a window of past
/// observations: call reset() at the start of each episode.
class LoadedPolicy {
 public:
  /// Loads and validates; refuses a bundle whose observation channels differ from
  /// `expected_obs_names` (when given) with a message listing the mismatch.
  explicit LoadedPolicy(const std::string& path, const std::vector<std::string>& expected_obs_names = {});
  /// The same from a bundle in memory; `name` stands for the path in error messages.
  LoadedPolicy(Bundle bundle, const std::string& name, const std::vector<std::string>& expected_obs_names = {});
  void act(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action) const;
  void reset() const;
  /// RCFD: the command actually sent after act() (e.g. a clipped or safe one); no-op otherwise
  void set_last_action(const Eigen::Ref<const VecF>& action) const;
  /// the RCFD runtime's output for the last act() (null for other bundles)
  const RuntimeOutput* rcfd_output() const { return output_.get(); }
  const RcfdRuntime* rcfd_runtime() const { return runtime_.get(); }
  /// RCFD: act on repaired (true, default) or received observations (diagnosis either way)
  void set_repair(bool on);
  /// RCFD: see RcfdRuntime::set_stuck_after
  void set_stuck_after(int n);
  /// RCFD: see RcfdRuntime::set_latch_offsets
  void set_latch_offsets(bool on);
  const PolicyMeta& meta() const { return meta_; }
  const Bundle& bundle() const { return bundle_; }

 private:
  PolicyMeta meta_;
  Bundle bundle_;
  Mlp mlp_;
  mutable VecF norm_, out_;
  std::shared_ptr<RcfdRuntime> runtime_;
  std::shared_ptr<RuntimeState> state_;
  std::shared_ptr<RuntimeOutput> output_;
};

}  // namespace rcfd
