// rcfd_core: the offline training loop, the same for every algorithm of the registry.
#include "rcfd_core/pipeline/train.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>
#include <unordered_map>

#include "rcfd_core/autodiff/gemm.h"
#include "rcfd_core/autodiff/seed.h"
#include "rcfd_core/env/eval.h"
#include "rcfd_core/pipeline/registry.h"
#include "rcfd_core/serving/policy.h"

namespace fs = std::filesystem;

namespace rcfd {

void obs_stats(const Dataset& d, VecF& mean, VecF& sd) {
  // as RIQL: mean and population std over concat(observations, next_observations), std + 1e-3
  const auto n = static_cast<double>(2 * d.size());
  const Eigen::VectorXd m = (d.obs.cast<double>().rowwise().sum() + d.next_obs.cast<double>().rowwise().sum()) / n;
  const Eigen::VectorXd var = ((d.obs.cast<double>().colwise() - m).array().square().rowwise().sum() +
                               (d.next_obs.cast<double>().colwise() - m).array().square().rowwise().sum()) /
                              n;
  mean = m.cast<float>();
  sd = (var.cwiseSqrt().array() + 1e-3).cast<float>().matrix();
}

double reward_normalization_scale(const Dataset& d, double* min_return, double* max_return) {
  std::unordered_map<uint32_t, double> ret;
  for (Eigen::Index i = 0; i < d.size(); ++i) ret[d.episode[static_cast<size_t>(i)]] += d.rew(0, i);
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const auto& [ep, r] : ret) {
    lo = std::min(lo, r);
    hi = std::max(hi, r);
  }
  if (ret.size() < 2 || !(hi - lo > 1e-9))
    throw std::invalid_argument("normalize_reward: the log's episode returns do not spread (" +
                                std::to_string(ret.size()) + " episode(s), returns " + std::to_string(lo) + " to " +
                                std::to_string(hi) + "): nothing to normalise by; set normalize_reward: false");
  if (min_return) *min_return = lo;
  if (max_return) *max_return = hi;
  return 1000.0 / (hi - lo);
}

const RiqlCorruptionSetting* riql_setting_for(const std::vector<RiqlCorruptionSetting>& table,
                                              const std::vector<CorruptionEntry>* truth) {
  if (!truth || truth->empty() || table.empty()) return nullptr;
  // RIQL's get_config is an if/elif chain over its flags in this order
  static const std::pair<const char*, const char*> order[] = {
      {"observation", "obs"}, {"action", "act"}, {"reward", "rew"}, {"next_observation", "dyn"}};
  for (const auto& [field, element] : order) {
    const auto rec =
        std::find_if(truth->begin(), truth->end(), [&](const CorruptionEntry& e) { return e.field == field; });
    if (rec == truth->end()) continue;
    for (const auto& s : table)
      if (s.element == element && s.mode == rec->mode) return &s;
    return nullptr;
  }
  return nullptr;
}

namespace {

std::string rng_state(Rng& r) {
  std::ostringstream s;
  s << r.engine();
  return s.str();
}

// the evaluations so far as "step score;step score..." (scores to the last bit): a resumed run's
// learning curve starts where the interrupted one's did
std::string curve_text(const std::vector<std::pair<int64_t, double>>& curve) {
  std::string out;
  char buf[64];
  for (const auto& [step, score] : curve) {
    std::snprintf(buf, sizeof buf, "%s%lld %.17g", out.empty() ? "" : ";", static_cast<long long>(step), score);
    out += buf;
  }
  return out;
}

std::vector<std::pair<int64_t, double>> curve_of(const std::string& path, const std::string& text) {
  std::vector<std::pair<int64_t, double>> curve;
  std::istringstream in(text);
  for (std::string item; std::getline(in, item, ';');) {
    std::istringstream one(item);
    long long step = 0;
    std::string score;  // strtod reads "nan" too (an evaluation without a robot model)
    char* end = nullptr;
    double v = 0;
    if (one >> step >> score) v = std::strtod(score.c_str(), &end);
    if (!end || *end != '\0')
      throw std::runtime_error("checkpoint " + path + ": rcfd.eval_curve: expected 'step score', got '" + item + "'");
    curve.emplace_back(step, v);
  }
  return curve;
}

void save_checkpoint(const std::string& path, OfflineAlgorithm& algo, Rng& rng, int64_t step,
                     const std::vector<std::pair<int64_t, double>>& curve) {
  Bundle b;
  b.put(algo.state_params());
  const auto opts = algo.optimizers();
  for (size_t k = 0; k < opts.size(); ++k) {
    const auto st = opts[k]->state();
    for (size_t i = 0; i < st.size(); ++i) b.tensors["opt" + std::to_string(k) + "." + std::to_string(i)] = *st[i];
    b.metadata["opt" + std::to_string(k) + ".t"] = std::to_string(opts[k]->steps());
  }
  b.metadata["rcfd.checkpoint_step"] = std::to_string(step);
  b.metadata["rcfd.algo"] = algo.name();
  b.metadata["rcfd.rng"] = rng_state(rng);
  b.metadata["rcfd.matmul"] = matmul_precision_name(effective_matmul_precision());
  b.metadata["rcfd.matmul_kernel"] = matmul_kernel_name();
  b.metadata["rcfd.eval_curve"] = curve_text(curve);
  b.save(path);
}

int64_t load_checkpoint(const std::string& path, OfflineAlgorithm& algo, Rng& rng,
                        std::vector<std::pair<int64_t, double>>& curve) {
  const Bundle b = Bundle::load(path);
  if (b.meta("rcfd.algo") != algo.name())
    throw std::runtime_error("checkpoint " + path + " is for algorithm '" + b.meta("rcfd.algo") + "', not '" +
                             algo.name() + "'");
  // an exact resume needs the same arithmetic (checkpoints without the key are fp32)
  const std::string saved = b.has_meta("rcfd.matmul") ? b.meta("rcfd.matmul") : "fp32";
  const std::string now = matmul_precision_name(effective_matmul_precision());
  if (saved != now)
    throw std::runtime_error("checkpoint " + path + " was trained with " + saved + " products, this run uses " + now +
                             " (resume with --matmul " + saved + ")");
  auto changed = [&path](const std::string& why) {
    return std::runtime_error("checkpoint " + path + ": " + why +
                              " (was the training configuration changed since it was written?)");
  };
  try {
    b.get(algo.state_params());
  } catch (const std::exception& e) {
    throw changed(e.what());
  }
  // the optimizers' state is stored by position: a run whose configuration adds or drops trained
  // parts (another set of parameters) must not take moments meant for others
  const auto opts = algo.optimizers();
  if (b.tensors.count("opt" + std::to_string(opts.size()) + ".0"))
    throw changed("it holds more optimizers' state than this run has (" + std::to_string(opts.size()) + ")");
  for (size_t k = 0; k < opts.size(); ++k) {
    const auto st = opts[k]->state();
    const std::string pre = "opt" + std::to_string(k) + ".";
    if (b.tensors.count(pre + std::to_string(st.size())) ||
        (!st.empty() && !b.tensors.count(pre + std::to_string(st.size() - 1))))
      throw changed("optimizer " + std::to_string(k) + "'s state does not hold this run's " +
                    std::to_string(st.size()) + " tensors");
    for (size_t i = 0; i < st.size(); ++i) {
      const MatF& m = b.tensor(pre + std::to_string(i));
      if (m.rows() != st[i]->rows() || m.cols() != st[i]->cols())
        throw changed("optimizer state '" + pre + std::to_string(i) + "' is " + shape_str(m.rows(), m.cols()) +
                      ", this run's parameter needs " + shape_str(st[i]->rows(), st[i]->cols()));
      *st[i] = m;
    }
    opts[k]->set_steps(std::stoll(b.meta(pre + "t")));
  }
  std::istringstream s(b.meta("rcfd.rng"));
  s >> rng.engine();
  const int64_t step = std::stoll(b.meta("rcfd.checkpoint_step"));
  algo.set_steps(step);
  // checkpoints written before the curve was kept have none: the resumed curve starts there
  curve = b.has_meta("rcfd.eval_curve") ? curve_of(path, b.meta("rcfd.eval_curve"))
                                        : std::vector<std::pair<int64_t, double>>{};
  return step;
}

// the rows of log.csv up to the checkpoint: nothing after it survives, nothing before it is lost
std::vector<std::string> log_rows_until(const std::string& csv_path, int64_t step) {
  std::vector<std::string> kept;
  std::ifstream in(csv_path);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line.rfind("step,", 0) == 0) continue;
    if (std::stoll(line.substr(0, line.find(','))) <= step) kept.push_back(line);
  }
  return kept;
}

// One evaluation as the policy is served (`rcfd eval --model`, policy_node): through its bundle
// and the one serving rule, an RCFD runtime's window reset per episode.
EvalResult evaluate_served(MujocoEnv& env, Policy& p, const TrainOptions& opt) {
  VecF of(env.obs_dim()), af(env.act_dim());
  p.reset();
  return evaluate(
      env,
      [&](const VecD& x, VecD& y) {
        of = x.cast<float>();
        serve_command(p, of, af);
        y = af.cast<double>();
      },
      opt.eval_episodes, opt.eval_seed, [&](int, const EpisodeResult&) { p.reset(); },
      [&](double r) { p.set_last_reward(r); });
}

// The state of one training run: the algorithm, its (normalised) data and the CSV log.
class Run {
 public:
  Run(const Dataset& log, const TrainOptions& opt, const std::string& producer)
      : log_(log),
        opt_(opt),
        spec_(load_robot_spec(opt.robot.empty() ? log.info.env : opt.robot)),
        rng_(derive_seed(opt.seed, SeedPurpose::kMinibatch)) {
    check_robot();
    fs::create_directories(opt.run_dir);
    AlgorithmSetup setup = find_algorithm(opt.algo).make(log, opt, res_);
    algo_ = std::move(setup.algo);
    prepared_ = std::move(setup.train_data);
    const Dataset& d = data();
    const int od = d.obs_dim();
    VecF mean = VecF::Zero(od), sd = VecF::Ones(od);
    if (opt.normalize_obs) obs_stats(d, mean, sd);
    obs_n_ = (d.obs.colwise() - mean).array().colwise() / sd.array();
    next_n_ = (d.next_obs.colwise() - mean).array().colwise() / sd.array();
    if (setup.report.is_object()) report_ = std::move(setup.report);  // what the algorithm's set-up chose
    if (opt.normalize_reward) {
      double lo = 0, hi = 0;
      reward_scale_ = static_cast<float>(reward_normalization_scale(d, &lo, &hi));
      report_["reward_normalization"] = {{"scale", reward_scale_}, {"min_return", lo}, {"max_return", hi}};
      if (opt.message)
        opt.message("rewards normalised for training: x 1000 / (max - min episode return) = x " +
                    std::to_string(reward_scale_) + " (returns " + std::to_string(lo) + " to " + std::to_string(hi) +
                    ")");
    }
    meta_.algo = opt.algo;
    meta_.env = spec_.name;
    meta_.kind = algo_->policy_kind();
    meta_.obs_names = log.info.observation_names;
    meta_.act_names = log.info.action_names;
    meta_.hidden = algo_->actor_hidden();
    meta_.obs_mean = mean;
    meta_.obs_std = sd;
    meta_.producer = producer;
    meta_.velocity_clip = spec_.velocity_clip;
    meta_.robot_spec_hash = spec_.hash_hex();
    meta_.robot_spec = spec_.text;
    if (env_) {
      meta_.gear = env_->gears();
    } else {
      for (const auto& a : spec_.actuators) meta_.gear.push_back(a.gear);
    }
    ckpt_ = (fs::path(opt.run_dir) / "checkpoint.rcfd").string();
    csv_path_ = (fs::path(opt.run_dir) / "log.csv").string();
    write_file_atomic((fs::path(opt.run_dir) / "config.yaml").string(),
                      "# resolved by: " + producer + "\n" + opt.config_text + "\n# algo: " + opt.algo +
                          "\n# steps: " + std::to_string(opt.steps) + "\n# seed: " + std::to_string(opt.seed) + "\n");
  }
  TrainResult train(const std::function<void(const TrainProgress&)>& progress);
  void save(const std::string& out_path);

 private:
  const Dataset& data() const { return prepared_ ? *prepared_ : log_; }
  void check_robot();
  void resume();
  EvalResult evaluate_now(int64_t step);
  void log_row(const TrainProgress& pg, double secs);
  // the log first: a log ahead of its checkpoint is cut back to it on --resume, while a checkpoint
  // ahead of its log (the log's write failed, the disk is full) would lose the rows between
  void checkpoint(int64_t step) {
    write_file_atomic(csv_path_, csv_);
    save_checkpoint(ckpt_, *algo_, rng_, step, res_.eval_curve);
  }

  const Dataset& log_;
  const TrainOptions& opt_;
  RobotSpec spec_;
  std::unique_ptr<MujocoEnv> env_;  // null: the robot has no model (no evaluations)
  Rng rng_;
  TrainResult res_;
  std::unique_ptr<OfflineAlgorithm> algo_;
  std::shared_ptr<const Dataset> prepared_;
  MatF obs_n_, next_n_;
  float reward_scale_ = 1.0f;                         // normalize_reward
  nlohmann::json report_ = nlohmann::json::object();  // report.json: the setup's items, then the algorithm's
  PolicyMeta meta_;
  std::string ckpt_, csv_path_, csv_;
  std::vector<std::string> kept_rows_, loss_names_;
  int64_t start_ = 0;
};

// The log, the robot spec and (when it has one) the model must agree on the channels.
void Run::check_robot() {
  const DatasetInfo& info = log_.info;
  if (!info.env.empty() && info.env != spec_.name)
    throw std::invalid_argument("train: the log comes from robot '" + info.env + "' but the robot spec " +
                                spec_.source + " describes '" + spec_.name + "'");
  auto differ = [&](const char* what, const std::vector<std::string>& log, const std::vector<std::string>& robot) {
    std::string diff;
    for (size_t i = 0; i < std::max(log.size(), robot.size()); ++i) {
      const std::string a = i < log.size() ? log[i] : "(none)", b = i < robot.size() ? robot[i] : "(none)";
      if (a != b)
        diff += "\n  " + std::string(what) + " " + std::to_string(i) + ": log has '" + a + "', robot has '" + b + "'";
    }
    if (!diff.empty())
      throw std::invalid_argument("train: the log's " + std::string(what) + " channels do not match robot " +
                                  spec_.name + " (" + spec_.source + "):" + diff);
  };
  if (spec_.has_model()) {
    env_ = std::make_unique<MujocoEnv>(spec_);
    differ("observation", info.observation_names, env_->obs_names());
    differ("action", info.action_names, env_->act_names());
    return;
  }
  // a logged robot without a model: its gears come from the spec's actuators
  std::vector<std::string> joints;
  for (const auto& a : spec_.actuators) joints.push_back(a.joint);
  if (joints.empty())
    throw std::invalid_argument("train: robot spec " + spec_.source +
                                " has neither a model nor actuators: list the actuated joints and their gears");
  differ("action", info.action_names, joints);
  for (const auto& n : info.observation_names)
    for (const auto& j : spec_.omit_positions)
      if (n == j + "/position")
        throw std::invalid_argument("train: the log observes '" + n + "', which robot spec " + spec_.source +
                                    " leaves out (observation.omit_positions)");
  if (opt_.message)
    opt_.message("robot " + spec_.name + " has no model: training without evaluations (" + spec_.source + ")");
}

void Run::resume() {
  if (!opt_.resume || !fs::exists(ckpt_)) return;
  start_ = load_checkpoint(ckpt_, *algo_, rng_, res_.eval_curve);
  res_.resumed_from = start_;
  kept_rows_ = log_rows_until(csv_path_, start_);
}

// Every algorithm is scored as it is served. With a diagnoser the policy is also scored on the
// observations as received (repair off): the part of the score that the runtime repair adds or costs.
EvalResult Run::evaluate_now(int64_t step) {
  if (!env_) {  // nothing to evaluate in
    res_.final_return = res_.final_normalized = std::numeric_limits<double>::quiet_NaN();
    if (algo_->has_diagnoser()) res_.final_unrepaired_normalized = res_.final_normalized;
    EvalResult none;
    none.mean_return = none.mean_normalized = res_.final_return;
    return none;
  }
  LoadedPolicy served(algo_->make_bundle(meta_, {}), "the model in training", log_.info.observation_names);
  const EvalResult er = evaluate_served(*env_, served, opt_);
  if (algo_->has_diagnoser()) {
    served.set_repair(false);
    res_.final_unrepaired_normalized = evaluate_served(*env_, served, opt_).mean_normalized;
  }
  // a run resumed from its last step evaluates that step again (the same score): once in the curve
  if (!res_.eval_curve.empty() && res_.eval_curve.back().first == step) res_.eval_curve.pop_back();
  res_.eval_curve.emplace_back(step, er.mean_normalized);
  res_.final_return = er.mean_return;
  res_.final_normalized = er.mean_normalized;
  return er;
}

void Run::log_row(const TrainProgress& pg, double secs) {
  const bool unrepaired = algo_->has_diagnoser();
  if (loss_names_.empty()) {
    for (const auto& kv : pg.losses) loss_names_.push_back(kv.first);
    csv_ = "step,time_s,steps_per_s";
    for (const auto& k : loss_names_) csv_ += "," + k;
    csv_ += ",eval_return,eval_normalized";
    if (unrepaired) csv_ += ",eval_unrepaired_normalized";
    csv_ += "\n";
    for (const auto& r : kept_rows_) csv_ += r + "\n";
  }
  if (!pg.evaluated && pg.step % opt_.log_every != 0) return;
  char buf[64];
  csv_ += std::to_string(pg.step);
  std::snprintf(buf, sizeof buf, ",%.3f,%.1f", secs, pg.steps_per_s);
  csv_ += buf;
  for (const auto& k : loss_names_) {
    std::snprintf(buf, sizeof buf, ",%.6g", pg.losses.at(k));
    csv_ += buf;
  }
  if (pg.evaluated) {
    std::snprintf(buf, sizeof buf, ",%.3f,%.3f", pg.last_eval_return, pg.last_eval_normalized);
    csv_ += buf;
    if (unrepaired) {
      std::snprintf(buf, sizeof buf, ",%.3f", res_.final_unrepaired_normalized);
      csv_ += buf;
    }
  } else {
    csv_ += unrepaired ? ",,," : ",,";
  }
  csv_ += "\n";
}

TrainResult Run::train(const std::function<void(const TrainProgress&)>& progress) {
  resume();
  Batch b;
  b.resize(log_.obs_dim(), log_.act_dim(), opt_.batch);
  const auto t0 = std::chrono::steady_clock::now();
  auto last_report = t0;
  TrainProgress pg;
  pg.steps = opt_.steps;
  for (int64_t step = start_ + 1; step <= opt_.steps; ++step) {
    sample_batch(obs_n_, next_n_, data(), rng_, b);
    if (reward_scale_ != 1.0f) b.rew *= reward_scale_;
    pg.losses = algo_->update(b);
    for (const auto& [k, v] : pg.losses)
      if (!std::isfinite(v))
        throw std::runtime_error("train: loss '" + k + "' became " + std::to_string(v) + " at step " +
                                 std::to_string(step));
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    pg.step = step;
    pg.steps_per_s = (step - start_) / std::max(secs, 1e-9);
    pg.evaluated = env_ && ((opt_.eval_every > 0 && step % opt_.eval_every == 0) || step == opt_.steps);
    if (pg.evaluated) {
      const EvalResult er = evaluate_now(step);
      pg.last_eval_return = er.mean_return;
      pg.last_eval_normalized = er.mean_normalized;
    }
    log_row(pg, secs);
    if ((opt_.checkpoint_every > 0 && step % opt_.checkpoint_every == 0) || step == opt_.steps) checkpoint(step);
    if (opt_.stop && opt_.stop->load()) {
      checkpoint(step);
      res_.interrupted = true;
      res_.steps = step;
      return res_;
    }
    const auto now = std::chrono::steady_clock::now();
    if (progress && (pg.evaluated || std::chrono::duration<double>(now - last_report).count() >= 1.0)) {
      last_report = now;
      progress(pg);
    }
  }
  res_.steps = opt_.steps;
  res_.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  res_.steps_per_s = (opt_.steps - start_) / std::max(res_.seconds, 1e-9);
  if (start_ >= opt_.steps || !env_) evaluate_now(opt_.steps);
  const std::string algo_report = algo_->report_json();
  if (!algo_report.empty()) report_.update(nlohmann::json::parse(algo_report));
  res_.report_json = report_.empty() ? "" : report_.dump();
  if (!res_.report_json.empty())
    write_file_atomic((fs::path(opt_.run_dir) / "report.json").string(), res_.report_json + "\n");
  return res_;
}

void Run::save(const std::string& out_path) {
  std::map<std::string, std::string> extra;
  extra["rcfd.train_steps"] = std::to_string(opt_.steps);
  extra["rcfd.final_eval_return"] = std::to_string(res_.final_return);
  extra["rcfd.final_eval_normalized"] = std::to_string(res_.final_normalized);
  if (algo_->has_diagnoser()) {
    extra["rcfd.final_eval_unrepaired_normalized"] = std::to_string(res_.final_unrepaired_normalized);
    extra["rcfd.repair"] = res_.repair_json;
  }
  extra["rcfd.config"] = opt_.config_text;
  extra["rcfd.matmul"] = matmul_precision_name(effective_matmul_precision());
  extra["rcfd.matmul_kernel"] = matmul_kernel_name();
  algo_->make_bundle(meta_, extra).save(out_path);
}

}  // namespace

TrainResult train_offline(const Dataset& data, const TrainOptions& opt, const std::string& out_path,
                          const std::string& producer, const std::function<void(const TrainProgress&)>& progress) {
  if (data.size() < 2) throw std::invalid_argument("train: the dataset has fewer than 2 transitions");
  if (opt.steps <= 0) throw std::invalid_argument("train: steps must be positive");
  if (opt.run_dir.empty()) throw std::invalid_argument("train: a run directory is required");
  Run run(data, opt, producer);
  TrainResult res = run.train(progress);
  if (!res.interrupted) run.save(out_path);
  return res;
}

}  // namespace rcfd
