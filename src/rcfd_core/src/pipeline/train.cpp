// rcfd_core: offline training loop.
#include "rcfd_core/pipeline/train.h"
#include "rcfd_core/autodiff/seed.h"

#include "rcfd_core/autodiff/gemm.h"

#include "rcfd_core/env/eval.h"
#include "rcfd_core/rcfd/runtime.h"

#include <nlohmann/json.hpp>
#include <yaml-cpp/yaml.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

namespace fs = std::filesystem;

namespace rcfd {

namespace {
[[noreturn]] void config_error(const std::string& path, const std::string& what) {
  throw std::invalid_argument("config " + path + ": " + what);
}

template <typename T>
void read_key(const YAML::Node& sec, const std::string& path, const std::string& section, const std::string& key, T& out,
              std::set<std::string>& seen) {
  seen.insert(key);
  if (!sec[key]) return;
  try {
    out = sec[key].as<T>();
  } catch (const std::exception& e) {
    config_error(path, section + "." + key + ": " + e.what());
  }
}

// RIQL defaults (RIQL_config.py): N = 5, sigma = 1, alpha = 0.25, EDAC-style critic init
void use_riql_value_learning(IqlConfig& c) {
  c.num_critics = 5;
  c.huber_sigma = 1.0;
  c.quantile = 0.25;
  c.clip_target = true;
  c.edac_init = true;
}

void refuse_unknown(const YAML::Node& sec, const std::string& path, const std::string& section,
                    const std::set<std::string>& seen) {
  for (auto it = sec.begin(); it != sec.end(); ++it) {
    const auto k = it->first.as<std::string>();
    if (!seen.count(k)) {
      std::string known;
      for (const auto& s : seen) known += (known.empty() ? "" : ", ") + s;
      config_error(path, "unknown key " + section + "." + k + " (known: " + known + ")");
    }
  }
}
}  // namespace

TrainOptions load_train_options(const std::string& path, const std::string& algo) {
  if (algo != "bc" && algo != "iql" && algo != "riql" && algo != "edac" && algo != "cql" && algo != "rcfd")
    throw std::invalid_argument("unknown algorithm '" + algo + "': expected bc, iql, riql, cql, edac or rcfd");
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const std::exception& e) {
    config_error(path, e.what());
  }
  TrainOptions o;
  o.algo = algo;
  if (algo == "riql") {
    use_riql_value_learning(o.iql);
    o.normalize_obs = true;
  }
  if (algo == "rcfd") o.normalize_obs = true;  // the encoder sees normalised states
  if (const YAML::Node t = root["train"]) {
    std::set<std::string> seen;
    auto key = [&](const char* name, auto& field) { read_key(t, path, "train", name, field, seen); };
    key("batch_size", o.batch);
    key("eval_every", o.eval_every);
    key("eval_episodes", o.eval_episodes);
    key("eval_seed", o.eval_seed);
    key("checkpoint_every", o.checkpoint_every);
    key("log_every", o.log_every);
    refuse_unknown(t, path, "train", seen);
  }
  if (const YAML::Node a = root[algo]) {
    std::set<std::string> seen;
    auto key = [&](const char* name, auto& field) { read_key(a, path, algo, name, field, seen); };
    // keys every RL algorithm's section has
    auto rl_keys = [&](auto& c) {
      key("hidden", c.hidden);
      key("gamma", c.gamma);
      key("tau", c.tau);
    };
    key("normalize_obs", o.normalize_obs);
    if (algo == "cql") {
      rl_keys(o.cql);
      key("critic_lr", o.cql.critic_lr);
      key("actor_lr", o.cql.actor_lr);
      key("alpha_lr", o.cql.alpha_lr);
      key("cql_alpha", o.cql.cql_alpha);
      key("n_actions", o.cql.n_actions);
      key("temperature", o.cql.temperature);
    } else if (algo == "edac") {
      rl_keys(o.edac);
      key("lr", o.edac.lr);
      key("num_critics", o.edac.num_critics);
      key("eta", o.edac.eta);
    } else if (algo == "bc") {
      key("hidden", o.bc.hidden);
      key("lr", o.bc.lr);
    } else if (algo == "rcfd") {
      RcfdConfig& r = o.rcfd;
      GcanConfig& g = r.gcan_cfg;
      rl_keys(r.iql);
      key("value_lr", r.iql.lr);
      key("expectile", r.iql.expectile);
      key("beta", r.iql.beta);
      key("max_weight", r.iql.max_weight);
      key("num_critics", r.iql.num_critics);
      key("actor_lr_steps", r.iql.actor_lr_steps);
      bool robust = false;
      key("robust_value", robust);
      if (robust) use_riql_value_learning(r.iql);
      key("lr", r.lr);
      key("latent", r.latent);
      key("encoder_hidden", r.encoder_hidden);
      key("decoder_hidden", r.decoder_hidden);
      key("actor_hidden", r.actor_hidden);
      key("lambda_cause", r.lambda_cause);
      key("lambda_contrastive", r.lambda_contrastive);
      key("lambda_vae", r.lambda_vae);
      key("kl_weight", r.kl_weight);
      key("intervention_prob", r.intervention_prob);
      key("intervention_noise", r.intervention_noise);
      key("temperature", r.temperature);
      key("disentangle", r.disentangle);
      key("perturbation", r.perturbation);
      key("gcan", r.gcan);
      key("awr", r.awr);
      key("duplicates", r.duplicates);
      key("action_check", r.action_check);
      key("lambda_consistency", g.lambda_consistency);
      key("gcan_steps", g.steps);
      key("gcan_batch", g.batch);
      key("gcan_window", g.window);
      key("gcan_embed", g.embed);
      key("gcan_heads", g.heads);
      key("gcan_key_dim", g.key_dim);
      key("gcan_hidden", g.hidden);
      key("gcan_lr", g.lr);
      key("gcan_lambda_dag", g.lambda_dag);
      key("gcan_lambda_sparse", g.lambda_sparse);
      key("gcan_lambda_prior", g.lambda_prior);
      key("gcan_edge_weight", g.edge_weight);
      key("gcan_false_alarm", g.false_alarm);
      if (r.latent < 1) config_error(path, "rcfd.latent must be positive");
      if (g.false_alarm <= 0 || g.false_alarm >= 1) config_error(path, "rcfd.gcan_false_alarm must be in (0, 1)");
      if (g.window < 2) config_error(path, "rcfd.gcan_window must be at least 2");
    } else {
      rl_keys(o.iql);
      key("lr", o.iql.lr);
      key("expectile", o.iql.expectile);
      key("beta", o.iql.beta);
      key("max_weight", o.iql.max_weight);
      key("num_critics", o.iql.num_critics);
      key("actor_lr_steps", o.iql.actor_lr_steps);
      if (algo == "riql") {
        key("quantile", o.iql.quantile);
        key("huber_sigma", o.iql.huber_sigma);
        key("clip_target", o.iql.clip_target);
      }
    }
    refuse_unknown(a, path, algo, seen);
  }
  if (o.batch <= 0) config_error(path, "train.batch_size must be positive");
  if (o.eval_episodes <= 0) config_error(path, "train.eval_episodes must be positive");
  if (o.iql.num_critics < 1) config_error(path, algo + ".num_critics must be >= 1");
  if (o.iql.quantile < 0 || o.iql.quantile > 1) config_error(path, algo + ".quantile must be in [0, 1]");
  std::ostringstream ss;
  ss << root;
  o.config_text = ss.str();
  return o;
}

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

namespace {
std::unique_ptr<OfflineAlgorithm> make_algorithm(const TrainOptions& o, int od, int ad) {
  if (o.algo == "cql") {
    CqlConfig c = o.cql;
    c.obs_dim = od;
    c.act_dim = ad;
    return std::make_unique<Cql>(c, o.seed);
  }
  if (o.algo == "edac") {
    EdacConfig c = o.edac;
    c.obs_dim = od;
    c.act_dim = ad;
    return std::make_unique<Edac>(c, o.seed);
  }
  if (o.algo == "bc") {
    BcConfig c = o.bc;
    c.obs_dim = od;
    c.act_dim = ad;
    return std::make_unique<Bc>(c, o.seed);
  }
  if (o.algo == "rcfd") {
    RcfdConfig c = o.rcfd;
    c.iql.obs_dim = od;
    c.iql.act_dim = ad;
    if (c.iql.actor_lr_steps <= 0) c.iql.actor_lr_steps = o.steps;
    return std::make_unique<RcfdAlgorithm>(c, o.seed);
  }
  IqlConfig c = o.iql;
  c.obs_dim = od;
  c.act_dim = ad;
  if (c.actor_lr_steps <= 0) c.actor_lr_steps = o.steps;
  return std::make_unique<IqlAlgorithm>(c, o.seed, o.algo == "riql" ? "riql" : "iql");
}

std::string rng_state(const Rng& r) {
  std::ostringstream s;
  s << const_cast<Rng&>(r).engine();
  return s.str();
}

void save_checkpoint(const std::string& path, OfflineAlgorithm& algo, const Rng& rng, int64_t step) {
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
  b.save(path);
}

int64_t load_checkpoint(const std::string& path, OfflineAlgorithm& algo, Rng& rng) {
  const Bundle b = Bundle::load(path);
  if (b.meta("rcfd.algo") != algo.name())
    throw std::runtime_error("checkpoint " + path + " is for algorithm '" + b.meta("rcfd.algo") + "', not '" + algo.name() + "'");
  // an exact resume needs the same arithmetic (checkpoints from before bf16 products are fp32)
  const std::string saved = b.has_meta("rcfd.matmul") ? b.meta("rcfd.matmul") : "fp32";
  const std::string now = matmul_precision_name(effective_matmul_precision());
  if (saved != now)
    throw std::runtime_error("checkpoint " + path + " was trained with " + saved + " products, this run uses " + now +
                             " (resume with --matmul " + saved + ")");
  b.get(algo.state_params());
  const auto opts = algo.optimizers();
  for (size_t k = 0; k < opts.size(); ++k) {
    const auto st = opts[k]->state();
    for (size_t i = 0; i < st.size(); ++i) *st[i] = b.tensor("opt" + std::to_string(k) + "." + std::to_string(i));
    opts[k]->set_steps(std::stoll(b.meta("opt" + std::to_string(k) + ".t")));
  }
  std::istringstream s(b.meta("rcfd.rng"));
  s >> rng.engine();
  const int64_t step = std::stoll(b.meta("rcfd.checkpoint_step"));
  algo.set_steps(step);
  return step;
}
}  // namespace

TrainResult train_offline(const Dataset& data, const TrainOptions& opt, const std::string& out_path,
                          const std::string& producer, const std::function<void(const TrainProgress&)>& progress) {
  if (data.size() < 2) throw std::invalid_argument("train: the dataset has fewer than 2 transitions");
  if (opt.steps <= 0) throw std::invalid_argument("train: steps must be positive");
  if (opt.run_dir.empty()) throw std::invalid_argument("train: a run directory is required");
  MujocoEnv env(data.info.env);
  if (env.obs_names() != data.info.observation_names)
    throw std::invalid_argument("train: the dataset's observation channels do not match environment '" + env.name() + "'");
  const int od = data.obs_dim(), ad = data.act_dim();
  auto algo = make_algorithm(opt, od, ad);
  fs::create_directories(opt.run_dir);
  TrainResult res;
  // RCFD: train the GCAN diagnoser, then learn from the data it repaired
  const bool use_gcan = opt.algo == "rcfd" && opt.rcfd.gcan;
  Dataset repaired;
  Gcan gcan;
  if (use_gcan) {
    const std::string gpath = (fs::path(opt.run_dir) / "gcan.rcfd").string();
    if (opt.resume && fs::exists(gpath)) {
      gcan = Gcan::load(Bundle::load(gpath));
      if (opt.message) opt.message("GCAN: loaded " + gpath);
    } else {
      if (opt.message) opt.message("GCAN: training the diagnoser for " + std::to_string(opt.rcfd.gcan_cfg.steps) + " steps");
      gcan = train_gcan(data, opt.rcfd.gcan_cfg, opt.seed, &res.gcan,
                        [&](int64_t st, double l) {
                          if (opt.message && st % 1000 == 0) {
                            char buf[96];
                            std::snprintf(buf, sizeof buf, "GCAN: step %lld loss %.4f", static_cast<long long>(st), l);
                            opt.message(buf);
                          }
                        },
                        opt.stop);
      Bundle gb;
      gcan.save(gb);
      gb.metadata["rcfd.algo"] = "gcan";
      gb.save(gpath);
    }
    RepairReport rr;
    if (opt.message && !gcan.action_check.empty()) {
      const ActionCheck& ac = gcan.action_check;
      char buf[256];
      std::snprintf(buf, sizeof buf,
                    "GCAN: inverse-dynamics action check, held-out synthetic corruption: recall %.3f, false alarms %.3f "
                    "(GCAN %.3f, %.3f): %s",
                    ac.check_recall, ac.check_false_alarm, ac.gcan_recall, ac.gcan_false_alarm,
                    !opt.rcfd.action_check ? "off (action_check: false)" : ac.used ? "judges the actions" : "the GCAN judges the actions");
      opt.message(buf);
    }
    repaired = repair_dataset(gcan, data, &rr, opt.truth, opt.rcfd.duplicates, opt.rcfd.action_check);
    res.repair_json = rr.json();
    write_file_atomic((fs::path(opt.run_dir) / "repair.json").string(), res.repair_json + "\n");
    if (opt.message) opt.message("GCAN: repair " + res.repair_json);
  }
  const Dataset& train_data = use_gcan ? repaired : data;
  VecF mean = VecF::Zero(od), sd = VecF::Ones(od);
  if (opt.normalize_obs) obs_stats(train_data, mean, sd);
  // the training data, normalised once
  const MatF obs_n = (train_data.obs.colwise() - mean).array().colwise() / sd.array();
  const MatF next_n = (train_data.next_obs.colwise() - mean).array().colwise() / sd.array();

  const std::string ckpt = (fs::path(opt.run_dir) / "checkpoint.rcfd").string();
  const std::string csv_path = (fs::path(opt.run_dir) / "log.csv").string();
  write_file_atomic((fs::path(opt.run_dir) / "config.yaml").string(),
                    "# resolved by: " + producer + "\n" + opt.config_text + "\n# algo: " + opt.algo +
                        "\n# steps: " + std::to_string(opt.steps) + "\n# seed: " + std::to_string(opt.seed) + "\n");
  Rng rng(derive_seed(opt.seed, SeedPurpose::kMinibatch));
  int64_t start = 0;
  std::vector<std::string> kept_rows;
  if (opt.resume && fs::exists(ckpt)) {
    start = load_checkpoint(ckpt, *algo, rng);
    res.resumed_from = start;
    // keep the log up to the checkpoint: nothing after it survives, nothing before it is lost
    std::ifstream in(csv_path);
    std::string line;
    while (std::getline(in, line)) {
      if (line.empty()) continue;
      if (line.rfind("step,", 0) == 0) continue;
      if (std::stoll(line.substr(0, line.find(','))) <= start) kept_rows.push_back(line);
    }
  }
  std::vector<std::string> loss_names;
  PolicyMeta meta;
  meta.algo = opt.algo;
  meta.env = env.name();
  meta.obs_names = data.info.observation_names;
  meta.act_names = data.info.action_names;
  meta.hidden = opt.algo == "bc"     ? opt.bc.hidden
                : opt.algo == "edac" ? opt.edac.hidden
                : opt.algo == "cql"  ? opt.cql.hidden
                : opt.algo == "rcfd" ? opt.rcfd.actor_hidden
                                     : opt.iql.hidden;
  if (opt.algo == "rcfd") meta.kind = "rcfd";
  if (opt.algo == "edac" || opt.algo == "cql") meta.kind = "tanh_gaussian";
  meta.obs_mean = mean;
  meta.obs_std = sd;
  meta.producer = producer;
  // RCFD is scored as it is served (`rcfd eval --model`, policy_node): through its bundle's
  // runtime, which diagnoses and repairs every observation before the policy sees its causal
  // features, with the command sent fed back and the window reset per episode. With a GCAN the
  // policy is also scored on the observations as received (repair off), the part of the score
  // that the runtime repair adds or costs.
  auto evaluate_served = [&](LoadedPolicy& p) {
    VecF of(od), af(ad);
    p.reset();
    return evaluate(
        env,
        [&](const VecD& x, VecD& y) {
          of = x.cast<float>();
          p.act(of, af);
          af = af.cwiseMax(-1.0f).cwiseMin(1.0f);
          p.set_last_action(af);
          y = af.cast<double>();
        },
        opt.eval_episodes, opt.eval_seed, [&](int, const EpisodeResult&) { p.reset(); });
  };
  auto evaluate_now = [&](int64_t step) {
    EvalResult er;
    if (opt.algo == "rcfd") {
      LoadedPolicy served(make_rcfd_bundle(meta, static_cast<RcfdAlgorithm&>(*algo), use_gcan ? &gcan : nullptr),
                          "the model in training", data.info.observation_names);
      er = evaluate_served(served);
      if (use_gcan) {
        served.set_repair(false);
        res.final_unrepaired_normalized = evaluate_served(served).mean_normalized;
      }
    } else {
      VecF of(od), af(ad);
      er = evaluate(
          env,
          [&](const VecD& x, VecD& y) {
            of = x.cast<float>();
            algo->act(((of - mean).array() / sd.array()).matrix(), af);
            y = af.cast<double>();
          },
          opt.eval_episodes, opt.eval_seed);
    }
    res.eval_curve.emplace_back(step, er.mean_normalized);
    res.final_return = er.mean_return;
    res.final_normalized = er.mean_normalized;
    return er;
  };
  const bool log_unrepaired = use_gcan;
  std::string csv;
  auto csv_flush = [&] { write_file_atomic(csv_path, csv); };
  Batch b;
  b.obs.resize(od, opt.batch);
  b.next_obs.resize(od, opt.batch);
  b.act.resize(ad, opt.batch);
  b.rew.resize(1, opt.batch);
  b.done.resize(1, opt.batch);
  const auto n = static_cast<uint64_t>(data.size());
  const auto t0 = std::chrono::steady_clock::now();
  auto last_report = t0;
  TrainProgress pg;
  pg.steps = opt.steps;
  for (int64_t step = start + 1; step <= opt.steps; ++step) {
    for (int j = 0; j < opt.batch; ++j) {
      const auto i = static_cast<Eigen::Index>(rng.index(n));
      b.obs.col(j) = obs_n.col(i);
      b.next_obs.col(j) = next_n.col(i);
      b.act.col(j) = train_data.act.col(i);
      b.rew(0, j) = train_data.rew(0, i);
      b.done(0, j) = data.terminal[static_cast<size_t>(i)] ? 1.0f : 0.0f;
    }
    pg.losses = algo->update(b);
    for (const auto& [k, v] : pg.losses)
      if (!std::isfinite(v))
        throw std::runtime_error("train: loss '" + k + "' became " + std::to_string(v) + " at step " + std::to_string(step));
    if (loss_names.empty()) {
      for (const auto& kv : pg.losses) loss_names.push_back(kv.first);
      csv = "step,time_s,steps_per_s";
      for (const auto& k : loss_names) csv += "," + k;
      csv += ",eval_return,eval_normalized";
      if (log_unrepaired) csv += ",eval_unrepaired_normalized";
      csv += "\n";
      for (const auto& r : kept_rows) csv += r + "\n";
    }
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    pg.step = step;
    pg.steps_per_s = (step - start) / std::max(secs, 1e-9);
    pg.evaluated = (opt.eval_every > 0 && step % opt.eval_every == 0) || step == opt.steps;
    if (pg.evaluated) {
      const EvalResult er = evaluate_now(step);
      pg.last_eval_return = er.mean_return;
      pg.last_eval_normalized = er.mean_normalized;
    }
    if (pg.evaluated || step % opt.log_every == 0) {
      char buf[64];
      csv += std::to_string(step);
      std::snprintf(buf, sizeof buf, ",%.3f,%.1f", secs, pg.steps_per_s);
      csv += buf;
      for (const auto& k : loss_names) {
        std::snprintf(buf, sizeof buf, ",%.6g", pg.losses[k]);
        csv += buf;
      }
      if (pg.evaluated) {
        std::snprintf(buf, sizeof buf, ",%.3f,%.3f", pg.last_eval_return, pg.last_eval_normalized);
        csv += buf;
        if (log_unrepaired) {
          std::snprintf(buf, sizeof buf, ",%.3f", res.final_unrepaired_normalized);
          csv += buf;
        }
      } else {
        csv += log_unrepaired ? ",,," : ",,";
      }
      csv += "\n";
    }
    if ((opt.checkpoint_every > 0 && step % opt.checkpoint_every == 0) || step == opt.steps) {
      save_checkpoint(ckpt, *algo, rng, step);
      csv_flush();  // the log and the checkpoint always agree
    }
    if (opt.stop && opt.stop->load()) {
      save_checkpoint(ckpt, *algo, rng, step);
      csv_flush();
      res.interrupted = true;
      res.steps = step;
      return res;
    }
    const auto now = std::chrono::steady_clock::now();
    if (progress && (pg.evaluated || std::chrono::duration<double>(now - last_report).count() >= 1.0)) {
      last_report = now;
      progress(pg);
    }
  }
  res.steps = opt.steps;
  res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  res.steps_per_s = (opt.steps - start) / std::max(res.seconds, 1e-9);
  if (start >= opt.steps) evaluate_now(opt.steps);
  ParamList to_save = algo->actor_params();
  std::map<std::string, std::string> extra_meta;
  if (opt.algo == "edac") {  // the critics too: an EDAC bundle can serve as the adversarial attacker
    static_cast<Edac&>(*algo).critics().collect(to_save);
    extra_meta["rcfd.num_critics"] = std::to_string(opt.edac.num_critics);
  }
  extra_meta["rcfd.train_steps"] = std::to_string(opt.steps);
  extra_meta["rcfd.final_eval_return"] = std::to_string(res.final_return);
  extra_meta["rcfd.final_eval_normalized"] = std::to_string(res.final_normalized);
  if (log_unrepaired) extra_meta["rcfd.final_eval_unrepaired_normalized"] = std::to_string(res.final_unrepaired_normalized);
  extra_meta["rcfd.config"] = opt.config_text;
  if (opt.algo == "rcfd") {
    if (use_gcan) extra_meta["rcfd.repair"] = res.repair_json;
    save_rcfd_bundle(out_path, meta, static_cast<RcfdAlgorithm&>(*algo), use_gcan ? &gcan : nullptr, extra_meta);
    return res;
  }
  save_policy_bundle(out_path, meta, to_save, extra_meta);
  return res;
}

}  // namespace rcfd
