// rcfd_core: serving a trained policy: a bundle becomes a Policy, and one rule turns the policy's
// output into the command that is sent (used by policy_node, `rcfd eval` and training's
// evaluation alike).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "rcfd_core/data/policy_bundle.h"
#include "rcfd_core/nn/layers.h"
#include "rcfd_core/rcfd/runtime.h"

namespace rcfd {

/// A policy's deterministic action as a feed-forward graph, what an export writes: the input
/// normalised as (obs - obs_mean) / obs_std, then each layer y = act(W x + b) in order, then the
/// command rule's clip to [-1, 1]. For an RCFD policy: the encoder's causal head, the SCM's
/// inverse and the actor, acting on the observation as received (the GCAN's diagnosis and repair
/// keep a window of past states and are not part of it).
struct FeedForward {
  struct Layer {
    MatF weight;  // out x in
    VecF bias;    // out (empty: none)
    Activation activation = Activation::kNone;
    std::string name;
  };
  VecF obs_mean, obs_std;
  std::vector<Layer> layers;
  /// what the graph leaves out of the served policy (empty: nothing)
  std::string omitted;
  /// evaluates the graph on one observation (the reference for exports)
  VecF operator()(const Eigen::Ref<const VecF>& obs) const;
};

/// A deployable policy. act() takes a raw observation (the policy normalises it itself); a policy
/// may keep a window of past observations (RCFD) or a context of past steps (DT, RDT), so
/// reset() starts an episode, set_last_action() tells it the command actually sent and
/// set_last_reward() the reward that command earned (a return-conditioned policy counts its
/// return-to-go down by it; others ignore it).
class Policy {
 public:
  virtual ~Policy() = default;
  virtual void act(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action) = 0;
  virtual void reset() {}
  virtual void set_last_action(const Eigen::Ref<const VecF>& action) {}
  virtual void set_last_reward(double reward) {}
  /// DT, RDT: whether the policy needs set_last_reward() after every step
  virtual bool needs_reward() const { return false; }
  /// RCFD: the runtime's diagnosis of the last act() (null for other policies)
  virtual const RuntimeOutput* diagnosis() const { return nullptr; }
  virtual const RcfdRuntime* runtime() const { return nullptr; }
  /// RCFD: act on repaired (true, default) or received observations (diagnosis either way)
  virtual void set_repair(bool on) {}
  /// RCFD: see RcfdRuntime::set_stuck_after
  virtual void set_stuck_after(int n) {}
  /// RCFD: see RcfdRuntime::set_latch_offsets
  virtual void set_latch_offsets(bool on) {}
  /// the deterministic action as a feed-forward graph (see FeedForward); throws for a policy that
  /// has none
  virtual FeedForward feed_forward() const;
  const PolicyMeta& meta() const { return meta_; }

 protected:
  PolicyMeta meta_;
};

/// A policy loaded from a bundle (any kind: deterministic_tanh, tanh_gaussian acting with
/// tanh(mean), rcfd acting through its runtime, decision_transformer acting on its context). Refuses a bundle whose
/// observation channels differ from `expected_obs_names` (when given) with a message listing the mismatch.
class LoadedPolicy : public Policy {
 public:
  explicit LoadedPolicy(const std::string& path, const std::vector<std::string>& expected_obs_names = {});
  /// The same from a bundle in memory; `name` stands for the path in error messages.
  LoadedPolicy(Bundle bundle, const std::string& name, const std::vector<std::string>& expected_obs_names = {});
  void act(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action) override { impl_->act(obs, action); }
  void reset() override { impl_->reset(); }
  void set_last_action(const Eigen::Ref<const VecF>& action) override { impl_->set_last_action(action); }
  void set_last_reward(double reward) override { impl_->set_last_reward(reward); }
  bool needs_reward() const override { return impl_->needs_reward(); }
  const RuntimeOutput* diagnosis() const override { return impl_->diagnosis(); }
  const RcfdRuntime* runtime() const override { return impl_->runtime(); }
  void set_repair(bool on) override { impl_->set_repair(on); }
  void set_stuck_after(int n) override { impl_->set_stuck_after(n); }
  void set_latch_offsets(bool on) override { impl_->set_latch_offsets(on); }
  FeedForward feed_forward() const override { return impl_->feed_forward(); }
  const Bundle& bundle() const { return bundle_; }

 private:
  Bundle bundle_;
  std::unique_ptr<Policy> impl_;
};

/// The rule for what is sent: `max_repaired` (-1: never) is the number of channels an RCFD
/// policy may repair at once before the safe command (zero) is sent instead.
struct CommandRules {
  int max_repaired = -1;
};

enum class CommandSource {
  kPolicy,           // the policy's action, clipped to [-1, 1]
  kTooManyRepaired,  // the safe command: more than max_repaired channels flagged
  kNonFinite,        // the safe command: the policy produced NaN or Inf
};

/// Acts on `obs` and writes the command to send into `command` (act_dim values in [-1, 1],
/// never NaN), then tells the policy what was sent. Allocation-free.
CommandSource serve_command(Policy& policy, const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> command,
                            const CommandRules& rules = {});

}  // namespace rcfd
