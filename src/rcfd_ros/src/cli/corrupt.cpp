// rcfd corrupt: apply the paper's random or adversarial corruption to a transition bag.
#include <rcfd_core/algorithms/edac.h>
#include <rcfd_core/data/corrupt.h>
#include <rcfd_core/env/env.h>
#include <rcfd_core/pipeline/train.h>
#include <rcfd_ros/bag_io.h>
#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <memory>

#include "common.h"

namespace rcfd_cli {
namespace {

struct CorruptArgs {
  std::string in, out, elements, mode = "random", protocol = "riql", attacker, config;
  double rate = 0.3, scale = 1.0;
  uint64_t seed = 0;
  int64_t attacker_steps = 20000;
  int pgd_iterations = 100;
  bool json = false;
};

rcfd::CorruptionOptions corruption_options(const CorruptArgs& a) {
  if (!fs::exists(a.in)) throw UserError("--in " + a.in + ": no such file");
  if (a.mode != "random" && a.mode != "adversarial")
    throw UserError("--mode '" + a.mode + "': expected random or adversarial");
  if (!(a.rate >= 0 && a.rate <= 1)) throw UserError("--rate must be in [0, 1]");
  if (!(a.scale >= 0)) throw UserError("--scale must be >= 0");
  rcfd::CorruptionOptions opt;
  try {  // the shared parsers name the value; the command line names its option
    opt.elements = rcfd::parse_elements(a.elements);
    opt.protocol = rcfd::parse_protocol(a.protocol);
  } catch (const std::invalid_argument& e) {
    throw UserError(std::string("--") + e.what());
  }
  opt.adversarial = a.mode == "adversarial";
  opt.rate = a.rate;
  opt.scale = a.scale;
  opt.seed = a.seed;
  opt.pgd_iterations = a.pgd_iterations;
  return opt;
}

// trains an EDAC attacker on the clean log and caches it at `path`
void train_attacker(const CorruptArgs& a, const rcfd::Dataset& clean, const std::string& path,
                    const std::string& cmdline) {
  const std::string cfg = a.config.empty() ? "config/" + clean.info.env + ".yaml" : a.config;
  if (!fs::exists(cfg))
    throw UserError("no attacker: pass --attacker, or --config for training one (" + cfg + " not found)");
  rcfd::TrainOptions to = rcfd::load_train_options(cfg, "edac");
  // RIQL's attacker whatever the EDAC baseline's settings (its EDAC.py): 10 critics, eta 1,
  // 3 x 256, Adam 3e-4, gamma 0.99, tau 0.005, batch 256, raw observations and rewards; the
  // config gives only the robot
  to.edac = rcfd::EdacConfig{};
  to.edac.hidden = {256, 256, 256};
  to.batch = 256;
  to.normalize_obs = false;
  to.normalize_reward = false;
  to.steps = a.attacker_steps;
  to.seed = 0;
  to.eval_every = 0;
  to.run_dir = path + ".run";
  std::fprintf(stderr, "[corrupt] training the EDAC attacker on %s (%lld steps) -> %s\n", a.in.c_str(),
               static_cast<long long>(to.steps), path.c_str());
  const bool tty = ::isatty(2);
  rcfd::train_offline(clean, to, path, cmdline + " (attacker)", [&](const rcfd::TrainProgress& p) {
    std::fprintf(stderr, "%s[corrupt] attacker step %lld/%lld | %.0f steps/s%s", tty ? "\r" : "",
                 static_cast<long long>(p.step), static_cast<long long>(p.steps), p.steps_per_s, tty ? "   " : "\n");
  });
  if (tty) std::fprintf(stderr, "\n");
}

// per element: how many transitions were corrupted, by how much, and (adversarial) the attacker's Q
void report(const rcfd::CorruptionResult& r, bool adversarial, json& j) {
  for (const auto& s : r.summary) {
    std::printf("%s: %zu transitions corrupted", s.element.c_str(), s.corrupted);
    if (s.element != "rew") std::printf(", mean |delta| %.3f std", s.mean_abs_delta_std);
    if (s.twins > 0) std::printf(", %zu copies in the neighbouring transition with them", s.twins);
    if (adversarial && s.element != "rew") std::printf(", attacker mean Q %.2f -> %.2f", s.q_before, s.q_after);
    std::printf("\n");
    j["elements"][s.element] = {
        {"corrupted", s.corrupted}, {"twins", s.twins}, {"mean_abs_delta_std", s.mean_abs_delta_std}};
    if (adversarial && s.element != "rew") {
      j["elements"][s.element]["q_before"] = s.q_before;
      j["elements"][s.element]["q_after"] = s.q_after;
    }
  }
}

int run_corrupt(const CorruptArgs& a, const std::string& cmdline) {
  const rcfd::CorruptionOptions opt = corruption_options(a);
  std::vector<rcfd::CorruptionEntry> existing;
  double bag_dt = 0;
  const rcfd::Dataset clean = read_valid_bag(a.in, &existing, &bag_dt);
  if (!existing.empty())
    throw UserError(a.in + ": already corrupted (" + std::to_string(existing.size()) +
                    " CorruptionRecords); start from a clean log");
  std::unique_ptr<rcfd::Edac> attacker;
  bool needs_attacker = false;
  for (auto e : opt.elements) needs_attacker |= opt.adversarial && e != rcfd::CorruptElement::kRew;
  std::string attacker_path = a.attacker;
  if (needs_attacker) {
    // the attacker at --attacker, else next to the input; trained there if missing
    if (attacker_path.empty()) attacker_path = fs::path(a.in).replace_extension(".edac.rcfd").string();
    if (!fs::exists(attacker_path)) train_attacker(a, clean, attacker_path, cmdline);
    attacker = rcfd::load_edac(attacker_path);
  }
  std::fprintf(stderr, "[corrupt] %s %s corruption of %s (%s protocol), rate %.2f, scale %.2f, seed %llu\n",
               a.mode.c_str(), a.elements.c_str(), a.in.c_str(), a.protocol.c_str(), a.rate, a.scale,
               static_cast<unsigned long long>(a.seed));
  rcfd::CorruptionResult r = rcfd::corrupt_dataset(clean, opt, attacker.get());
  r.data.info.producer = clean.info.producer + " | " + cmdline;
  rcfd_ros::write_transition_bag(a.out, r.data, control_period(clean, bag_dt, a.in), "bz2", &r.records);
  json j = {{"in", a.in},       {"out", a.out},           {"transitions", clean.size()},
            {"mode", a.mode},   {"protocol", a.protocol}, {"rate", a.rate},
            {"scale", a.scale}, {"seed", a.seed},         {"records", r.records.size()}};
  report(r, opt.adversarial, j);
  if (needs_attacker) j["attacker"] = attacker_path;
  std::printf("wrote %s (%zu CorruptionRecords)\n", a.out.c_str(), r.records.size());
  if (a.json) std::cout << j.dump() << std::endl;
  return 0;
}

}  // namespace

void add_corrupt(CLI::App& app, Commands& commands) {
  auto a = std::make_shared<CorruptArgs>();
  auto* cmd = app.add_subcommand("corrupt", "apply the paper's random or adversarial corruption to a transition bag");
  cmd->add_option("--in", a->in, "clean transition bag")->required();
  cmd->add_option("--out", a->out, "corrupted bag (with CorruptionRecords)")->required();
  cmd->add_option("--element", a->elements, "obs, act, rew, dyn, comma-separated")->required();
  cmd->add_option("--mode", a->mode, "random or adversarial")->capture_default_str();
  cmd->add_option("--protocol", a->protocol,
                  "riql: obs and next_obs corrupted independently (RIQL's reference); sensor: a corrupted reading is "
                  "corrupted wherever the log holds it (obs[i] and next_obs[i-1])")
      ->capture_default_str();
  cmd->add_option("--rate", a->rate, "probability that a transition is corrupted, per element")->capture_default_str();
  cmd->add_option("--scale", a->scale, "epsilon, in units of the per-dimension std")->capture_default_str();
  cmd->add_option("--seed", a->seed, "seed of the selection and the noise")->capture_default_str();
  cmd->add_option("--attacker", a->attacker,
                  "EDAC attacker bundle (rcfd train --algo edac); default <in>.edac.rcfd; trained on the clean input "
                  "and cached there if missing");
  cmd->add_option("--attacker-steps", a->attacker_steps, "gradient steps when training the attacker")
      ->capture_default_str();
  cmd->add_option("--config", a->config, "config for training the attacker (default config/<env>.yaml)");
  cmd->add_option("--pgd-iterations", a->pgd_iterations, "attack iterations")->capture_default_str();
  add_json_flag(cmd, a->json);
  commands.push_back({cmd, [a](const std::string& cmdline) { return run_corrupt(*a, cmdline); }});
}

}  // namespace rcfd_cli
