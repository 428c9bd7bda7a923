// rcfd collect: train online SAC and write every transition it saw to a bag (medium-replay).
#include <rcfd_core/data/policy_bundle.h>
#include <rcfd_core/env/env.h>
#include <rcfd_core/pipeline/collect.h>
#include <rcfd_ros/bag_io.h>
#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <memory>

#include "common.h"

namespace rcfd_cli {
namespace {

struct CollectArgs {
  rcfd::CollectConfig cfg;
  std::string out, policy_out, compression = "lz4";
  bool json = false;
};

// the final SAC policy as a model bundle (acts with tanh(mean), raw observations)
void save_sac_policy(const std::string& path, const CollectArgs& a, const rcfd::MujocoEnv& env,
                     const rcfd::CollectResult& res, const std::string& cmdline) {
  rcfd::PolicyMeta pm;
  pm.algo = "sac";
  pm.kind = "tanh_gaussian";
  pm.env = env.name();
  pm.obs_names = env.obs_names();
  pm.act_names = env.act_names();
  pm.hidden = a.cfg.sac.hidden;
  pm.obs_mean = rcfd::VecF::Zero(env.obs_dim());
  pm.obs_std = rcfd::VecF::Ones(env.obs_dim());
  pm.producer = cmdline;
  rcfd::save_policy_bundle(path, pm, res.agent->actor_params(),
                           {{"rcfd.final_eval_return", std::to_string(res.final_eval_return)}});
}

int run_collect(const CollectArgs& a, const std::string& cmdline) {
  if (a.out.empty()) throw UserError("--out is required");
  require_out_dir(a.out);
  rcfd::MujocoEnv probe(a.cfg.env);  // validates --env
  const std::string policy_out =
      a.policy_out.empty() ? (fs::path(a.out).replace_extension(".sac.rcfd").string()) : a.policy_out;
  std::fprintf(stderr,
               "[collect] SAC on %s until evaluation return %.1f or %lld steps, %g update(s) per step, seed %llu -> "
               "%s\n",
               probe.name().c_str(), a.cfg.until_return, static_cast<long long>(a.cfg.max_steps),
               a.cfg.updates_per_step, static_cast<unsigned long long>(a.cfg.seed), a.out.c_str());
  const bool tty = ::isatty(2);
  rcfd::CollectConfig cfg = a.cfg;
  cfg.stop = &g_stop;
  auto res = rcfd::collect_sac(cfg, [&](const rcfd::CollectProgress& p) {
    const double eta = p.steps_per_s > 0 ? (p.max_steps - p.step) / p.steps_per_s : 0;
    std::fprintf(
        stderr,
        "%s[collect] step %lld/%lld | episodes %zu | last-10 return %.1f | eval %.1f | q loss %.3g, alpha %.3g, "
        "entropy %.2f | %.0f steps/s | ETA %s%s",
        tty ? "\r" : "", static_cast<long long>(p.step), static_cast<long long>(p.max_steps), p.episodes,
        p.recent_return, p.last_eval, p.losses.q, p.alpha, p.losses.entropy, p.steps_per_s, fmt_duration(eta).c_str(),
        tty ? "   " : "\n");
  });
  if (tty) std::fprintf(stderr, "\n");
  if (res.interrupted)
    std::fprintf(stderr, "[collect] interrupted at step %lld: writing what was collected\n",
                 static_cast<long long>(res.steps));
  rcfd::Dataset& D = res.data;
  D.info.producer = cmdline;
  rcfd_ros::write_transition_bag(a.out, D, probe.dt(), a.compression);
  save_sac_policy(policy_out, a, probe, res, cmdline);
  std::printf("collected %lld transitions in %zu episodes (%.0f s); final evaluation return %.1f (normalised %.1f)%s\n",
              static_cast<long long>(D.size()), D.num_episodes(), res.seconds, res.final_eval_return,
              probe.normalized_score(res.final_eval_return), res.reached ? "" : " (target not reached)");
  std::printf("wrote %s and %s\n", a.out.c_str(), policy_out.c_str());
  if (a.json) {
    json j = {{"env", probe.name()},
              {"out", a.out},
              {"policy_out", policy_out},
              {"transitions", D.size()},
              {"episodes", D.num_episodes()},
              {"steps", res.steps},
              {"updates", res.updates},
              {"updates_per_step", a.cfg.updates_per_step},
              {"seconds", res.seconds},
              {"final_eval_return", res.final_eval_return},
              {"final_eval_normalized", probe.normalized_score(res.final_eval_return)},
              {"reached", res.reached},
              {"mujoco_warnings", res.mujoco_warnings},
              {"seed", a.cfg.seed}};
    std::cout << j.dump() << std::endl;
  }
  return 0;
}

}  // namespace

void add_collect(CLI::App& app, Commands& commands) {
  auto a = std::make_shared<CollectArgs>();
  rcfd::CollectConfig& c = a->cfg;
  auto* cmd =
      app.add_subcommand("collect", "train online SAC and write every transition it saw to a bag (medium-replay)");
  cmd->add_option("--env", c.env,
                  "a built-in robot (hopper, walker2d, halfcheetah) or a robot spec file (docs/robot_spec.md)")
      ->required();
  cmd->add_option("--until-return", c.until_return, "stop when the deterministic evaluation return reaches this")
      ->capture_default_str();
  cmd->add_option("--max-steps", c.max_steps, "environment steps at most")->capture_default_str();
  cmd->add_option("--start-steps", c.start_steps, "uniform random actions first")->capture_default_str();
  cmd->add_option("--updates-per-step", c.updates_per_step,
                  "SAC gradient steps per environment step (a fraction accumulates: 0.5 = every other step)")
      ->capture_default_str();
  cmd->add_option("--lr", c.sac.lr, "SAC's Adam learning rate (actor; critics and temperature unless set)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--critic-lr", c.sac.critic_lr, "the critics' learning rate (0: --lr)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--alpha-lr", c.sac.alpha_lr, "the temperature's learning rate (0: --lr)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--eval-every", c.eval_every, "steps between evaluations")->capture_default_str();
  cmd->add_option("--eval-episodes", c.eval_episodes, "episodes per evaluation")->capture_default_str();
  cmd->add_option("--seed", c.seed, "seed of the whole run")->capture_default_str();
  cmd->add_option("--out", a->out, "output bag")->required();
  cmd->add_option("--policy-out", a->policy_out, "final SAC policy bundle (default: <out>.sac.rcfd)");
  cmd->add_option("--compression", a->compression, "bag compression: none, lz4, bz2")->capture_default_str();
  add_json_flag(cmd, a->json);
  commands.push_back({cmd, [a](const std::string& cmdline) { return run_collect(*a, cmdline); }});
}

}  // namespace rcfd_cli
