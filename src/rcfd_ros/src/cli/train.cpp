// rcfd train: train an offline RL algorithm from transition bags.
#include <rcfd_core/autodiff/gemm.h>
#include <rcfd_core/pipeline/registry.h>
#include <rcfd_core/pipeline/train.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>

#include "common.h"

namespace rcfd_cli {
namespace {

struct TrainArgs {
  std::string algo, config, out, run_dir;
  std::string matmul = "fp32";
  std::vector<std::string> bags;
  int64_t steps = 100000, eval_every = -1;
  int eval_episodes = -1;
  uint64_t seed = 0;
  bool resume = false, json = false;
};

void validate(const TrainArgs& a) {
  if (a.bags.empty()) throw UserError("--bag is required (one or more transition bags)");
  if (!fs::exists(a.config)) throw UserError("--config " + a.config + ": no such file");
  if (a.steps <= 0) throw UserError("--steps must be positive");
  for (const auto& b : a.bags)
    if (!fs::exists(b)) throw UserError("--bag " + b + ": no such file");
  require_out_dir(a.out);
}

// --matmul: parsed, checked against the CPU and set for the whole run
void set_matmul(const std::string& name) {
  rcfd::MatmulPrecision matmul;
  try {
    matmul = rcfd::parse_matmul_precision(name);
  } catch (const std::invalid_argument& e) {
    throw UserError(std::string("--matmul: ") + e.what());
  }
  if (matmul == rcfd::MatmulPrecision::kBf16 && rcfd::bf16_kernel() == rcfd::Bf16Kernel::kNone)
    throw UserError(
        "--matmul bf16: this CPU or kernel offers neither the AMX-BF16 tile unit nor AVX512-BF16 (use --matmul fp32)");
  rcfd::set_matmul_precision(matmul);
}

rcfd::TrainOptions train_options(const TrainArgs& a) {
  rcfd::TrainOptions opt = rcfd::load_train_options(a.config, a.algo);
  opt.steps = a.steps;
  opt.seed = a.seed;
  opt.resume = a.resume;
  if (a.eval_every >= 0) opt.eval_every = a.eval_every;
  if (a.eval_episodes > 0) opt.eval_episodes = a.eval_episodes;
  opt.run_dir = a.run_dir.empty() ? (fs::path("runs") / fs::path(a.out).stem()).string() : a.run_dir;
  opt.stop = &g_stop;
  return opt;
}

// all bags, read and validated before training starts, as one dataset (episodes renumbered, the
// CorruptionRecords' indices shifted into `truth`)
rcfd::Dataset read_training_data(const std::vector<std::string>& bags, std::vector<rcfd::CorruptionEntry>& truth) {
  rcfd::Dataset data;
  for (const auto& path : bags) {
    std::vector<rcfd::CorruptionEntry> recs;
    rcfd::Dataset d = read_valid_bag(path, &recs);
    for (auto& r : recs) {
      r.index += static_cast<uint32_t>(data.size());
      truth.push_back(std::move(r));
    }
    if (data.size() == 0) {
      data = std::move(d);
      continue;
    }
    if (d.info.env != data.info.env || d.info.observation_names != data.info.observation_names)
      throw UserError(path + ": environment or observation channels differ from " + bags[0]);
    const uint32_t ep0 = data.episode.back() + 1;
    for (Eigen::Index i = 0; i < d.size(); ++i) {
      const auto k = static_cast<size_t>(i);
      data.push(d.obs.col(i), d.act.col(i), d.rew(0, i), d.next_obs.col(i), d.terminal[k], d.timeout[k],
                ep0 + d.episode[k], d.step[k]);
    }
    data.shrink();
  }
  return data;
}

// the progress line: losses, last evaluation, speed, ETA (rewritten in place on a terminal)
void print_progress(const rcfd::TrainProgress& p, bool tty) {
  std::string losses;
  char buf[64];
  for (const auto& [k, v] : p.losses) {
    std::snprintf(buf, sizeof buf, " %s %.4g", k.c_str(), v);
    losses += buf;
  }
  const double eta = p.steps_per_s > 0 ? (p.steps - p.step) / p.steps_per_s : 0;
  std::fprintf(stderr, "%s[train] step %lld/%lld |%s | eval %.1f | %.0f steps/s | ETA %s%s", tty ? "\r" : "",
               static_cast<long long>(p.step), static_cast<long long>(p.steps), losses.c_str(), p.last_eval_normalized,
               p.steps_per_s, fmt_duration(eta).c_str(), tty ? "   " : "\n");
}

json train_json(const TrainArgs& a, const rcfd::TrainOptions& opt, const rcfd::TrainResult& r,
                Eigen::Index transitions) {
  json j = {{"algo", a.algo},
            {"out", a.out},
            {"run_dir", opt.run_dir},
            {"steps", r.steps},
            {"seconds", r.seconds},
            {"steps_per_s", r.steps_per_s},
            {"final_return", r.final_return},
            {"final_normalized", r.final_normalized},
            {"resumed_from", r.resumed_from},
            {"transitions", transitions},
            {"seed", a.seed},
            {"matmul", a.matmul},
            {"matmul_kernel", rcfd::matmul_kernel_name()}};
  for (const auto& [st, sc] : r.eval_curve) j["eval_curve"].push_back({st, sc});
  if (!std::isnan(r.final_unrepaired_normalized)) j["final_unrepaired_normalized"] = r.final_unrepaired_normalized;
  if (!r.report_json.empty()) {
    const json report = json::parse(r.report_json);  // kept: items() refers to it
    for (const auto& el : report.items()) j[el.key()] = el.value();
  }
  if (!r.repair_json.empty()) {
    j["repair"] = json::parse(r.repair_json);
    j["gcan"] = {{"steps", r.gcan.steps},
                 {"seconds", r.gcan.seconds},
                 {"final_loss", r.gcan.final_loss},
                 {"final_pred_loss", r.gcan.final_pred_loss},
                 {"dag", r.gcan.dag},
                 {"calibration_samples", r.gcan.calibration_samples},
                 {"calibration_clean", r.gcan.calibration_clean},
                 {"train_certified", r.gcan.train_certified},
                 {"action_check_r2", r.gcan.action_check_r2}};
  }
  return j;
}

int run_train(const TrainArgs& a, const std::string& cmdline) {
  validate(a);
  set_matmul(a.matmul);
  rcfd::TrainOptions opt = train_options(a);
  std::vector<rcfd::CorruptionEntry> truth;
  const rcfd::Dataset data = read_training_data(a.bags, truth);
  std::fprintf(stderr, "[train] %s on %lld transitions (%s), %lld steps, seed %llu, %s products, run folder %s%s\n",
               a.algo.c_str(), static_cast<long long>(data.size()), data.info.env.c_str(),
               static_cast<long long>(a.steps), static_cast<unsigned long long>(a.seed),
               rcfd::matmul_kernel_description().c_str(), opt.run_dir.c_str(), a.resume ? " (resume)" : "");
  const bool tty = ::isatty(2);
  // CorruptionRecords score the offline repair (rcfd) and the correction (rdt), and pick RIQL's
  // per-corruption setting (riql.per_corruption); nothing learns from them
  if (!truth.empty()) opt.truth = &truth;
  opt.message = [](const std::string& m) { std::fprintf(stderr, "[train] %s\n", m.c_str()); };
  const rcfd::TrainResult r =
      rcfd::train_offline(data, opt, a.out, cmdline, [tty](const rcfd::TrainProgress& p) { print_progress(p, tty); });
  if (tty) std::fprintf(stderr, "\n");
  if (r.interrupted) {
    std::printf("interrupted at step %lld: checkpoint in %s; continue with the same command and --resume\n",
                static_cast<long long>(r.steps), opt.run_dir.c_str());
    return 130;
  }
  std::printf("trained %s for %lld steps in %.0f s (%.0f steps/s); final evaluation return %.1f, normalised %.1f\n",
              a.algo.c_str(), static_cast<long long>(r.steps), r.seconds, r.steps_per_s, r.final_return,
              r.final_normalized);
  if (!std::isnan(r.final_unrepaired_normalized))
    std::printf("  (RCFD as served, with the runtime's repair; with repair off: normalised %.1f)\n",
                r.final_unrepaired_normalized);
  std::printf("wrote %s; run folder %s\n", a.out.c_str(), opt.run_dir.c_str());
  if (a.json) std::cout << train_json(a, opt, r, data.size()).dump() << std::endl;
  return 0;
}

}  // namespace

void add_train(CLI::App& app, Commands& commands) {
  auto a = std::make_shared<TrainArgs>();
  auto* cmd = app.add_subcommand("train", "train an offline RL algorithm from transition bags");
  std::string names;
  for (const auto& n : rcfd::algorithm_names()) names += (names.empty() ? "" : ", ") + n;
  cmd->add_option("--algo", a->algo, "the algorithm: " + names)->required();
  cmd->add_option("--bag", a->bags, "transition bag (repeatable)")->required();
  cmd->add_option("--config", a->config, "per-robot YAML, e.g. config/hopper.yaml")->required();
  cmd->add_option("--steps", a->steps, "gradient steps")->capture_default_str();
  cmd->add_option("--seed", a->seed, "seed of the whole run")->capture_default_str();
  cmd->add_option("--out", a->out, "model bundle to write")->required();
  cmd->add_option("--run-dir", a->run_dir, "run folder (default runs/<out name>)");
  cmd->add_option("--eval-every", a->eval_every, "steps between evaluations (default from the config)");
  cmd->add_option("--eval-episodes", a->eval_episodes, "episodes per evaluation (default from the config)");
  cmd->add_flag("--resume", a->resume, "continue from the run folder's checkpoint");
  cmd->add_option("--matmul", a->matmul,
                  "precision of the large matrix products: fp32, or bf16 on the CPU's bf16 kernel (AMX or AVX512-BF16; "
                  "float32 sums; "
                  "checkpoints record it and --resume must use the same)")
      ->capture_default_str();
  add_json_flag(cmd, a->json);
  commands.push_back({cmd, [a](const std::string& cmdline) { return run_train(*a, cmdline); }});
}

}  // namespace rcfd_cli
