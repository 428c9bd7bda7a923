// Offline training: reloaded bundles act and score exactly as before saving, a resumed run is
// bit-identical to an uninterrupted one, config errors name file and key, BC learns a bandit.
#include <gtest/gtest.h>
#include <rcfd_core/env/eval.h>
#include <rcfd_core/pipeline/registry.h>
#include <rcfd_core/pipeline/train.h>
#include <rcfd_core/rcfd/runtime.h>
#include <rcfd_core/serving/policy.h>
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

using namespace rcfd;
namespace fs = std::filesystem;

namespace {
fs::path tmp(const std::string& name) {
  fs::path p = fs::temp_directory_path() / ("rcfd_train_test_" + std::to_string(::getpid())) / name;
  fs::create_directories(p.parent_path());
  return p;
}

Dataset random_hopper_data(int n) {
  MujocoEnv env("hopper");
  Dataset d;
  d.info.env = env.name();
  d.info.observation_names = env.obs_names();
  d.info.action_names = env.act_names();
  auto pi = random_policy(env.act_dim(), 2);
  VecD o = env.reset(1), o2(env.obs_dim()), a;
  uint32_t ep = 0, st = 0;
  for (int i = 0; i < n; ++i) {
    pi(o, a);
    const auto s = env.step(a, o2);
    d.push(o.cast<float>(), a.cast<float>(), static_cast<float>(s.reward), o2.cast<float>(), s.terminated, s.truncated,
           ep, st++);
    o = o2;
    if (s.terminated || s.truncated) {
      o = env.reset(100 + ep++);
      st = 0;
    }
  }
  d.shrink();
  return d;
}

TrainOptions small(const std::string& algo, const fs::path& run) {
  TrainOptions o;
  o.algo = algo;
  o.steps = 60;
  o.batch = 32;
  o.eval_every = 30;
  o.eval_episodes = 2;
  o.checkpoint_every = 30;
  o.log_every = 10;
  o.run_dir = run.string();
  o.iql.hidden = {32, 32};
  o.iql.actor_lr_steps = 1000;
  o.bc.hidden = {32, 32};
  o.normalize_obs = true;
  return o;
}

std::vector<float> actor_values(const std::string& bundle) {
  std::vector<float> v;
  for (const auto& [name, m] : Bundle::load(bundle).tensors) v.insert(v.end(), m.data(), m.data() + m.size());
  return v;
}
}  // namespace

TEST(Train, ReloadedBundleScoresExactlyAsBeforeSaving) {
  const Dataset d = random_hopper_data(600);
  for (const std::string algo : {"bc", "iql", "riql"}) {
    const fs::path out = tmp(algo + ".rcfd");
    TrainOptions o = small(algo, tmp("run_reload_" + algo));
    if (algo == "riql") o.iql.num_critics = 3, o.iql.quantile = 0.25, o.iql.huber_sigma = 1.0;
    const TrainResult r = train_offline(d, o, out.string(), "test");
    ASSERT_EQ(r.eval_curve.size(), 2u);
    MujocoEnv env("hopper");
    LoadedPolicy p(out.string(), env.obs_names());
    EXPECT_EQ(p.meta().algo, algo);
    VecF of(11), af(3);
    const EvalResult er = evaluate(
        env,
        [&](const VecD& x, VecD& y) {
          of = x.cast<float>();
          p.act(of, af);
          y = af.cast<double>();
        },
        o.eval_episodes, o.eval_seed);
    EXPECT_EQ(er.mean_return, r.final_return) << algo;
  }
}

TEST(Train, RcfdIsScoredAsServedAndItsBundleScoresTheSame) {
  // the training's evaluation of RCFD goes through the bundle's runtime (diagnosis, repair,
  // causal features), as `rcfd eval --model` and policy_node serve it: the saved bundle, loaded
  // and run the way `rcfd eval` runs it, gives the same return; with repair off it gives the
  // unrepaired score the run reports beside it
  const Dataset d = random_hopper_data(600);
  const fs::path out = tmp("rcfd.rcfd");
  TrainOptions o = small("rcfd", tmp("run_reload_rcfd"));
  o.rcfd.iql.hidden = {32, 32};
  o.rcfd.iql.actor_lr_steps = 1000;
  o.rcfd.encoder_hidden = o.rcfd.decoder_hidden = o.rcfd.actor_hidden = {32};
  o.rcfd.latent = 4;
  o.rcfd.gcan_cfg.steps = 200;
  o.rcfd.gcan_cfg.embed = 8;
  o.rcfd.gcan_cfg.hidden = 16;
  o.rcfd.gcan_cfg.holdout = 0.2;
  o.rcfd.gcan_cfg.false_alarm = 0.2;  // so that the tiny GCAN flags some clean states in evaluation
  const TrainResult r = train_offline(d, o, out.string(), "test");
  ASSERT_EQ(r.eval_curve.size(), 2u);
  ASSERT_FALSE(std::isnan(r.final_unrepaired_normalized));
  MujocoEnv env("hopper");
  LoadedPolicy p(out.string(), env.obs_names());
  ASSERT_NE(p.runtime(), nullptr);
  ASSERT_TRUE(p.runtime()->has_gcan());
  VecF of(11), af(3);
  size_t flagged = 0;
  auto run = [&] {
    p.reset();
    return evaluate(
        env,
        [&](const VecD& x, VecD& y) {
          of = x.cast<float>();
          p.act(of, af);
          flagged += p.diagnosis()->flagged > 0;
          af = af.cwiseMax(-1.0f).cwiseMin(1.0f);
          p.set_last_action(af);
          y = af.cast<double>();
        },
        o.eval_episodes, o.eval_seed, [&](int, const EpisodeResult&) { p.reset(); });
  };
  EXPECT_EQ(run().mean_return, r.final_return);
  EXPECT_GT(flagged, 0u);  // the tiny GCAN flags some clean states, so repair changes what the policy sees
  EXPECT_NE(r.final_normalized, r.final_unrepaired_normalized);  // so the two evaluations differ
  p.set_repair(false);
  EXPECT_EQ(run().mean_normalized, r.final_unrepaired_normalized);
  EXPECT_EQ(Bundle::load(out.string()).meta("rcfd.final_eval_unrepaired_normalized"),
            std::to_string(r.final_unrepaired_normalized));
  // the log has the unrepaired score as its own column
  std::ifstream in(tmp("run_reload_rcfd") / "log.csv");
  std::string header;
  std::getline(in, header);
  EXPECT_NE(header.find(",eval_return,eval_normalized,eval_unrepaired_normalized"), std::string::npos) << header;
}

TEST(Train, JointRcfdRepairsTheLogAsItTrainsAndResumes) {
  // schedule: joint trains the GCAN inside J: the log is repaired at steps 20 and 40, the served
  // bundle carries the calibrated GCAN, and a resumed run repairs again with the loaded GCAN
  const Dataset d = random_hopper_data(600);
  TrainOptions o = small("rcfd", tmp("run_joint"));
  o.rcfd.iql.hidden = {32, 32};
  o.rcfd.iql.actor_lr_steps = 1000;
  o.rcfd.encoder_hidden = o.rcfd.decoder_hidden = o.rcfd.actor_hidden = {32};
  o.rcfd.latent = 4;
  o.rcfd.joint = true;
  o.rcfd.joint_repair_every = 20;
  o.rcfd.gcan_cfg.steps = 20;
  o.rcfd.gcan_cfg.embed = 8;
  o.rcfd.gcan_cfg.hidden = 16;
  o.rcfd.gcan_cfg.batch = 32;
  o.rcfd.gcan_cfg.holdout = 0.2;
  std::vector<std::string> messages;
  o.message = [&](const std::string& m) { messages.push_back(m); };
  auto repairs_reported = [&] {
    size_t n = 0;
    for (const auto& m : messages) n += m.rfind("GCAN: repair at step", 0) == 0;
    return n;
  };
  const TrainResult r = train_offline(d, o, tmp("joint.rcfd").string(), "test");
  EXPECT_FALSE(r.repair_json.empty());
  EXPECT_TRUE(fs::exists(tmp("run_joint") / "repair.json"));
  EXPECT_EQ(repairs_reported(), 2u);  // after 20 and 40 steps
  EXPECT_EQ(Bundle::load(tmp("joint.rcfd").string()).meta("rcfd.repair"), r.repair_json);
  MujocoEnv env("hopper");
  LoadedPolicy p(tmp("joint.rcfd").string(), env.obs_names());
  ASSERT_NE(p.runtime(), nullptr);
  EXPECT_TRUE(p.runtime()->has_gcan());
  // killed after the checkpoint at step 30, resumed: the GCAN's parameters and Adam state come
  // back from the checkpoint, and the log is repaired with them before training goes on
  TrainOptions first = o;
  first.run_dir = tmp("run_joint_resumed").string();
  first.steps = 30;
  train_offline(d, first, tmp("joint_partial.rcfd").string(), "test");
  TrainOptions rest = o;
  rest.run_dir = first.run_dir;
  rest.resume = true;
  messages.clear();
  const TrainResult rr = train_offline(d, rest, tmp("joint_resumed.rcfd").string(), "test");
  EXPECT_EQ(rr.resumed_from, 30);
  EXPECT_EQ(repairs_reported(), 2u);  // at the resume (step 30) and after 40 steps
  const fs::path bad = tmp("bad_schedule.yaml");
  std::ofstream(bad) << "rcfd:\n  schedule: sideways\n";
  try {
    load_train_options(bad.string(), "rcfd");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("rcfd.schedule"), std::string::npos) << e.what();
  }
  std::ofstream(bad) << "rcfd:\n  schedule: joint\n  joint_repair_every: 500\n";
  const TrainOptions j = load_train_options(bad.string(), "rcfd");
  EXPECT_TRUE(j.rcfd.joint);
  EXPECT_EQ(j.rcfd.joint_repair_every, 500);
  // the GCAN's paper-form options: read, and a wrong value names its key and the choices
  std::ofstream(bad) << "rcfd:\n  gcan_queries: features\n  gcan_detection: edges\n  gcan_nodes: transition\n";
  const TrainOptions g = load_train_options(bad.string(), "rcfd");
  EXPECT_EQ(g.rcfd.gcan_cfg.queries, GcanConfig::Queries::kFeatures);
  EXPECT_EQ(g.rcfd.gcan_cfg.detection, GcanConfig::Detection::kEdges);
  EXPECT_EQ(g.rcfd.gcan_cfg.nodes, GcanConfig::Nodes::kTransition);
  for (const char* key : {"gcan_queries", "gcan_detection", "gcan_nodes"}) {
    std::ofstream(bad) << "rcfd:\n  " << key << ": sideways\n";
    try {
      load_train_options(bad.string(), "rcfd");
      FAIL() << key;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(std::string("rcfd.") + key + ": 'sideways', expected"), std::string::npos)
          << e.what();
    }
  }
}

TEST(Train, AResumeWhoseConfigurationTrainsOtherPartsIsRefused) {
  // the checkpoint of an RCFD run with the mask layer, resumed without it (the same parameter
  // names minus the mask nets, so every model tensor is found) and the other way round: the
  // optimizer's moments, stored by position, would land on other parameters
  const Dataset d = random_hopper_data(300);
  auto opts = [](const char* run, double mask) {
    TrainOptions o = small("rcfd", tmp(run));
    o.rcfd.iql.hidden = {32, 32};
    o.rcfd.iql.actor_lr_steps = 1000;
    o.rcfd.encoder_hidden = o.rcfd.decoder_hidden = o.rcfd.actor_hidden = {32};
    o.rcfd.latent = 4;
    o.rcfd.gcan = false;
    o.rcfd.lambda_mask = mask;
    o.eval_every = 0;
    return o;
  };
  for (const double before : {1.0, 0.0}) {
    const char* run = before > 0 ? "run_mask_dropped" : "run_mask_added";
    TrainOptions first = opts(run, before);
    first.steps = 30;
    train_offline(d, first, tmp("mask_partial.rcfd").string(), "test");
    TrainOptions rest = opts(run, 1.0 - before);
    rest.resume = true;
    try {
      train_offline(d, rest, tmp("mask_resumed.rcfd").string(), "test");
      ADD_FAILURE() << "resumed with lambda_mask " << before << " -> " << 1.0 - before;
    } catch (const std::exception& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("checkpoint"), std::string::npos) << before << ": " << what;
      EXPECT_NE(what.find("configuration changed"), std::string::npos) << before << ": " << what;
    }
  }
}

TEST(Train, ResumeIsBitIdenticalToAnUninterruptedRun) {
  const Dataset d = random_hopper_data(500);
  const TrainOptions full = small("iql", tmp("run_full"));
  const TrainResult whole = train_offline(d, full, tmp("full.rcfd").string(), "test");

  TrainOptions first = small("iql", tmp("run_resumed"));
  first.steps = 30;  // "killed" right after the checkpoint at step 30
  train_offline(d, first, tmp("partial.rcfd").string(), "test");
  TrainOptions rest = small("iql", tmp("run_resumed"));
  rest.resume = true;
  const TrainResult r = train_offline(d, rest, tmp("resumed.rcfd").string(), "test");
  EXPECT_EQ(r.resumed_from, 30);
  EXPECT_EQ(actor_values(tmp("full.rcfd").string()), actor_values(tmp("resumed.rcfd").string()));
  // the learning curve too: the evaluation before the interruption (step 30) and the one after
  ASSERT_EQ(whole.eval_curve.size(), 2u);
  EXPECT_EQ(r.eval_curve, whole.eval_curve);
  // resumed again from its last checkpoint (the final step): evaluated once more, listed once
  const TrainResult again = train_offline(d, rest, tmp("resumed2.rcfd").string(), "test");
  EXPECT_EQ(again.resumed_from, 60);
  EXPECT_EQ(again.eval_curve, whole.eval_curve);

  // the log has every step once, in order
  std::ifstream in(tmp("run_resumed") / "log.csv");
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line.rfind("step,time_s,steps_per_s", 0), 0u);
  std::vector<long> steps;
  while (std::getline(in, line)) steps.push_back(std::stol(line.substr(0, line.find(','))));
  EXPECT_EQ(steps, (std::vector<long>{10, 20, 30, 40, 50, 60}));
  EXPECT_TRUE(fs::exists(tmp("run_resumed") / "config.yaml"));
}

// DT and RDT through the one training loop: evaluated as served in MuJoCo (the context and the
// return-to-go counted down), checkpointed, and resumed bit for bit (dropout streams per step,
// RDT's corrected data and error statistics in the checkpoint)
TEST(Train, SequenceModelsTrainEvaluateAndResumeExactly) {
  const Dataset d = random_hopper_data(400);
  for (const std::string algo : {"dt", "rdt"}) {
    SCOPED_TRACE(algo);
    auto opts = [&](const std::string& run) {
      TrainOptions o = small(algo, tmp(run));
      find_algorithm(algo).defaults(o);
      o.run_dir = tmp(run).string();
      o.batch = 8;
      o.eval_episodes = 1;
      o.dt.net.embed = 16;
      o.dt.net.layers = 1;
      o.dt.net.context = 5;
      o.dt.warmup_steps = 10;
      if (algo == "rdt") o.dt.correct_start = 20;  // corrections before and after the checkpoint
      return o;
    };
    const TrainOptions full = opts(algo + "_full");
    const TrainResult rf = train_offline(d, full, tmp(algo + "_full.rcfd").string(), "test");
    ASSERT_EQ(rf.eval_curve.size(), 2u);
    EXPECT_TRUE(std::isfinite(rf.final_normalized));
    TrainOptions first = opts(algo + "_resumed");
    first.steps = 30;
    train_offline(d, first, tmp(algo + "_partial.rcfd").string(), "test");
    TrainOptions rest = opts(algo + "_resumed");
    rest.resume = true;
    const TrainResult rr = train_offline(d, rest, tmp(algo + "_resumed.rcfd").string(), "test");
    EXPECT_EQ(rr.resumed_from, 30);
    EXPECT_EQ(actor_values(tmp(algo + "_full.rcfd").string()), actor_values(tmp(algo + "_resumed.rcfd").string()));
    EXPECT_DOUBLE_EQ(rr.final_return, rf.final_return);
    // the bundle serves the same policy again
    LoadedPolicy p(tmp(algo + "_full.rcfd").string(), d.info.observation_names);
    EXPECT_EQ(p.meta().kind, "decision_transformer");
    EXPECT_TRUE(p.needs_reward());
    EXPECT_EQ(rr.report_json.empty(), algo == "dt");
  }
}

TEST(Train, ConfigErrorsNameFileAndKey) {
  const fs::path p = tmp("bad.yaml");
  std::ofstream(p) << "env: hopper\niql:\n  expectile: 0.8\n  expectil: 0.9\n";
  try {
    load_train_options(p.string(), "iql");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(p.string()), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("unknown key iql.expectil"), std::string::npos) << e.what();
  }
  std::ofstream(p) << "train:\n  batch_size: many\n";
  EXPECT_THROW(load_train_options(p.string(), "bc"), std::invalid_argument);
  EXPECT_THROW(load_train_options(p.string(), "dqn"), std::invalid_argument);
  std::ofstream(p) << "riql:\n  quantile: 0.1\n";
  const TrainOptions o = load_train_options(p.string(), "riql");
  EXPECT_DOUBLE_EQ(o.iql.quantile, 0.1);
  EXPECT_EQ(o.iql.num_critics, 5);  // RIQL default
  EXPECT_TRUE(o.normalize_obs);
}

TEST(Train, RobotConfigsReadLikeOneFileWithEveryDefault) {
  // config/<robot>.yaml names defaults.yaml, sets env and overrides some keys: the resolved
  // configuration equals that of one file holding env and every section of the defaults with the
  // robot's keys set in it (a replaced key keeps its place, a new one comes last in its section)
  const fs::path dir = RCFD_CONFIG_DIR;
  std::ifstream din(dir / "defaults.yaml");
  const std::string defaults((std::istreambuf_iterator<char>(din)), std::istreambuf_iterator<char>());
  for (const std::string robot : {"hopper", "walker2d", "halfcheetah"}) {
    const fs::path whole = tmp(robot + "-whole.yaml");
    std::ofstream(whole) << "env: " << robot << "\n" << defaults;
    const YAML::Node own = YAML::LoadFile((dir / (robot + ".yaml")).string());
    for (const std::string& algo : algorithm_names()) {
      const TrainOptions a = load_train_options((dir / (robot + ".yaml")).string(), algo);
      const TrainOptions b = load_train_options(whole.string(), algo);
      YAML::Node expect = YAML::Load(b.config_text);
      for (auto sec = own.begin(); sec != own.end(); ++sec) {
        if (!sec->second.IsMap()) continue;
        for (auto k = sec->second.begin(); k != sec->second.end(); ++k)
          expect[sec->first.as<std::string>()][k->first.as<std::string>()] = k->second;
      }
      std::ostringstream e;
      e << expect;
      EXPECT_EQ(a.config_text, e.str()) << robot << " " << algo;
      EXPECT_EQ(a.config_text.rfind("env: " + robot + "\n", 0), 0u) << a.config_text.substr(0, 80);
      EXPECT_EQ(a.batch, b.batch);
      EXPECT_EQ(a.normalize_obs, b.normalize_obs);
    }
    // RIQL's per-task table (RIQL_config.py) is in every robot's file, eight cells
    EXPECT_EQ(load_train_options((dir / (robot + ".yaml")).string(), "riql").riql_per_corruption.size(), 8u) << robot;
  }
  // one treatment of states for every algorithm
  for (const std::string& algo : algorithm_names())
    EXPECT_TRUE(load_train_options((dir / "hopper.yaml").string(), algo).normalize_obs) << algo;
}

TEST(Train, RewardNormalisationScalesByTheSpreadOfEpisodeReturns) {
  Dataset d;
  d.reset(1, 1, 6);
  const VecF z = VecF::Zero(1);
  // episode 0 returns 3, episode 1 returns -2, episode 2 (unfinished) returns 7
  const float r[] = {1, 2, -2, 3, 4};
  const uint32_t ep[] = {0, 0, 1, 2, 2};
  for (int i = 0; i < 5; ++i) d.push(z, z, r[i], z, false, i == 1 || i == 2, ep[i], 0);
  d.shrink();
  double lo = 0, hi = 0;
  EXPECT_DOUBLE_EQ(reward_normalization_scale(d, &lo, &hi), 1000.0 / 9.0);
  EXPECT_DOUBLE_EQ(lo, -2.0);
  EXPECT_DOUBLE_EQ(hi, 7.0);
  Dataset one;
  one.reset(1, 1, 2);
  one.push(z, z, 1.0f, z, false, false, 0, 0);
  one.push(z, z, 2.0f, z, true, false, 0, 1);
  one.shrink();
  try {
    reward_normalization_scale(one);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("normalize_reward"), std::string::npos) << e.what();
  }
}

TEST(Train, NormalisedRewardsMakeTrainingBlindToTheRewardsUnit) {
  // with normalize_reward, a log whose rewards are 4x larger trains the same policy bit for bit
  // (x4 is exact in floating point); without it the policies differ
  const Dataset d = random_hopper_data(500);
  Dataset big = d;
  big.rew *= 4.0f;
  auto train = [&](const Dataset& data, bool norm, const std::string& name) {
    TrainOptions o = small("iql", tmp("run_rnorm_" + name));
    o.eval_every = 0;
    o.normalize_reward = norm;
    const TrainResult r = train_offline(data, o, tmp(name + ".rcfd").string(), "test");
    if (norm) {
      EXPECT_NE(r.report_json.find("reward_normalization"), std::string::npos) << r.report_json;
      EXPECT_TRUE(fs::exists(tmp("run_rnorm_" + name) / "report.json"));
    } else {
      EXPECT_EQ(r.report_json, "");
    }
    return actor_values(tmp(name + ".rcfd").string());
  };
  EXPECT_EQ(train(d, true, "n1"), train(big, true, "n4"));
  EXPECT_NE(train(d, false, "r1"), train(big, false, "r4"));
}

TEST(Train, RiqlTakesItsPerCorruptionSettingFromTheRecords) {
  std::vector<RiqlCorruptionSetting> table = {
      {"random", "obs", 0.1, 0.25, 3}, {"random", "rew", 1.0, -1, 0}, {"adversarial", "obs", 1.0, 0.25, 5}};
  auto rec = [](const char* field, const char* mode) {
    CorruptionEntry e;
    e.field = field;
    e.mode = mode;
    return e;
  };
  const std::vector<CorruptionEntry> obs_and_rew = {rec("reward", "random"), rec("observation", "random")};
  const std::vector<CorruptionEntry> adv_obs = {rec("next_observation", "adversarial"),
                                                rec("observation", "adversarial")};
  const std::vector<CorruptionEntry> act = {rec("action", "random")};
  EXPECT_EQ(riql_setting_for(table, &obs_and_rew), &table[0]);  // obs before rew, as RIQL's if-chain
  EXPECT_EQ(riql_setting_for(table, &adv_obs), &table[2]);
  EXPECT_EQ(riql_setting_for(table, &act), nullptr);  // no such cell: the section's values
  EXPECT_EQ(riql_setting_for(table, nullptr), nullptr);
  // read from a config, applied in training and reported
  const fs::path p = tmp("riql_table.yaml");
  std::ofstream(p) << "env: hopper\nriql:\n  huber_sigma: 1.0\n  per_corruption:\n    random:\n"
                      "      obs: {huber_sigma: 0.1, quantile: 0.25, num_critics: 3}\n";
  TrainOptions o = load_train_options(p.string(), "riql");
  ASSERT_EQ(o.riql_per_corruption.size(), 1u);
  EXPECT_EQ(o.riql_per_corruption[0].num_critics, 3);
  const TrainOptions s = small("riql", tmp("run_riql_cell"));
  o.steps = 20, o.batch = s.batch, o.eval_every = 0, o.eval_episodes = 1, o.run_dir = s.run_dir,
  o.iql.hidden = {32, 32};
  o.truth = &obs_and_rew;
  const TrainResult r = train_offline(random_hopper_data(300), o, tmp("riql_cell.rcfd").string(), "test");
  EXPECT_NE(r.report_json.find("\"riql_setting\""), std::string::npos) << r.report_json;
  EXPECT_NE(r.report_json.find("\"num_critics\":3"), std::string::npos) << r.report_json;
  EXPECT_NE(r.report_json.find("random obs"), std::string::npos) << r.report_json;
  // mistakes name the cell
  std::ofstream(p) << "riql:\n  per_corruption:\n    random:\n      observations: {quantile: 0.1}\n";
  try {
    load_train_options(p.string(), "riql");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("riql.per_corruption.random: unknown element 'observations'"),
              std::string::npos)
        << e.what();
  }
  std::ofstream(p) << "riql:\n  per_corruption:\n    random:\n      obs: {sigma: 0.1}\n";
  try {
    load_train_options(p.string(), "riql");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("unknown key riql.per_corruption.random.obs.sigma"), std::string::npos)
        << e.what();
  }
  std::ofstream(p) << "iql:\n  per_corruption: {}\n";  // IQL has no such table
  EXPECT_THROW(load_train_options(p.string(), "iql"), std::invalid_argument);
  std::ofstream(p) << "dt:\n  normalize_reward: true\n";  // returns-to-go keep their units
  EXPECT_THROW(load_train_options(p.string(), "dt"), std::invalid_argument);
}

TEST(Train, RobotKeysOverrideTheDefaultsKeyByKey) {
  const fs::path d = tmp("defaults.yaml"), r = tmp("robot.yaml");
  std::ofstream(d) << "train:\n  batch_size: 64\n  eval_episodes: 3\niql:\n  beta: 3.0\n  expectile: 0.7\n";
  std::ofstream(r) << "defaults: defaults.yaml\nenv: hopper\niql:\n  beta: 10.0\n";
  const TrainOptions o = load_train_options(r.string(), "iql");
  EXPECT_DOUBLE_EQ(o.iql.beta, 10.0);      // the robot's
  EXPECT_DOUBLE_EQ(o.iql.expectile, 0.7);  // the defaults'
  EXPECT_EQ(o.batch, 64);
  EXPECT_EQ(o.eval_episodes, 3);
  // a misspelt override is refused like any unknown key, naming the robot file
  std::ofstream(r) << "defaults: defaults.yaml\niql:\n  betta: 10.0\n";
  try {
    load_train_options(r.string(), "iql");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("unknown key iql.betta"), std::string::npos) << e.what();
  }
  // a defaults file that is not there is named
  std::ofstream(r) << "defaults: nowhere.yaml\nenv: hopper\n";
  try {
    load_train_options(r.string(), "iql");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("nowhere.yaml: no such file"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(r.string()), std::string::npos) << e.what();
  }
}

TEST(Registry, EveryAlgorithmIsFoundByNameAndUnknownOnesAreListed) {
  const std::vector<std::string> names = algorithm_names();
  EXPECT_EQ(names, (std::vector<std::string>{"bc", "iql", "riql", "cql", "edac", "rcfd", "dt", "rdt"}));
  for (const auto& n : names) EXPECT_EQ(find_algorithm(n).name, n);
  try {
    find_algorithm("dqn");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "unknown algorithm 'dqn': expected bc, iql, riql, cql, edac, rcfd, dt or rdt");
  }
}

TEST(Bc, LearnsTheBehaviourMean) {
  // behaviour a = 0.5 s + noise: BC's deterministic actor should output 0.5 s
  BcConfig cfg;
  cfg.obs_dim = 1;
  cfg.act_dim = 1;
  cfg.hidden = {32, 32};
  cfg.lr = 1e-3;
  Bc bc(cfg, 0);
  Rng rng(3);
  Batch b;
  for (int i = 0; i < 1500; ++i) {
    b.obs.resize(1, 128);
    rng.fill_uniform(b.obs, -1, 1);
    MatF noise(1, 128);
    rng.fill_uniform(noise, -0.2, 0.2);
    b.act = 0.5f * b.obs + noise;
    bc.update(b);
  }
  VecF s(1), a(1);
  double err = 0;
  for (int k = 0; k <= 10; ++k) {
    s(0) = -0.8f + 0.16f * k;
    bc.act(s, a);
    err += std::abs(a(0) - 0.5f * s(0));
  }
  EXPECT_LT(err / 11, 0.05);
}

TEST(Policy, RefusesAMismatchedRobot) {
  const Dataset d = random_hopper_data(200);
  TrainOptions o = small("bc", tmp("run_mismatch"));
  o.steps = 10;
  train_offline(d, o, tmp("m.rcfd").string(), "test");
  MujocoEnv walker("walker2d");
  try {
    LoadedPolicy p(tmp("m.rcfd").string(), walker.obs_names());
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("does not match the robot's observation channels"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("thigh_left_joint/position"), std::string::npos) << e.what();
  }
}
