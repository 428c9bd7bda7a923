// rcfd_core: Decision Transformer and Robust Decision Transformer.
#include "rcfd_core/algorithms/dt.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

#include "rcfd_core/autodiff/seed.h"
#include "rcfd_core/rcfd/episode_index.h"

namespace rcfd {

void RunningMoments::update(const std::vector<double>& xs) {
  if (xs.empty()) return;
  const double n = static_cast<double>(xs.size());
  double m = 0, v = 0;
  for (double x : xs) m += x;
  m /= n;
  for (double x : xs) v += (x - m) * (x - m);
  v /= n;
  // baselines' update_mean_var_count_from_moments
  const double delta = m - mean, tot = count + n;
  const double m2 = var * count + v * n + delta * delta * count * n / tot;
  mean += delta * n / tot;
  var = m2 / tot;
  count = tot;
}

namespace {

std::string num(double v) {
  std::ostringstream s;
  s << std::setprecision(17) << v;
  return s.str();
}

std::vector<uint8_t> truth_mask(const std::vector<CorruptionEntry>* truth, const char* field, Eigen::Index n) {
  if (!truth) return {};
  std::vector<uint8_t> m(static_cast<size_t>(n), 0);
  for (const auto& e : *truth)
    if (e.field == field && e.index < n) m[e.index] = 1;
  return m;
}

}  // namespace

DecisionTransformer::DecisionTransformer(const DtConfig& cfg, const Dataset& log, const VecF& obs_mean,
                                         const VecF& obs_std, uint64_t seed, const std::vector<CorruptionEntry>* truth)
    : cfg_(cfg),
      log_(log),
      seed_(seed),
      net_("dt", cfg.net),
      acts_("data.actions", log.act_dim(), log.size()),
      rews_("data.rewards", 1, log.size()),
      moments_("data.correction_moments", 2, 4),
      act_done_("data.actions_corrected", 1, log.size()),
      rew_done_("data.rewards_corrected", 1, log.size()) {
  if (cfg.net.obs_dim != log.obs_dim() || cfg.net.act_dim != log.act_dim())
    throw std::invalid_argument("dt: the network is for " + std::to_string(cfg.net.obs_dim) + " observations and " +
                                std::to_string(cfg.net.act_dim) + " actions, the log has " +
                                std::to_string(log.obs_dim()) + " and " + std::to_string(log.act_dim()));
  if (cfg.target_return == 0 || !std::isfinite(cfg.target_return))
    throw std::invalid_argument("dt: target_return must be set (the return the served policy asks for)");
  if ((cfg.reward_loss > 0 || cfg.correct_rewards_z > 0) && !cfg.net.reward_head)
    throw std::invalid_argument("dt: reward_loss and correct_rewards_z need the reward head (reward_head: true)");
  if (cfg.correct_every < 1) throw std::invalid_argument("dt: correct_every must be at least 1");
  Rng rng(derive_seed(seed, SeedPurpose::kAlgorithm));
  net_.init(rng);
  net_.collect(params_);
  AdamConfig ac;
  ac.lr = cfg.lr;
  ac.beta1 = cfg.beta1;
  ac.beta2 = cfg.beta2;
  ac.weight_decay = cfg.weight_decay;
  ac.decoupled = true;
  opt_ = Adam(params_, ac);
  // the trajectory view: each transition's successor in its episode, its episode's first
  // transition and its return-to-go
  obs_n_ = (log.obs.colwise() - obs_mean).array().colwise() / obs_std.array();
  acts_.value = log.act.leftCols(log.size());
  rews_.value = log.rew.leftCols(log.size());
  moments_.value.setZero();
  moments_.value.col(1).setOnes();                              // var
  moments_.value.col(2).setConstant(static_cast<float>(1e-4));  // count
  const EpisodeIndex ep(log);
  const auto n = static_cast<size_t>(log.size());
  next_.resize(n);
  head_.resize(n);
  rtg_.assign(n, 0.0f);
  for (size_t i = 0; i < n; ++i) next_[i] = ep.next(static_cast<int64_t>(i));
  for (size_t i = 0; i < n; ++i) {
    if (ep.prev(static_cast<int64_t>(i)) >= 0) continue;
    for (int64_t j = static_cast<int64_t>(i); j >= 0; j = next_[static_cast<size_t>(j)])
      head_[static_cast<size_t>(j)] = static_cast<int64_t>(i);
    recompute_returns(static_cast<int64_t>(i));
  }
  act_truth_ = truth_mask(truth, "action", log.size());
  rew_truth_ = truth_mask(truth, "reward", log.size());
}

ParamList DecisionTransformer::state_params() {
  ParamList p = params_;
  for (ParamF* q : {&acts_, &rews_, &moments_, &act_done_, &rew_done_}) p.push_back(q);
  return p;
}

// returns-to-go of the episode that starts at `head`, from the (corrected) rewards
void DecisionTransformer::recompute_returns(int64_t head) {
  std::vector<int64_t> chain;
  for (int64_t j = head; j >= 0; j = next_[static_cast<size_t>(j)]) chain.push_back(j);
  double g = 0;
  for (auto it = chain.rbegin(); it != chain.rend(); ++it) {
    g += rews_.value(0, *it);
    rtg_[static_cast<size_t>(*it)] = static_cast<float>(g);
  }
}

void DecisionTransformer::fill_windows(const Batch& b) {
  const int K = cfg_.net.context, od = log_.obs_dim(), ad = log_.act_dim();
  const Eigen::Index B = b.size(), n = B * K;
  s_.setZero(od, n);
  a_.setZero(ad, n);
  r_.setZero(1, n);
  g_.setZero(1, n);
  mask_.setZero(1, n);
  t_.assign(static_cast<size_t>(n), 0);
  src_.assign(static_cast<size_t>(n), -1);
  const auto scale = static_cast<float>(cfg_.reward_scale);
  for (Eigen::Index j = 0; j < B; ++j) {
    int64_t i = b.index[static_cast<size_t>(j)];
    for (int k = 0; k < K && i >= 0; ++k, i = next_[static_cast<size_t>(i)]) {
      const Eigen::Index c = j * K + k;
      s_.col(c) = obs_n_.col(i);
      a_.col(c) = acts_.value.col(i);
      r_(0, c) = rews_.value(0, i) * scale;
      g_(0, c) = rtg_[static_cast<size_t>(i)] * scale;
      mask_(0, c) = 1.0f;
      t_[static_cast<size_t>(c)] = static_cast<int>(log_.step[static_cast<size_t>(i)]);
      src_[static_cast<size_t>(c)] = i;
    }
  }
}

CorrectionStats DecisionTransformer::stats(Field f) const {
  const int row = f;
  const ParamF& done = f == kActions ? act_done_ : rew_done_;
  const std::vector<uint8_t>& truth = f == kActions ? act_truth_ : rew_truth_;
  CorrectionStats s;
  s.flagged = static_cast<int64_t>(moments_.value(row, 3));
  for (Eigen::Index i = 0; i < done.value.cols(); ++i) s.transitions += done.value(0, i) > 0 ? 1 : 0;
  if (!truth.empty()) {
    s.true_positives = 0;
    s.corrupted = 0;
    for (size_t i = 0; i < truth.size(); ++i) {
      s.corrupted += truth[i];
      s.true_positives += truth[i] && done.value(0, static_cast<Eigen::Index>(i)) > 0 ? 1 : 0;
    }
  }
  return s;
}

// RDT's iterative correction of one field: the error of each real token, its z-score against the
// running statistics; outliers (when testing) are replaced by the prediction in the training
// data; then the statistics take in this batch's errors
void DecisionTransformer::correct(Field f, const MatF& pred, double z, bool test) {
  const bool rewards = f == kRewards;
  const int row = f;
  const MatF& logged = rewards ? r_ : a_;
  ParamF& store = rewards ? rews_ : acts_;
  ParamF& done = rewards ? rew_done_ : act_done_;
  std::vector<double> errs;
  errs.reserve(static_cast<size_t>(pred.cols()));
  RunningMoments m{moments_.value(row, 0), moments_.value(row, 1), moments_.value(row, 2)};
  const double sd = std::sqrt(std::max(m.var, 1e-12));
  int64_t flagged = 0;
  for (Eigen::Index c = 0; c < pred.cols(); ++c) {
    const int64_t i = src_[static_cast<size_t>(c)];
    if (i < 0) continue;
    const double e = (pred.col(c) - logged.col(c)).squaredNorm();
    errs.push_back(e);
    if (!test || std::abs(e - m.mean) / sd <= z) continue;
    if (rewards) {
      store.value(0, i) = pred(0, c) / static_cast<float>(cfg_.reward_scale);  // back to raw units
      recompute_returns(head_[static_cast<size_t>(i)]);
    } else {
      store.value.col(i) = pred.col(c);
    }
    done.value(0, i) = 1.0f;
    ++flagged;
  }
  m.update(errs);
  moments_.value(row, 0) = static_cast<float>(m.mean);
  moments_.value(row, 1) = static_cast<float>(m.var);
  moments_.value(row, 2) = static_cast<float>(m.count);
  moments_.value(row, 3) += static_cast<float>(flagged);
}

std::map<std::string, double> DecisionTransformer::update(const Batch& b) {
  fill_windows(b);
  const int K = cfg_.net.context;
  // dropout draws from a stream of this step's own, so a resumed run draws what it would have
  Rng drop(derive_seed(seed_, SeedPurpose::kSequenceDropout) + static_cast<uint64_t>(steps_) * 0x9e3779b97f4a7c15ULL);
  TapeF& t = tape_;
  t.reset();
  auto out = net_.forward(t, t.constant(g_), t.constant(s_), t.constant(a_), t_, K, &drop);
  // per token: err^2 summed over dims; weight = mask * exp(-c mean_dim(err^2)) (detached);
  // loss = mean over every entry (padding included, as zeros), as RDT and CORL
  auto weights = [&](const MatF& pred, const MatF& target, double c, MatF& w) {
    w = mask_;
    if (c > 0)
      for (Eigen::Index j = 0; j < w.cols(); ++j)
        w(0, j) *= std::exp(static_cast<float>(-c) * (pred.col(j) - target.col(j)).squaredNorm() /
                            static_cast<float>(pred.rows()));
  };
  weights(t.value(out.action), a_, cfg_.action_weight_coef, wa_);
  Var act_loss = t.mean(t.mul(t.square(t.sub(out.action, t.constant(a_))), t.constant(wa_)));
  Var loss = act_loss;
  Var rew_loss{-1};
  if (cfg_.net.reward_head && cfg_.reward_loss > 0) {
    weights(t.value(out.reward), r_, cfg_.reward_weight_coef, wr_);
    rew_loss = t.mean(t.mul(t.square(t.sub(out.reward, t.constant(r_))), t.constant(wr_)));
    loss = t.add(loss, t.scale(rew_loss, static_cast<Real>(cfg_.reward_loss)));
  }
  t.backward(loss);
  const double gnorm = clip_grad_norm(params_, cfg_.clip_grad);
  const double lr = cfg_.lr * std::min(1.0, static_cast<double>(steps_ + 1) / std::max<int64_t>(cfg_.warmup_steps, 1));
  opt_.step(lr);
  ++steps_;
  std::map<std::string, double> res{{"action", t.scalar(act_loss)}, {"grad_norm", gnorm}};
  if (rew_loss.id >= 0) res["reward"] = t.scalar(rew_loss);
  // the correction, on the predictions this step made (before the update)
  const bool test = steps_ > cfg_.correct_start && steps_ % cfg_.correct_every == 0;
  // the counts in log.csv, and with the log's CorruptionRecords the precision and recall so far
  // over distinct transitions (RDT logs them per batch)
  auto log_field = [&](const char* name, Field f) {
    res[std::string(name) + "_corrected"] = moments_.value(f, 3);
    if ((f == kActions ? act_truth_ : rew_truth_).empty()) return;
    const CorrectionStats st = stats(f);
    res[std::string(name) + "_correction_precision"] = st.precision();
    res[std::string(name) + "_correction_recall"] = st.recall();
  };
  if (cfg_.correct_actions_z > 0) {
    correct(kActions, t.value(out.action), cfg_.correct_actions_z, test);
    log_field("actions", kActions);
  }
  if (cfg_.correct_rewards_z > 0) {
    correct(kRewards, t.value(out.reward), cfg_.correct_rewards_z, test);
    log_field("rewards", kRewards);
  }
  return res;
}

void DecisionTransformer::act(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action) const {
  TapeF& t = tape_;
  t.reset();
  MatF g(1, 1), a = MatF::Zero(log_.act_dim(), 1);
  g(0, 0) = static_cast<float>(cfg_.target_return * cfg_.reward_scale);
  auto out = net_.forward(t, t.input(g), t.input(obs), t.input(a), {0}, 1);
  action = t.value(out.action).col(0);
}

std::string DecisionTransformer::report_json() const {
  if (cfg_.correct_actions_z <= 0 && cfg_.correct_rewards_z <= 0) return "";
  nlohmann::json j;
  auto field = [&](const CorrectionStats& s, double z) {
    nlohmann::json f{{"z_threshold", z},
                     {"token_corrections", s.flagged},
                     {"transitions_corrected", s.transitions},
                     {"start_step", cfg_.correct_start},
                     {"every", cfg_.correct_every}};
    if (s.corrupted >= 0) {
      f["corrupted"] = s.corrupted;
      f["true_positives"] = s.true_positives;
      f["precision"] = s.precision();
      f["recall"] = s.recall();
      const double p = s.precision(), r = s.recall();
      f["f1"] = p + r > 0 ? 2 * p * r / (p + r) : 0.0;
    }
    return f;
  };
  if (cfg_.correct_actions_z > 0) j["correction"]["action"] = field(action_correction(), cfg_.correct_actions_z);
  if (cfg_.correct_rewards_z > 0) j["correction"]["reward"] = field(reward_correction(), cfg_.correct_rewards_z);
  return j.dump();
}

Bundle make_dt_bundle(const PolicyMeta& meta, const DtConfig& cfg, const ParamList& net_params,
                      const std::map<std::string, std::string>& extra) {
  const DecisionTransformerConfig& c = cfg.net;
  std::map<std::string, std::string> x = extra;
  x["rcfd.dt.embed"] = std::to_string(c.embed);
  x["rcfd.dt.layers"] = std::to_string(c.layers);
  x["rcfd.dt.heads"] = std::to_string(c.heads);
  x["rcfd.dt.context"] = std::to_string(c.context);
  x["rcfd.dt.max_steps"] = std::to_string(c.max_steps);
  x["rcfd.dt.reward_head"] = c.reward_head ? "true" : "false";
  x["rcfd.dt.reward_scale"] = num(cfg.reward_scale);
  x["rcfd.dt.target_return"] = num(cfg.target_return);
  PolicyMeta m = meta;
  m.kind = "decision_transformer";
  return make_policy_bundle(m, net_params, x);
}

Bundle DecisionTransformer::make_bundle(const PolicyMeta& meta, const std::map<std::string, std::string>& extra) {
  return make_dt_bundle(meta, cfg_, params_, extra);
}

}  // namespace rcfd
