// RCFD: the SCM layer and DAG penalty, the GCAN on a linear system with a known answer (detection
// and repair of random corruption, with and without the duplicate-state check), bundle round trip
// of the diagnoser, RCFD learning a bandit, and the runtime (NaN channels, first states, stuck
// channels, raised thresholds after a repair, wrong robot); the inverse-dynamics action check.
#include "bandit.h"
#include "linear_system.h"

#include <rcfd_core/data/corrupt.h>
#include <rcfd_core/rcfd/gcan.h>
#include <rcfd_core/rcfd/rcfd.h>
#include <rcfd_core/rcfd/runtime.h>
#include <rcfd_core/analysis/analysis.h>
#include <rcfd_core/data/bundle.h>

#include <gtest/gtest.h>

#include <filesystem>

using namespace rcfd;
namespace fs = std::filesystem;

namespace {
fs::path tmp(const std::string& name) {
  fs::path p = fs::temp_directory_path() / ("rcfd_rcfd_test_" + std::to_string(::getpid())) / name;
  fs::create_directories(p.parent_path());
  return p;
}

GcanConfig small_gcan() {
  GcanConfig g;
  g.embed = 32;
  g.hidden = 64;
  g.steps = 12000;
  g.batch = 64;
  g.lr = 2e-3;
  return g;
}

struct Corrupted {
  Dataset clean, data;
  std::vector<CorruptionEntry> truth;
};

const Corrupted& corrupted_obs() {
  static const Corrupted c = [] {
    Corrupted r;
    r.clean = rcfd_test::linear_system_log(60, 100, 1);
    CorruptionOptions o;
    o.elements = {CorruptElement::kObs};
    o.rate = 0.3;
    o.scale = 1.0;
    o.seed = 3;
    auto res = corrupt_dataset(r.clean, o);
    r.data = std::move(res.data);
    r.truth = std::move(res.records);
    return r;
  }();
  return c;
}

const Gcan& trained_gcan() {
  static const Gcan g = [] {
    return train_gcan(corrupted_obs().data, small_gcan(), 5);
  }();
  return g;
}

/// the linear system's log (60 episodes of 100 steps) with one element randomly corrupted at the
/// paper's rate 0.3 and scale 1
CorruptionResult corrupted_linear_log(uint64_t log_seed, CorruptElement e, uint64_t seed) {
  CorruptionOptions o;
  o.elements = {e};
  o.rate = 0.3;
  o.scale = 1.0;
  o.seed = seed;
  return corrupt_dataset(rcfd_test::linear_system_log(60, 100, log_seed), o);
}

/// g through a bundle file (tmp(file)) and back; the saved bundle into *saved when asked
Gcan round_trip(const Gcan& g, const std::string& file, Bundle* saved = nullptr) {
  Bundle b;
  g.save(b);
  const auto path = tmp(file);
  b.metadata["rcfd.algo"] = "gcan";
  b.save(path.string());
  if (saved) *saved = b;
  return Gcan::load(Bundle::load(path.string()));
}

const DetectionCounts& element(const RepairReport& r, const std::string& name) {
  for (const auto& e : r.elements)
    if (e.element == name) return e;
  throw std::runtime_error("no element " + name);
}
}  // namespace

TEST(CausalVae, ScmLayerSolvesTheLinearSem) {
  CausalVae vae(3, 4, {8}, {8});
  Rng rng(1);
  vae.init(rng);
  rng.fill_uniform(vae.adjacency().value, -0.4, 0.4);
  MatF eps(4, 5);
  rng.fill_normal(eps);
  TapeF t;
  Var c = vae.scm(t, t.constant(eps));
  const MatF A = vae.adjacency().value;
  const MatF expect = (MatF::Identity(4, 4) - A.transpose()).inverse() * eps;
  EXPECT_LT((t.value(c) - expect).cwiseAbs().maxCoeff(), 1e-5);
  // c = A^T c + eps holds
  EXPECT_LT((t.value(c) - (A.transpose() * t.value(c) + eps)).cwiseAbs().maxCoeff(), 1e-5);
}

TEST(CausalVae, DagPenaltyIsZeroExactlyForAcyclicGraphs) {
  CausalVae vae(3, 3, {8}, {8});
  Rng rng(2);
  vae.init(rng);
  TapeF t;
  vae.adjacency().value << 0, 0.7f, -0.3f, 0, 0, 0.9f, 0, 0, 0;  // upper triangular: a DAG
  EXPECT_NEAR(t.scalar(vae.dag_penalty(t)), 0.0, 1e-5);
  t.reset();
  vae.adjacency().value(2, 0) = 0.5f;  // closes the cycle 0 -> 2 -> 0
  EXPECT_GT(t.scalar(vae.dag_penalty(t)), 0.01);
}

TEST(Gcan, LearnsTheLinearSystemAndFindsCorruptedObservations) {
  const auto& c = corrupted_obs();
  const Gcan& g = trained_gcan();
  RepairReport model_only;
  repair_dataset(g, c.data, &model_only, &c.truth, /*duplicates=*/false);
  const auto& o = element(model_only, "observation");
  std::printf("model only: %s\n", model_only.json().c_str());
  EXPECT_GT(o.truth, 1000u);
  // the GCAN alone judges each observation in a context of logged (possibly corrupted) values,
  // and a flagged one again against the repaired past: it finds nearly every corrupted one and
  // flags few clean ones that follow a corrupted one (precision 0.83 here; 0.57 without the
  // second opinion)
  EXPECT_GT(o.recall, 0.95);
  EXPECT_GT(o.precision, 0.75);
  EXPECT_LT(o.rmse_after, 0.9 * o.rmse_before) << "repair must move corrupted values towards the clean ones";
  EXPECT_LT(element(model_only, "action").flagged, c.data.size() * 3 / 10);
  // with the duplicate-state check almost every corrupted observation is found and restored
  // exactly from its clean copy
  RepairReport dup;
  const Dataset fixed = repair_dataset(g, c.data, &dup, &c.truth, /*duplicates=*/true);
  std::printf("duplicates: %s\n", dup.json().c_str());
  const auto& od = element(dup, "observation");
  EXPECT_GT(od.f1, 0.97) << "precision " << od.precision << " recall " << od.recall;
  size_t exact = 0, total = 0;
  for (const auto& r : c.truth) {
    if (r.field != "observation") continue;
    ++total;
    exact += (fixed.obs.col(r.index) - c.clean.obs.col(r.index)).cwiseAbs().maxCoeff() == 0.0f;
  }
  EXPECT_GT(exact, total * 9 / 10);
  EXPECT_LT(od.rmse_after, 0.9 * od.rmse_before);
  EXPECT_LT(element(dup, "action").flagged, c.data.size() / 20);
}

TEST(Gcan, CleanDataIsFlaggedAtAboutTheCalibratedRate) {
  const Dataset clean = rcfd_test::linear_system_log(40, 100, 9);
  GcanConfig cfg = small_gcan();
  cfg.false_alarm = 0.02;
  const Gcan g = train_gcan(clean, cfg, 4);
  RepairReport r;
  repair_dataset(g, clean, &r, nullptr, /*duplicates=*/false);
  const double rate = double(element(r, "observation").flagged) / double(clean.size());
  std::printf("clean: %s\n", r.json().c_str());
  EXPECT_LT(rate, 0.08) << "false-alarm rate on clean data";
}

TEST(Gcan, BundleRoundTripPredictsIdentically) {
  const Gcan& g = trained_gcan();
  const Gcan h = round_trip(g, "gcan.rcfd");
  MatF feats = MatF::Random(g.config().window + 1, g.nodes()), mask = MatF::Ones(g.nodes(), g.nodes());
  GcanWorkspace w1, w2;
  g.predict(feats, mask, w1);
  h.predict(feats, mask, w2);
  EXPECT_EQ((w1.pred - w2.pred).cwiseAbs().maxCoeff(), 0.0f);
  for (int j = 0; j < g.nodes(); ++j) {
    EXPECT_EQ(g.stats[j].threshold, h.stats[j].threshold);
    EXPECT_EQ(g.stats[j].alpha, h.stats[j].alpha);
  }
  EXPECT_EQ(g.group_threshold[0], h.group_threshold[0]);
}

TEST(Rcfd, LearnsTheBanditThroughCausalFeatures) {
  RcfdConfig cfg;
  cfg.iql.obs_dim = 1;
  cfg.iql.act_dim = 1;
  cfg.iql.hidden = {64, 64};
  cfg.iql.actor_lr_steps = 3000;
  cfg.latent = 2;
  cfg.encoder_hidden = {32};
  cfg.decoder_hidden = {32};
  cfg.actor_hidden = {64, 64};
  RcfdAlgorithm algo(cfg, 3);
  Rng rng(11);
  std::map<std::string, double> l;
  for (int i = 0; i < 3000; ++i) l = algo.update(rcfd_test::bandit_batch(rng, 256));
  const double err = rcfd_test::bandit_error([&](const VecF& s, VecF& a) { algo.act(s, a); }, -0.9f, 0.9f, 21);
  EXPECT_LT(err, 0.1) << "mean |pi(s) - 0.5 s| over a grid";
  for (const char* k : {"recon", "kl", "cause", "contrastive", "dag", "actor"}) {
    ASSERT_TRUE(l.count(k)) << k;
    EXPECT_TRUE(std::isfinite(l[k])) << k;
  }
  EXPECT_LT(l["cause"], 0.2) << "counterfactual states keep their causal features";
}

TEST(Rcfd, AblationsTrainWithoutTheirParts) {
  RcfdConfig cfg;
  cfg.iql.obs_dim = 1;
  cfg.iql.act_dim = 1;
  cfg.iql.hidden = {16};
  cfg.encoder_hidden = {16};
  cfg.decoder_hidden = {16};
  cfg.actor_hidden = {16};
  Rng rng(1);
  cfg.perturbation = false;
  RcfdAlgorithm a(cfg, 1);
  auto l = a.update(rcfd_test::bandit_batch(rng, 64));
  EXPECT_FALSE(l.count("cause"));
  EXPECT_TRUE(l.count("recon"));
  cfg.disentangle = false;
  RcfdAlgorithm b(cfg, 1);
  l = b.update(rcfd_test::bandit_batch(rng, 64));
  EXPECT_FALSE(l.count("recon"));
  EXPECT_TRUE(l.count("actor"));
}

TEST(Runtime, RepairsNanChannelsAndRefusesAnotherRobot) {
  const auto& c = corrupted_obs();
  RcfdConfig cfg;
  cfg.iql.obs_dim = 4;
  cfg.iql.act_dim = 2;
  cfg.iql.hidden = {16};
  cfg.encoder_hidden = {16};
  cfg.decoder_hidden = {16};
  cfg.actor_hidden = {16};
  RcfdAlgorithm algo(cfg, 2);
  PolicyMeta meta;
  meta.algo = "rcfd";
  meta.env = "linear";
  meta.obs_names = c.clean.info.observation_names;
  meta.act_names = c.clean.info.action_names;
  meta.obs_mean = VecF::Zero(4);
  meta.obs_std = VecF::Ones(4);
  const auto path = tmp("rt.rcfd");
  save_rcfd_bundle(path.string(), meta, algo, &trained_gcan());
  RcfdRuntime rt(path.string(), meta.obs_names);
  EXPECT_TRUE(rt.has_gcan());
  auto st = rt.make_state();
  auto out = rt.make_output();
  // follow ten clean episodes (the window reset at each start): few flags; the thresholds are
  // calibrated for 2 % on held-out transitions of the (corrupted) log, so allow some slack
  int flagged = 0, steps = 0, first_flagged = 0, episodes = 0;
  for (Eigen::Index t = 0; t < 1000; ++t) {
    const bool first = c.clean.step[static_cast<size_t>(t)] == 0;
    if (first) rt.reset(st);
    rt.step(st, c.clean.obs.col(t), out);
    rt.set_last_action(st, c.clean.act.col(t));
    flagged += out.flagged > 0;
    ++steps;
    episodes += first;
    first_flagged += first && out.flagged > 0;
    ASSERT_TRUE(out.action.allFinite());
  }
  std::printf("runtime flagged %d of %d clean observations (%d of %d first states)\n", flagged, steps, first_flagged, episodes);
  EXPECT_LT(flagged, steps * 15 / 100);
  // an episode's first state has no past to be judged against: it is taken as received...
  EXPECT_EQ(episodes, 10);
  EXPECT_EQ(first_flagged, 0);
  // ...except a missing channel, which is still predicted from the others (and only it)
  rt.reset(st);
  VecF first_obs = c.clean.obs.col(0);
  first_obs(2) = std::numeric_limits<float>::quiet_NaN();
  rt.step(st, first_obs, out);
  EXPECT_EQ(out.flagged, 1);
  EXPECT_TRUE(out.flags[2]);
  EXPECT_TRUE(out.repaired.allFinite());
  for (int j : {0, 1, 3}) EXPECT_EQ(out.repaired(j), c.clean.obs(j, 0)) << j;
  rt.set_last_action(st, c.clean.act.col(0));
  VecF obs = c.clean.obs.col(50);
  obs(1) = std::numeric_limits<float>::quiet_NaN();
  rt.step(st, obs, out);
  EXPECT_TRUE(out.flags[1]);
  EXPECT_TRUE(out.repaired.allFinite());
  EXPECT_TRUE(out.action.allFinite());
  EXPECT_LT(std::abs(out.repaired(1) - c.clean.obs(1, 50)), 0.3f) << "the NaN channel is predicted from the others";
  // a stuck channel (the same value, bit for bit, while the others move) is missing from the
  // third identical message on (stuck_after 3), and predicted from the others
  rt.reset(st);
  int stuck_flags = 0, stuck_steps = 0;
  float worst = 0, err_repaired = 0, err_stuck = 0;
  for (Eigen::Index t = 100; t < 130; ++t) {
    if (c.clean.step[static_cast<size_t>(t)] == 0) rt.reset(st);
    VecF o = c.clean.obs.col(t);
    o(1) = c.clean.obs(1, 100);
    rt.step(st, o, out);
    rt.set_last_action(st, c.clean.act.col(t));
    if (t >= 102 && c.clean.step[static_cast<size_t>(t)] >= 2) {
      ++stuck_steps;
      stuck_flags += out.flags[1];
      worst = std::max(worst, std::abs(out.repaired(1) - c.clean.obs(1, t)));
      err_repaired += std::abs(out.repaired(1) - c.clean.obs(1, t));
      err_stuck += std::abs(o(1) - c.clean.obs(1, t));
      EXPECT_TRUE(std::isinf(out.scores(1)));
    }
  }
  EXPECT_EQ(stuck_flags, stuck_steps);
  EXPECT_GT(stuck_steps, 20);
  std::printf("stuck channel: flagged %d of %d, mean error %.3f repaired vs %.3f stuck (worst %.3f)\n", stuck_flags,
              stuck_steps, err_repaired / stuck_steps, err_stuck / stuck_steps, worst);
  EXPECT_LT(err_repaired, 0.5f * err_stuck) << "the repair must track the moving channel";
  // with the check off, the same values are not declared missing
  rt.set_stuck_after(0);
  rt.reset(st);
  for (Eigen::Index t = 100; t < 110; ++t) {
    VecF o = c.clean.obs.col(t);
    o(1) = c.clean.obs(1, 100);
    rt.step(st, o, out);
    rt.set_last_action(st, c.clean.act.col(t));
    EXPECT_FALSE(std::isinf(out.scores(1)));
  }
  rt.set_stuck_after(3);
  // the corrupted log replayed: a clean state right after a corrupted one is judged against a
  // past that holds a repair, with thresholds x kAfterRepairThresholdFactor; with factor 1 (the
  // thresholds calibrated on clean pasts) more of those clean states are flagged
  auto replay = [&](float factor, int& after_false, int& after_clean, int& caught, int& corrupted) {
    rt.set_after_repair_factor(factor);
    after_false = after_clean = caught = corrupted = 0;
    bool prev_bad = false;
    for (Eigen::Index t = 0; t < 2000; ++t) {
      if (c.data.step[static_cast<size_t>(t)] == 0) {
        rt.reset(st);
        prev_bad = false;
      }
      const bool bad = (c.data.obs.col(t).array() != c.clean.obs.col(t).array()).any();
      rt.step(st, c.data.obs.col(t), out);
      rt.set_last_action(st, c.data.act.col(t));
      if (bad && c.data.step[static_cast<size_t>(t)] > 0) {
        ++corrupted;
        caught += out.flagged > 0;
      }
      if (!bad && prev_bad) {
        ++after_clean;
        after_false += out.flagged > 0;
      }
      prev_bad = bad;
    }
  };
  int fa1, ac1, caught1, cor1, fa2, ac2, caught2, cor2;
  replay(1.0f, fa1, ac1, caught1, cor1);
  replay(kAfterRepairThresholdFactor, fa2, ac2, caught2, cor2);
  rt.set_after_repair_factor(kAfterRepairThresholdFactor);
  std::printf("after a corrupted state: %d of %d clean states flagged with factor 1, %d with factor %.1f; "
              "corrupted caught %d / %d of %d\n", fa1, ac1, fa2, kAfterRepairThresholdFactor, caught1, caught2, cor1);
  ASSERT_GT(ac1, 50);
  ASSERT_GT(fa1, 0);
  EXPECT_LT(fa2, fa1);
  EXPECT_GT(caught2, cor2 * 8 / 10) << "the raised thresholds must still catch most corrupted states";
  // a loaded policy acts through the same runtime
  LoadedPolicy lp(path.string());
  VecF a(2);
  lp.act(c.clean.obs.col(0), a);
  EXPECT_TRUE(a.allFinite());
  ASSERT_NE(lp.rcfd_output(), nullptr);
  std::vector<std::string> other = meta.obs_names;
  other[2] = "knee/position";
  EXPECT_THROW(RcfdRuntime(path.string(), other), std::runtime_error);
}

TEST(Analysis, KdeMutualInformationOfKnownGaussians) {
  // I = -0.5 log(1 - rho^2) for a bivariate Gaussian
  Rng rng(5);
  const int N = 400;
  MatD c(1, N), n(1, N), u(1, N);
  for (int i = 0; i < N; ++i) {
    c(0, i) = rng.normal();
    u(0, i) = rng.normal();
    n(0, i) = 0.8 * c(0, i) + 0.6 * rng.normal();
  }
  const auto dep = kde_mutual_information(c, n, 200, 1);
  EXPECT_NEAR(dep.mi, -0.5 * std::log(1 - 0.64), 0.15);
  EXPECT_LT(dep.ci_low, dep.mi);
  EXPECT_GT(dep.ci_high, dep.mi);
  const auto ind = kde_mutual_information(c, u, 200, 1);
  EXPECT_LT(std::abs(ind.mi), 0.08);
  EXPECT_LT(ind.mi, dep.mi - 0.3);
}

TEST(Gcan, FindsReplacedRewards) {
  // rewards replaced by U[-30, 30] (the paper's random reward corruption) at rate 0.3: rewards
  // cannot be certified from the log, so their threshold comes from the robust fence
  const auto res = corrupted_linear_log(2, CorruptElement::kRew, 5);
  const Gcan g = train_gcan(res.data, small_gcan(), 6);
  RepairReport r;
  repair_dataset(g, res.data, &r, &res.records, /*duplicates=*/true);
  const auto& e = element(r, "reward");
  std::printf("rewards: %s\n", r.json().c_str());
  EXPECT_GT(e.precision, 0.9);
  EXPECT_GT(e.recall, 0.6);
  EXPECT_LT(e.rmse_after, e.rmse_before);
}

TEST(Gcan, InverseDynamicsCheckFindsCorruptedActions) {
  // the linear system's action is fixed by its state change (v' = 0.9 v + 0.5 a + noise 0.005):
  // least squares on (s, s' - s) recovers it almost exactly, so the check must find nearly every
  // corrupted action (a + U[-1, 1] std), restore it closely, be chosen over the GCAN on held-out
  // data, and survive a bundle round trip
  const auto res = corrupted_linear_log(4, CorruptElement::kAct, 7);
  GcanConfig cfg = small_gcan();
  cfg.steps = 3000;
  GcanTrainReport rep;
  const Gcan g = train_gcan(res.data, cfg, 8, &rep);
  const ActionCheck& ac = g.action_check;
  ASSERT_FALSE(ac.empty());
  std::printf("action check: R2 %.4f recall %.3f false alarms %.3f; GCAN %.3f %.3f\n", rep.action_check_r2, ac.check_recall,
              ac.check_false_alarm, ac.gcan_recall, ac.gcan_false_alarm);
  EXPECT_GT(rep.action_check_r2, 0.6) << "held-out R^2 against the logged (30 % corrupted) actions";
  EXPECT_TRUE(ac.used);
  RepairReport with, without;
  const Dataset fixed = repair_dataset(g, res.data, &with, &res.records, /*duplicates=*/true);
  repair_dataset(g, res.data, &without, &res.records, /*duplicates=*/true, /*action_check=*/false);
  const auto& a = element(with, "action");
  const auto& b = element(without, "action");
  std::printf("with the check: %s\nGCAN only: %s\n", with.json().c_str(), without.json().c_str());
  EXPECT_GT(a.recall, 0.85);  // 0.890: the noisier fit to 30 % corrupted targets misses the smallest
  EXPECT_GT(a.precision, 0.9);
  EXPECT_GT(a.f1, b.f1 + 0.1) << "the check must beat the GCAN's action diagnosis here";
  EXPECT_LT(a.rmse_after, 0.3 * a.rmse_before);
  // uncorrupted actions are mostly kept exactly
  size_t kept = 0, clean_n = 0;
  std::vector<uint8_t> hit(static_cast<size_t>(res.data.size()), 0);
  for (const auto& r : res.records)
    if (r.field == "action") hit[r.index] = 1;
  for (Eigen::Index i = 0; i < fixed.size(); ++i) {
    if (hit[static_cast<size_t>(i)]) continue;
    ++clean_n;
    kept += fixed.act.col(i) == res.data.act.col(i);
  }
  EXPECT_GT(kept, clean_n * 95 / 100);
  // round trip: the same check, the same repair
  Bundle bundle;
  const Gcan h = round_trip(g, "gcan_action_check.rcfd", &bundle);
  EXPECT_EQ(h.action_check.used, ac.used);
  EXPECT_EQ((h.action_check.weights - ac.weights).cwiseAbs().maxCoeff(), 0.0f);
  EXPECT_EQ((h.action_check.threshold - ac.threshold).cwiseAbs().maxCoeff(), 0.0f);
  const Dataset again = repair_dataset(h, res.data, nullptr, nullptr, /*duplicates=*/true);
  EXPECT_TRUE(again.act == fixed.act);
  // a bundle written before the check existed loads without one, and the GCAN judges the actions
  bundle.tensors.erase("gcan.action_check.weights");
  const Gcan old = Gcan::load(bundle);
  EXPECT_TRUE(old.action_check.empty());
  RepairReport old_r;
  repair_dataset(old, res.data, &old_r, &res.records, /*duplicates=*/true);
  EXPECT_EQ(element(old_r, "action").flagged, b.flagged);
}
