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
#include "model_run.h"

namespace rcfd_cli {
namespace {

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
  const rcfd::EvalResult r = rcfd::evaluate(
      env, policy, a.episodes, a.seed,
      [&](int done, const rcfd::EpisodeResult&) {
        if (run) run->end_episode();
        if (!tty) return;  // progress only on a terminal; logs get the summary line
        std::fprintf(stderr, "\r[eval] episode %d/%d", done, a.episodes);
        if (done == a.episodes) std::fprintf(stderr, "\n");
      },
      [&](double reward) {
        if (run) run->reward(reward);
      });
  // the built-in robots' references are D4RL's; another robot's are its spec's (or none)
  const char* score = rcfd::is_builtin_robot(env.name()) ? "D4RL normalised score"
                      : env.spec().has_reference         ? "normalised score"
                                                         : "normalised score (no reference scores: the return)";
  std::printf("%s: return %.2f +- %.2f over %d episodes (mean length %.1f), %s %.2f +- %.2f\n", env.name().c_str(),
              r.mean_return, r.std_return, a.episodes, r.mean_length, score, r.mean_normalized, r.std_normalized);
  if (r.warnings > 0) std::printf("MuJoCo warnings: %s\n", env.warning_summary().c_str());
  print_detection(a, run.get());
  if (a.json) std::cout << eval_json(a, env, what, r, run.get()).dump() << std::endl;
  return 0;
}

}  // namespace

void add_eval(CLI::App& app, Commands& commands) {
  auto a = std::make_shared<EvalArgs>();
  auto* cmd = app.add_subcommand("eval", "run a policy in the MuJoCo environment: returns and D4RL-normalised score");
  cmd->add_option("--env", a->env,
                  "a built-in robot (hopper, walker2d, halfcheetah) or a robot spec file (docs/robot_spec.md)")
      ->required();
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
