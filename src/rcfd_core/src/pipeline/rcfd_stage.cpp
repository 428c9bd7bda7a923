// rcfd_core: RCFD's data stage for `rcfd train`.
#include "rcfd_stage.h"

#include <cstdio>
#include <filesystem>

#include "rcfd_core/autodiff/seed.h"
#include "rcfd_core/pipeline/train.h"
#include "rcfd_core/rcfd/rcfd.h"
#include "rcfd_core/rcfd/repair.h"

namespace fs = std::filesystem;

namespace rcfd {

namespace {

// the run folder's gcan.rcfd when resuming, else a GCAN trained on the log (and saved there)
Gcan trained_gcan(const Dataset& log, const GcanConfig& cfg, const TrainOptions& o, TrainResult& res) {
  const std::string path = (fs::path(o.run_dir) / "gcan.rcfd").string();
  if (o.resume && fs::exists(path)) {
    Gcan g = Gcan::load(Bundle::load(path));
    if (o.message) o.message("GCAN: loaded " + path);
    return g;
  }
  if (o.message) o.message("GCAN: training the diagnoser for " + std::to_string(cfg.steps) + " steps");
  Gcan g = train_gcan(
      log, cfg, o.seed, &res.gcan,
      [&](int64_t st, double l) {
        if (o.message && st % 1000 == 0) {
          char buf[96];
          std::snprintf(buf, sizeof buf, "GCAN: step %lld loss %.4f", static_cast<long long>(st), l);
          o.message(buf);
        }
      },
      o.stop);
  Bundle gb;
  g.save(gb);
  gb.metadata["rcfd.algo"] = "gcan";
  gb.save(path);
  return g;
}

void report_action_check(const Gcan& g, const TrainOptions& o) {
  if (!o.message || g.action_check.empty()) return;
  const ActionCheck& ac = g.action_check;
  char buf[256];
  std::snprintf(buf, sizeof buf,
                "GCAN: inverse-dynamics action check (%s), held-out synthetic corruption: recall %.3f, false alarms "
                "%.3f (GCAN %.3f, %.3f): %s",
                action_check_model_name(ac.model), ac.check_recall, ac.check_false_alarm, ac.gcan_recall,
                ac.gcan_false_alarm,
                !o.rcfd.action_check            ? "off (action_check: false)"
                : !o.rcfd.repair_action_check() ? "off without duplicates (action_check_without_duplicates: false)"
                : ac.used                       ? "judges the actions"
                                                : "the GCAN judges the actions");
  o.message(buf);
}

}  // namespace

AlgorithmSetup make_rcfd_setup(const Dataset& log, const TrainOptions& o, TrainResult& res) {
  RcfdConfig c = o.rcfd;
  c.iql.obs_dim = log.obs_dim();
  c.iql.act_dim = log.act_dim();
  if (c.iql.actor_lr_steps <= 0) c.iql.actor_lr_steps = o.steps;
  auto algo = std::make_unique<RcfdAlgorithm>(c, derive_seed(o.seed, SeedPurpose::kAlgorithm));
  if (!o.rcfd.gcan) return {std::move(algo), nullptr};
  fs::create_directories(o.run_dir);
  if (o.rcfd.joint) {
    // the GCAN trains inside J on the logged transitions; the algorithm repairs the log as it goes
    VecF mean = VecF::Zero(log.obs_dim()), sd = VecF::Ones(log.obs_dim());
    if (o.normalize_obs) obs_stats(log, mean, sd);  // as the training loop normalises the log
    auto shared_log = std::shared_ptr<const Dataset>(&log, [](const Dataset*) {});  // outlives the run
    auto joint = std::make_shared<JointGcan>(shared_log, o.rcfd.gcan_cfg, o.seed, mean, sd, o.truth,
                                             o.rcfd.repair_action_check(), o.run_dir);
    joint->input_gradient = o.rcfd.joint_input_gradient;
    joint->on_repair = [&res, &o](int64_t step, const std::string& json, const GcanTrainReport& rep) {
      res.repair_json = json;
      res.gcan = rep;
      if (o.message) o.message("GCAN: repair at step " + std::to_string(step) + " " + json);
    };
    if (o.message)
      o.message("GCAN: trained inside the objective (schedule: joint); the log is repaired after " +
                std::to_string(o.rcfd.gcan_cfg.steps) + " steps, then every " +
                std::to_string(o.rcfd.joint_repair_every));
    algo->set_joint(joint);
    return {std::move(algo), nullptr};
  }
  // RCFD with a GCAN, staged: train the diagnoser, then learn from the data it repaired
  // gcan_cfg.duplicates: one switch for every use of the duplicate copies (training set,
  // calibration and repair)
  const GcanConfig& gc = o.rcfd.gcan_cfg;
  auto gcan = std::make_shared<Gcan>(trained_gcan(log, gc, o, res));
  report_action_check(*gcan, o);
  RepairReport rr;
  auto repaired =
      std::make_shared<Dataset>(repair_dataset(*gcan, log, &rr, o.truth, gc.duplicates, o.rcfd.repair_action_check()));
  res.repair_json = rr.json();
  write_file_atomic((fs::path(o.run_dir) / "repair.json").string(), res.repair_json + "\n");
  if (o.message) o.message("GCAN: repair " + res.repair_json);
  algo->set_diagnoser(gcan);
  return {std::move(algo), repaired};
}

}  // namespace rcfd
