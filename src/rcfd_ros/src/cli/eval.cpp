// rcfd eval: run a policy in the MuJoCo environment: returns and D4RL-normalised score; for an
// RCFD model with live observation corruption also how well the runtime detects it.
#include <rcfd_core/autodiff/seed.h>
#include <rcfd_core/env/env.h>
#include <rcfd_core/env/eval.h>
#include <rcfd_core/serving/policy.h>
#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <memory>

#include "common.h"

namespace rcfd_cli {
namespace {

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
    rcfd::serve_command(policy_, received_, command_, rcfd::CommandRules{a_.max_repaired});
    if (const rcfd::RuntimeOutput* ro = policy_.diagnosis()) {
      counts_.add(hit, ro->flagged > 0);
      if (!a_.trace.empty()) trace_row(x, hit, *ro);
    }
    ++counts_.steps;
    y = command_.cast<double>();
  }

  void end_episode() {
    policy_.reset();  // RCFD keeps a window of past observations per episode
    ++trace_episode_;
    trace_step_ = 0;
  }

  const rcfd::LoadedPolicy& policy() const { return policy_; }
  const DetectionCounts& counts() const { return counts_; }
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
};

void validate(const EvalArgs& a) {
  if (a.episodes <= 0) throw UserError("--episodes must be positive, got " + std::to_string(a.episodes));
  if (a.model.empty() && a.policy != "random")
    throw UserError("--policy '" + a.policy + "': expected 'random' (or pass --model)");
}

void validate_model(const EvalArgs& a) {
  if (a.obs_noise < 0 || a.obs_noise > 1) throw UserError("--obs-noise must be in [0, 1]");
  if (a.obs_noise > 0 && a.model.empty()) throw UserError("--obs-noise needs --model");
  if (!a.model.empty() && !fs::exists(a.model)) throw UserError("--model " + a.model + ": no such file");
}

// the summary lines after the returns: the trace written, the runtime's flags, the detection scores
void print_detection(const EvalArgs& a, const ModelRun* run) {
  if (!a.trace.empty()) {
    rcfd::write_file_atomic(a.trace, run ? run->trace() : std::string());  // empty without a model
    std::printf("wrote the runtime's per-step diagnosis to %s\n", a.trace.c_str());
  }
  if (!run || !run->policy().diagnosis()) return;
  const DetectionCounts& c = run->counts();
  std::printf(
      "RCFD runtime: %zu of %zu states flagged; %zu of %zu uncorrupted states flagged (false-alarm rate %.3f)\n",
      c.flagged, c.steps, c.false_alarms, c.clean, c.false_alarm_rate());
  if (a.obs_noise > 0)
    std::printf(
        "live observation corruption (rate %.2f, scale %.2f, %s): detection precision %.3f recall %.3f over %zu "
        "steps\n",
        a.obs_noise, a.obs_noise_scale, a.no_repair ? "repair off" : "repair on", c.precision(), c.recall(), c.steps);
}

json eval_json(const EvalArgs& a, const rcfd::MujocoEnv& env, const std::string& what, const rcfd::EvalResult& r,
               const ModelRun* run) {
  json j = {{"env", env.name()},
            {"policy", what},
            {"episodes", a.episodes},
            {"seed", a.seed},
            {"mean_return", r.mean_return},
            {"std_return", r.std_return},
            {"mean_normalized_score", r.mean_normalized},
            {"std_normalized_score", r.std_normalized},
            {"mean_length", r.mean_length},
            {"mujoco_warnings", r.warnings},
            {"ref_random", env.reference_scores().random},
            {"ref_expert", env.reference_scores().expert},
            {"obs_noise", a.obs_noise},
            {"obs_noise_scale", a.obs_noise_scale},
            {"repair", !a.no_repair}};
  if (run && run->policy().diagnosis()) {
    const DetectionCounts& c = run->counts();
    if (a.obs_noise > 0) j["detection"] = {{"precision", c.precision()}, {"recall", c.recall()}, {"steps", c.steps}};
    j["runtime"] = {{"flagged_steps", c.flagged},
                    {"steps", c.steps},
                    {"uncorrupted_steps", c.clean},
                    {"false_alarms", c.false_alarms},
                    {"false_alarm_rate", c.false_alarm_rate()}};
  }
  json rets = json::array(), lens = json::array();
  for (const auto& e : r.episodes) {
    rets.push_back(e.ret);
    lens.push_back(e.length);
  }
  j["returns"] = rets;
  j["lengths"] = lens;
  return j;
}

int run_eval(const EvalArgs& a) {
  validate(a);
  rcfd::MujocoEnv env(a.env);
  validate_model(a);
  std::unique_ptr<ModelRun> run;
  rcfd::PolicyFn policy;
  std::string what = a.policy;
  if (!a.model.empty()) {
    run = std::make_unique<ModelRun>(a, env);
    what = a.model + " (" + run->policy().meta().algo + ")";
    policy = [m = run.get()](const rcfd::VecD& x, rcfd::VecD& y) { m->act(x, y); };
  } else {
    policy = rcfd::random_policy(env.act_dim(), a.seed);
  }
  std::fprintf(stderr, "[eval] %s, %s policy, %d episodes, seed %llu\n", env.name().c_str(), what.c_str(), a.episodes,
               static_cast<unsigned long long>(a.seed));
  const bool tty = ::isatty(2);
  const rcfd::EvalResult r = rcfd::evaluate(env, policy, a.episodes, a.seed, [&](int done, const rcfd::EpisodeResult&) {
    if (run) run->end_episode();
    if (!tty) return;  // progress only on a terminal; logs get the summary line
    std::fprintf(stderr, "\r[eval] episode %d/%d", done, a.episodes);
    if (done == a.episodes) std::fprintf(stderr, "\n");
  });
  std::printf("%s: return %.2f +- %.2f over %d episodes (mean length %.1f), D4RL normalised score %.2f +- %.2f\n",
              env.name().c_str(), r.mean_return, r.std_return, a.episodes, r.mean_length, r.mean_normalized,
              r.std_normalized);
  if (r.warnings > 0) std::printf("MuJoCo warnings: %s\n", env.warning_summary().c_str());
  print_detection(a, run.get());
  if (a.json) std::cout << eval_json(a, env, what, r, run.get()).dump() << std::endl;
  return 0;
}

}  // namespace

void add_eval(CLI::App& app, Commands& commands) {
  auto a = std::make_shared<EvalArgs>();
  auto* cmd = app.add_subcommand("eval", "run a policy in the MuJoCo environment: returns and D4RL-normalised score");
  cmd->add_option("--env", a->env, "hopper, walker2d or halfcheetah")->required();
  cmd->add_option("--policy", a->policy, "policy to run: random")->capture_default_str();
  cmd->add_option("--model", a->model, "model bundle (.rcfd) to run instead");
  cmd->add_option("--episodes", a->episodes, "number of episodes")->capture_default_str();
  cmd->add_option("--seed", a->seed, "seed of the reset noise and of the random policy")->capture_default_str();
  cmd->add_option("--obs-noise", a->obs_noise, "live random observation corruption: probability per step")
      ->capture_default_str();
  cmd->add_option("--obs-noise-scale", a->obs_noise_scale,
                  "epsilon of that corruption, in units of the model's obs std")
      ->capture_default_str();
  cmd->add_option("--trace", a->trace,
                  "RCFD models: write the runtime's per-step diagnosis (per channel the true, received and used value, "
                  "score, threshold) to this CSV");
  cmd->add_flag("--no-repair", a->no_repair, "RCFD models: diagnose but act on the received observation");
  cmd->add_option("--max-repaired", a->max_repaired,
                  "RCFD models: more flagged channels at once gives the safe command, as policy_node's ~max_repaired "
                  "(-1: never)")
      ->capture_default_str();
  add_json_flag(cmd, a->json);
  commands.push_back({cmd, [a](const std::string&) { return run_eval(*a); }});
}

}  // namespace rcfd_cli
