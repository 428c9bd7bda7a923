// rcfd: a model bundle acting in the MuJoCo loop as policy_node serves it, with the live
// observation corruption of `rcfd eval --obs-noise` (shared by rcfd eval and rcfd render).
#pragma once

#include <rcfd_core/autodiff/seed.h>
#include <rcfd_core/env/env.h>
#include <rcfd_core/serving/policy.h>

#include <cstdio>
#include <string>

#include "common.h"

namespace rcfd_cli {

struct EvalArgs {
  std::string env, model;
  std::string policy = "random";
  int episodes = 10;
  uint64_t seed = 0;
  bool json = false;
  double obs_noise = 0, obs_noise_scale = 1.0;  // live random observation corruption
  bool no_repair = false;
  int max_repaired = -1;  // RCFD: more flagged channels -> the safe command (policy_node's ~max_repaired); -1 = never
  std::string trace;      // RCFD: per-step CSV of the runtime's diagnosis
};

// RCFD: how the runtime's flags match the live corruption
struct DetectionCounts {
  size_t tp = 0, fp = 0, fn = 0, steps = 0;
  size_t flagged = 0, clean = 0, false_alarms = 0;  // steps flagged; uncorrupted steps, of them flagged

  void add(bool hit, bool flag) {
    tp += hit && flag;
    fp += !hit && flag;
    fn += hit && !flag;
    flagged += flag;
    clean += !hit;
    false_alarms += !hit && flag;
  }
  double precision() const { return tp + fp ? double(tp) / double(tp + fp) : 0.0; }
  double recall() const { return tp + fn ? double(tp) / double(tp + fn) : 0.0; }
  // how often the runtime flags an observation nobody corrupted: the false alarms that repair acts on
  double false_alarm_rate() const { return clean ? double(false_alarms) / double(clean) : 0.0; }
};

// A model bundle acting in the loop: live corruption of what it receives, the command served as
// policy_node serves it (rcfd::serve_command), the runtime's flags counted and traced.
class ModelRun {
 public:
  ModelRun(const EvalArgs& a, const rcfd::MujocoEnv& env)
      : a_(a),
        policy_(a.model, env.obs_names()),
        noise_rng_(rcfd::derive_seed(a.seed, rcfd::SeedPurpose::kEvalObservationNoise)),
        received_(env.obs_dim()),
        command_(env.act_dim()) {
    if (a.no_repair) policy_.set_repair(false);
    if (!a.trace.empty()) start_trace();
  }

  void act(const rcfd::VecD& x, rcfd::VecD& y) {
    received_ = x.cast<float>();
    const bool hit = corrupt(received_);
    last_hit_ = hit;
    rcfd::serve_command(policy_, received_, command_, rcfd::CommandRules{a_.max_repaired});
    if (const rcfd::RuntimeOutput* ro = policy_.diagnosis()) {
      counts_.add(hit, ro->flagged > 0);
      if (!a_.trace.empty()) trace_row(x, hit, *ro);
    }
    ++counts_.steps;
    y = command_.cast<double>();
  }

  /// the reward of the last step (a DT/RDT policy counts its return-to-go down with it)
  void reward(double r) { policy_.set_last_reward(r); }

  void end_episode() {
    policy_.reset();  // RCFD keeps a window of past observations per episode
    ++trace_episode_;
    trace_step_ = 0;
  }

  const rcfd::LoadedPolicy& policy() const { return policy_; }
  const DetectionCounts& counts() const { return counts_; }
  /// whether the live corruption hit the observation of the last act()
  bool last_hit() const { return last_hit_; }
  const std::string& trace() const { return trace_; }

 private:
  // --trace: one row per step (episode, step, corrupted, flagged count, action, then per channel
  // the true value, the value received, the value acted on, its score and threshold)
  void start_trace() {
    if (!policy_.diagnosis())
      throw UserError("--trace " + a_.trace + ": needs an RCFD model, " + a_.model + " is " + policy_.meta().kind);
    trace_ = "episode,step,corrupted,flagged";
    for (const auto& n : policy_.meta().act_names) trace_ += ",action:" + n;
    for (const auto& n : policy_.meta().obs_names)
      trace_ += ",true:" + n + ",received:" + n + ",used:" + n + ",score:" + n + ",threshold:" + n;
    trace_ += "\n";
  }

  // live corruption: with probability obs_noise, every channel + U[-eps, eps] std (the paper's
  // random observation attack, std from the model's normalisation)
  bool corrupt(rcfd::VecF& obs) {
    if (!(a_.obs_noise > 0 && noise_rng_.uniform() < a_.obs_noise)) return false;
    for (Eigen::Index j = 0; j < obs.size(); ++j)
      obs(j) +=
          static_cast<float>(noise_rng_.uniform(-a_.obs_noise_scale, a_.obs_noise_scale)) * policy_.meta().obs_std(j);
    return true;
  }

  void trace_row(const rcfd::VecD& truth, bool hit, const rcfd::RuntimeOutput& ro) {
    char buf[64];
    trace_ += std::to_string(trace_episode_) + "," + std::to_string(trace_step_++) + "," + (hit ? "1" : "0") + "," +
              std::to_string(ro.flagged);
    for (Eigen::Index j = 0; j < command_.size(); ++j) {
      std::snprintf(buf, sizeof buf, ",%.6g", command_(j));
      trace_ += buf;
    }
    for (Eigen::Index j = 0; j < received_.size(); ++j) {
      // the runtime's output is what the policy acted on (with repair off: the value received, a
      // missing one still filled in)
      std::snprintf(buf, sizeof buf, ",%.6g,%.6g,%.6g,%.4g,%.4g", truth(j), received_(j), ro.repaired(j), ro.scores(j),
                    ro.thresholds(j));
      trace_ += buf;
    }
    trace_ += "\n";
  }

  const EvalArgs& a_;
  rcfd::LoadedPolicy policy_;
  rcfd::Rng noise_rng_;
  rcfd::VecF received_, command_;
  DetectionCounts counts_;
  std::string trace_;
  int trace_episode_ = 0, trace_step_ = 0;
  bool last_hit_ = false;
};

}  // namespace rcfd_cli
