// rcfd_core: the algorithm table of `rcfd train`.
#include "rcfd_core/pipeline/registry.h"

#include <algorithm>
#include <nlohmann/json.hpp>

#include "config_section.h"
#include "rcfd_core/algorithms/bc.h"
#include "rcfd_core/algorithms/cql.h"
#include "rcfd_core/algorithms/dt.h"
#include "rcfd_core/algorithms/edac.h"
#include "rcfd_core/algorithms/iql.h"
#include "rcfd_core/autodiff/seed.h"
#include "rcfd_core/pipeline/train.h"
#include "rcfd_stage.h"

namespace rcfd {

namespace {

// RIQL defaults (RIQL_config.py): N = 5, sigma = 1, alpha = 0.25, EDAC-style critic init
void use_riql_value_learning(IqlConfig& c) {
  c.num_critics = 5;
  c.huber_sigma = 1.0;
  c.quantile = 0.25;
  c.clip_target = true;
  c.edac_init = true;
}

// keys every RL algorithm's section has
template <typename Config>
void rl_keys(ConfigSection& s, Config& c) {
  s.key("hidden", c.hidden);
  s.key("gamma", c.gamma);
  s.key("tau", c.tau);
}

// the value-learning keys of IQL, RIQL and RCFD (RCFD names the learning rate value_lr)
void iql_keys(ConfigSection& s, IqlConfig& c, const char* lr_key) {
  rl_keys(s, c);
  s.key(lr_key, c.lr);
  s.key("expectile", c.expectile);
  s.key("beta", c.beta);
  s.key("max_weight", c.max_weight);
  s.key("num_critics", c.num_critics);
  s.key("actor_lr_steps", c.actor_lr_steps);
}

void no_defaults(TrainOptions&) {}

// an algorithm whose config only needs the log's dimensions filled in
template <typename Algo, typename Config>
AlgorithmSetup make_sized(Config c, const Dataset& d, const TrainOptions& o) {
  c.obs_dim = d.obs_dim();
  c.act_dim = d.act_dim();
  return {std::make_unique<Algo>(c, derive_seed(o.seed, SeedPurpose::kAlgorithm)), nullptr};
}

// ---- bc ----
void bc_section(ConfigSection& s, TrainOptions& o) {
  s.key("hidden", o.bc.hidden);
  s.key("lr", o.bc.lr);
}
AlgorithmSetup bc_make(const Dataset& d, const TrainOptions& o, TrainResult&) { return make_sized<Bc>(o.bc, d, o); }

// the IQL paper's reward normalisation, for the algorithms that learn values from rewards
void reward_key(ConfigSection& s, TrainOptions& o) { s.key("normalize_reward", o.normalize_reward); }

// riql.per_corruption: {random|adversarial: {obs|act|rew|dyn: {huber_sigma, quantile, num_critics}}}
std::vector<RiqlCorruptionSetting> read_per_corruption(const YAML::Node& n, const ConfigSection& s) {
  std::vector<RiqlCorruptionSetting> table;
  const std::string at = s.name() + ".per_corruption";
  if (!n.IsMap()) s.error(at + ": expected a mapping of corruption modes (random, adversarial)");
  for (auto m = n.begin(); m != n.end(); ++m) {
    const auto mode = m->first.as<std::string>();
    if (mode != "random" && mode != "adversarial")
      s.error(at + ": unknown corruption mode '" + mode + "' (known: random, adversarial)");
    if (!m->second.IsMap()) s.error(at + "." + mode + ": expected a mapping of elements (obs, act, rew, dyn)");
    for (auto e = m->second.begin(); e != m->second.end(); ++e) {
      RiqlCorruptionSetting c;
      c.mode = mode;
      c.element = e->first.as<std::string>();
      const std::string cell = at + "." + mode + "." + c.element;
      if (c.element != "obs" && c.element != "act" && c.element != "rew" && c.element != "dyn")
        s.error(at + "." + mode + ": unknown element '" + c.element + "' (known: obs, act, rew, dyn)");
      if (!e->second.IsMap()) s.error(cell + ": expected a mapping (huber_sigma, quantile, num_critics)");
      ConfigSection v(e->second, s.path(), cell);
      v.key("huber_sigma", c.huber_sigma);
      v.key("quantile", c.quantile);
      v.key("num_critics", c.num_critics);
      v.refuse_unknown();
      if (e->second["huber_sigma"] && !(c.huber_sigma > 0)) s.error(cell + ".huber_sigma must be positive");
      if (e->second["quantile"] && !(c.quantile >= 0 && c.quantile <= 1)) s.error(cell + ".quantile must be in [0, 1]");
      if (e->second["num_critics"] && c.num_critics < 1) s.error(cell + ".num_critics must be >= 1");
      table.push_back(c);
    }
  }
  return table;
}

// ---- iql, riql ----
void iql_section(ConfigSection& s, TrainOptions& o) {
  iql_keys(s, o.iql, "lr");
  reward_key(s, o);
}
void riql_defaults(TrainOptions& o) {
  use_riql_value_learning(o.iql);
  o.normalize_obs = true;
}
void riql_section(ConfigSection& s, TrainOptions& o) {
  iql_keys(s, o.iql, "lr");
  s.key("quantile", o.iql.quantile);
  s.key("huber_sigma", o.iql.huber_sigma);
  s.key("clip_target", o.iql.clip_target);
  reward_key(s, o);
  if (const YAML::Node t = s.child("per_corruption")) o.riql_per_corruption = read_per_corruption(t, s);
}
AlgorithmSetup iql_make_named(const Dataset& d, const TrainOptions& o, const char* name) {
  IqlConfig c = o.iql;
  c.obs_dim = d.obs_dim();
  c.act_dim = d.act_dim();
  if (c.actor_lr_steps <= 0) c.actor_lr_steps = o.steps;
  return {std::make_unique<IqlAlgorithm>(c, derive_seed(o.seed, SeedPurpose::kAlgorithm), name), nullptr};
}
AlgorithmSetup iql_make(const Dataset& d, const TrainOptions& o, TrainResult&) { return iql_make_named(d, o, "iql"); }
// RIQL with the cell of its per-task table that matches the log's corruption, as RIQL's code
// picks it from its corruption flags
AlgorithmSetup riql_make(const Dataset& d, const TrainOptions& o, TrainResult&) {
  const RiqlCorruptionSetting* cell = riql_setting_for(o.riql_per_corruption, o.truth);
  if (!cell) return iql_make_named(d, o, "riql");
  TrainOptions t = o;
  if (cell->huber_sigma > 0) t.iql.huber_sigma = cell->huber_sigma;
  if (cell->quantile >= 0) t.iql.quantile = cell->quantile;
  if (cell->num_critics > 0) t.iql.num_critics = cell->num_critics;
  if (o.message)
    o.message("riql: per_corruption setting for " + cell->mode + " " + cell->element +
              " corruption (from the log's CorruptionRecords): huber_sigma " + std::to_string(t.iql.huber_sigma) +
              ", quantile " + std::to_string(t.iql.quantile) + ", num_critics " + std::to_string(t.iql.num_critics));
  AlgorithmSetup setup = iql_make_named(d, t, "riql");
  setup.report["riql_setting"] = {{"corruption", cell->mode + " " + cell->element},
                                  {"huber_sigma", t.iql.huber_sigma},
                                  {"quantile", t.iql.quantile},
                                  {"num_critics", t.iql.num_critics}};
  return setup;
}

// ---- cql ----
void cql_section(ConfigSection& s, TrainOptions& o) {
  rl_keys(s, o.cql);
  reward_key(s, o);
  s.key("critic_lr", o.cql.critic_lr);
  s.key("actor_lr", o.cql.actor_lr);
  s.key("alpha_lr", o.cql.alpha_lr);
  s.key("cql_alpha", o.cql.cql_alpha);
  s.key("n_actions", o.cql.n_actions);
  s.key("temperature", o.cql.temperature);
}
AlgorithmSetup cql_make(const Dataset& d, const TrainOptions& o, TrainResult&) { return make_sized<Cql>(o.cql, d, o); }

// ---- edac ----
void edac_section(ConfigSection& s, TrainOptions& o) {
  rl_keys(s, o.edac);
  reward_key(s, o);
  s.key("lr", o.edac.lr);
  s.key("num_critics", o.edac.num_critics);
  s.key("eta", o.edac.eta);
}
AlgorithmSetup edac_make(const Dataset& d, const TrainOptions& o, TrainResult&) {
  return make_sized<Edac>(o.edac, d, o);
}

// ---- rcfd ----
void rcfd_defaults(TrainOptions& o) { o.normalize_obs = true; }  // the encoder sees normalised states

void rcfd_gcan_keys(ConfigSection& s, GcanConfig& g) {
  s.key("lambda_consistency", g.lambda_consistency);
  s.key("gcan_steps", g.steps);
  s.key("gcan_batch", g.batch);
  s.key("gcan_window", g.window);
  s.key("gcan_embed", g.embed);
  s.key("gcan_heads", g.heads);
  s.key("gcan_key_dim", g.key_dim);
  s.key("gcan_hidden", g.hidden);
  s.key("gcan_lr", g.lr);
  s.key("gcan_lambda_dag", g.lambda_dag);
  s.key("gcan_lambda_sparse", g.lambda_sparse);
  s.key("gcan_lambda_prior", g.lambda_prior);
  s.key("gcan_lambda_kl", g.lambda_kl);
  s.key("gcan_edge_weight", g.edge_weight);
  s.key("gcan_false_alarm", g.false_alarm);
  s.key("gcan_trim", g.trim);
  s.named("gcan_queries", g.queries, gcan_queries_name, parse_gcan_queries);
  s.named("gcan_detection", g.detection, gcan_detection_name, parse_gcan_detection);
  s.named("gcan_nodes", g.nodes, gcan_nodes_name, parse_gcan_nodes);
}

void rcfd_section(ConfigSection& s, TrainOptions& o) {
  RcfdConfig& r = o.rcfd;
  iql_keys(s, r.iql, "value_lr");
  reward_key(s, o);
  bool robust = false;
  s.key("robust_value", robust);
  if (robust) use_riql_value_learning(r.iql);
  s.key("lr", r.lr);
  s.key("latent", r.latent);
  s.key("encoder_hidden", r.encoder_hidden);
  s.key("decoder_hidden", r.decoder_hidden);
  s.key("actor_hidden", r.actor_hidden);
  s.key("lambda_cause", r.lambda_cause);
  s.key("lambda_contrastive", r.lambda_contrastive);
  s.key("lambda_vae", r.lambda_vae);
  s.key("kl_weight", r.kl_weight);
  s.key("lambda_independence", r.lambda_independence);
  s.key("lambda_dynamics", r.lambda_dynamics);
  s.key("hsic_samples", r.hsic_samples);
  s.key("lambda_capacity", r.lambda_capacity);
  s.key("n_capacity", r.n_capacity);
  s.key("lambda_variance", r.lambda_variance);
  s.key("dynamics_hidden", r.dynamics_hidden);
  s.key("lambda_mask", r.lambda_mask);
  s.key("mask_hidden", r.mask_hidden);
  s.key("lambda_conditional_prior", r.lambda_conditional_prior);
  s.key("prior_hidden", r.prior_hidden);
  if (r.lambda_mask < 0) s.error("rcfd.lambda_mask must be >= 0");
  if (r.lambda_conditional_prior < 0) s.error("rcfd.lambda_conditional_prior must be >= 0");
  for (int h : r.mask_hidden)
    if (h < 1) s.error("rcfd.mask_hidden: every width must be positive");
  for (int h : r.prior_hidden)
    if (h < 1) s.error("rcfd.prior_hidden: every width must be positive");
  s.key("intervention_prob", r.intervention_prob);
  s.key("intervention_noise", r.intervention_noise);
  s.key("temperature", r.temperature);
  s.key("disentangle", r.disentangle);
  s.key("perturbation", r.perturbation);
  s.key("gcan", r.gcan);
  s.key("awr", r.awr);
  s.key("duplicates", r.gcan_cfg.duplicates);
  s.key("action_check", r.action_check);
  s.key("action_check_without_duplicates", r.action_check_without_duplicates);
  s.named("action_check_model", r.gcan_cfg.action_check_model, action_check_model_name, parse_action_check_model);
  s.key("action_check_hidden", r.gcan_cfg.action_check_hidden);
  s.key("action_check_steps", r.gcan_cfg.action_check_steps);
  if (r.gcan_cfg.action_check_steps < 1) s.error("rcfd.action_check_steps must be positive");
  for (int h : r.gcan_cfg.action_check_hidden)
    if (h < 1) s.error("rcfd.action_check_hidden: every width must be positive");
  std::string schedule = r.joint ? "joint" : "staged";
  s.key("schedule", schedule);
  if (schedule != "joint" && schedule != "staged")
    s.error("rcfd.schedule: '" + schedule + "', expected joint or staged");
  r.joint = schedule == "joint";
  s.key("joint_repair_every", r.joint_repair_every);
  if (r.joint_repair_every < 1) s.error("rcfd.joint_repair_every must be positive");
  s.key("joint_input_gradient", r.joint_input_gradient);
  rcfd_gcan_keys(s, r.gcan_cfg);
  if (r.latent < 1) s.error("rcfd.latent must be positive");
  if (r.gcan_cfg.false_alarm <= 0 || r.gcan_cfg.false_alarm >= 1) s.error("rcfd.gcan_false_alarm must be in (0, 1)");
  if (r.gcan_cfg.window < 2) s.error("rcfd.gcan_window must be at least 2");
  if (r.gcan_cfg.trim < 0 || r.gcan_cfg.trim >= 1) s.error("rcfd.gcan_trim must be in [0, 1)");
  if (r.gcan_cfg.lambda_kl < 0) s.error("rcfd.gcan_lambda_kl must be >= 0 (0 turns the KL term off)");
}

// ---- dt, rdt ----
// plain DT as RDT's own DT baseline (algos/DT.py): batch 64, lr 1e-4, no embedding dropout;
// states normalised as every other algorithm here
void dt_defaults(TrainOptions& o) {
  o.normalize_obs = true;
  o.batch = 64;
  o.dt = DtConfig{};
  o.dt.net.embedding_dropout = 0.0;
}
// RDT.py's defaults: embedding dropout 0.2, prediction dropout 0.1, a reward head, Gaussian
// weights c = 1 on the action and reward losses, the reward loss at weight 1, corrections of
// actions and rewards at z = 6 from half the run on, every step
void rdt_defaults(TrainOptions& o) {
  dt_defaults(o);
  DtConfig& c = o.dt;
  c.robust = true;
  c.net.embedding_dropout = 0.2;
  c.net.prediction_dropout = 0.1;
  c.net.reward_head = true;
  c.action_weight_coef = 1.0;
  c.reward_weight_coef = 1.0;
  c.reward_loss = 1.0;
  c.correct_actions_z = 6.0;
  c.correct_rewards_z = 6.0;
  c.correct_start = -1;
}
void dt_section(ConfigSection& s, TrainOptions& o) {
  DtConfig& c = o.dt;
  s.key("batch_size", o.batch);
  s.key("embed", c.net.embed);
  s.key("layers", c.net.layers);
  s.key("heads", c.net.heads);
  s.key("context", c.net.context);
  s.key("max_steps", c.net.max_steps);
  s.key("embedding_dropout", c.net.embedding_dropout);
  s.key("residual_dropout", c.net.residual_dropout);
  s.key("prediction_dropout", c.net.prediction_dropout);
  s.key("reward_head", c.net.reward_head);
  s.key("lr", c.lr);
  s.key("weight_decay", c.weight_decay);
  s.key("warmup_steps", c.warmup_steps);
  s.key("clip_grad", c.clip_grad);
  s.key("reward_scale", c.reward_scale);
  s.key("target_return", c.target_return);
  s.key("action_weight_coef", c.action_weight_coef);
  s.key("reward_weight_coef", c.reward_weight_coef);
  s.key("reward_loss", c.reward_loss);
  s.key("correct_actions_z", c.correct_actions_z);
  s.key("correct_rewards_z", c.correct_rewards_z);
  s.key("correct_start", c.correct_start);
  s.key("correct_every", c.correct_every);
  const std::string n = c.robust ? "rdt" : "dt";
  if (c.net.embed < 1 || c.net.layers < 1 || c.net.context < 1 || c.net.max_steps < 1)
    s.error(n + ": embed, layers, context and max_steps must be positive");
  if (c.net.heads < 1 || c.net.embed % c.net.heads != 0) s.error(n + ".heads must divide " + n + ".embed");
  for (double p : {c.net.embedding_dropout, c.net.residual_dropout, c.net.prediction_dropout})
    if (p < 0 || p >= 1) s.error(n + ": dropout probabilities must be in [0, 1)");
  if ((c.reward_loss > 0 || c.correct_rewards_z > 0) && !c.net.reward_head)
    s.error(n + ": reward_loss and correct_rewards_z need reward_head: true");
  if (c.correct_every < 1) s.error(n + ".correct_every must be positive");
}
// target_return 0: the first of the two targets CORL's and RDT's DT evaluate each gym robot with
// (hopper 3600, walker2d 5000, halfcheetah 12000); for another robot, the best episode return
// of its log
double default_target_return(const Dataset& d, const TrainOptions& o) {
  const std::string robot = o.robot.empty() ? d.info.env : o.robot;
  if (robot == "hopper") return 3600;
  if (robot == "walker2d") return 5000;
  if (robot == "halfcheetah") return 12000;
  const std::vector<double> r = d.episode_returns();
  if (r.empty())
    throw std::invalid_argument(o.algo + ": the log has no complete episode to take a target return from: set " +
                                o.algo + ".target_return");
  return *std::max_element(r.begin(), r.end());
}
AlgorithmSetup dt_make(const Dataset& d, const TrainOptions& o, TrainResult&) {
  DtConfig c = o.dt;
  c.net.obs_dim = d.obs_dim();
  c.net.act_dim = d.act_dim();
  if (c.target_return == 0) c.target_return = default_target_return(d, o);
  if (o.message)
    o.message(o.algo + ": conditioned on return " + std::to_string(c.target_return) + " (" +
              (o.dt.target_return == 0 ? "the robot's default" : "the config's") + ")");
  if (c.correct_start < 0) c.correct_start = o.steps / 2;
  VecF mean = VecF::Zero(d.obs_dim()), sd = VecF::Ones(d.obs_dim());
  if (o.normalize_obs) obs_stats(d, mean, sd);  // as the training loop normalises (and the bundle)
  return {std::make_unique<DecisionTransformer>(c, d, mean, sd, derive_seed(o.seed, SeedPurpose::kAlgorithm), o.truth),
          nullptr};
}

const std::vector<AlgorithmEntry>& table() {
  static const std::vector<AlgorithmEntry> t = {
      {"bc", no_defaults, bc_section, bc_make},         {"iql", no_defaults, iql_section, iql_make},
      {"riql", riql_defaults, riql_section, riql_make}, {"cql", no_defaults, cql_section, cql_make},
      {"edac", no_defaults, edac_section, edac_make},   {"rcfd", rcfd_defaults, rcfd_section, make_rcfd_setup},
      {"dt", dt_defaults, dt_section, dt_make},         {"rdt", rdt_defaults, dt_section, dt_make},
  };
  return t;
}

}  // namespace

std::vector<std::string> algorithm_names() {
  std::vector<std::string> n;
  for (const auto& e : table()) n.push_back(e.name);
  return n;
}

const AlgorithmEntry& find_algorithm(const std::string& name) {
  for (const auto& e : table())
    if (e.name == name) return e;
  const auto n = algorithm_names();
  std::string list;
  for (size_t i = 0; i < n.size(); ++i) list += (i == 0 ? "" : i + 1 == n.size() ? " or " : ", ") + n[i];
  throw std::invalid_argument("unknown algorithm '" + name + "': expected " + list);
}

}  // namespace rcfd
