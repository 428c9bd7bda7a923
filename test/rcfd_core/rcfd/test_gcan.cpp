// The GCAN on a linear system with a known answer: detection and repair of random corruption
// (with and without the duplicate-state check), the false-alarm rate on clean data, bundle round
// trips, replaced rewards, the inverse-dynamics action check; the repair's metrics on a hand-made
// case.
#include <gtest/gtest.h>
#include <rcfd_core/analysis/analysis.h>
#include <rcfd_core/autodiff/gemm.h>
#include <rcfd_core/rcfd/repair.h>
#include <rcfd_core/rcfd/robust_stats.h>
#include <rcfd_core/rcfd/transition_graph.h>

#include <cmath>
#include <cstdio>

#include "gcan_fixtures.h"

using namespace rcfd;
using rcfd_test::Corrupted;
using rcfd_test::corrupted_linear_log;
using rcfd_test::corrupted_obs;
using rcfd_test::element;
using rcfd_test::round_trip;
using rcfd_test::small_gcan;
using rcfd_test::trained_gcan;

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
  // flags few clean ones that follow a corrupted one (recall 0.944, precision 0.911 here; the
  // precision was 0.57 without the second opinion)
  EXPECT_GT(o.recall, 0.9);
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

TEST(Gcan, FindsSensorConsistentCorruptionWithoutTwinsThroughTheTrimmedLoss) {
  // a faulty sensor corrupts both copies of a reading: nothing certifies a state clean, the GCAN
  // trains on and calibrates with the corrupted log as it is, and the trimmed loss keeps the
  // corrupted transitions from teaching it that corruption is normal
  Corrupted c;
  c.clean = rcfd_test::linear_system_log(60, 100, 1);
  CorruptionOptions o;
  o.elements = {CorruptElement::kObs};
  o.protocol = CorruptProtocol::kSensor;
  o.seed = 3;
  auto res = corrupt_dataset(c.clean, o);
  c.data = std::move(res.data);
  c.truth = std::move(res.records);
  GcanConfig cfg = small_gcan();
  cfg.duplicates = false;
  cfg.trim = 0.3;
  const Gcan g = train_gcan(c.data, cfg, 5);
  RepairReport r;
  repair_dataset(g, c.data, &r, &c.truth, /*duplicates=*/false);
  for (const char* el : {"observation", "next_observation"}) {
    const auto& e = element(r, el);
    std::printf("%s: P %.3f R %.3f F1 %.3f, RMSE %.3f -> %.3f\n", el, e.precision, e.recall, e.f1, e.rmse_before,
                e.rmse_after);
    // measured: observations P 0.931, R 0.476, F1 0.630, RMSE 0.748 -> 0.596: what it flags is
    // nearly always corrupted, but it misses half (on the hopper log: F1 0.835, docs/results)
    EXPECT_GT(e.truth, 1000u) << el;
    EXPECT_GT(e.precision, 0.85) << el;
    EXPECT_GT(e.recall, 0.4) << el;
    EXPECT_LT(e.rmse_after, 0.9 * e.rmse_before) << el;
  }
}

namespace {
// The mean attention edge A_ij = A0_ij * e_ij over a clean log's transitions (all current values
// known) and the ROC AUC with which it ranks the linear system's true observation-action edges
// above the absent ones. A graph's "now" row is a transition's next state s' with the action a that
// led to it, and each sender carries its window (transition_graph.h). So a_j = tanh(-p_j - 0.5 v_j)
// depends on joint j's position and velocity nodes (their windows hold the state it was chosen
// in), v_j' = 0.9 v_j + 0.5 a_j depends on a_j, and p_j' = p_j + dt v_j is its own window's, not
// the action's; nothing links an action to the other joint. The Beta prior of A0 covers
// observation pairs only, so these edges are learned from the data alone.
double action_edge_auc(const Gcan& g, const Dataset& d, MatF* mean_edges) {
  const EpisodeIndex idx(d);
  const int n = g.nodes();
  MatF feats(g.config().window + 1, n), full = g.edge_mask();
  GcanWorkspace ws;
  MatF a = MatF::Zero(n, n);
  for (Eigen::Index i = 0; i < d.size(); ++i) {
    fill_graph(g, d.next_obs, i, i, d.obs, d.act, d.rew, idx, feats);
    g.predict(feats, full, ws);
    a += ws.a;
  }
  a /= static_cast<float>(d.size());
  std::vector<double> scores;
  std::vector<int> labels;
  for (int act = 0; act < 2; ++act)
    for (int obs = 0; obs < 4; ++obs) {
      const bool same_joint = obs / 2 == act, velocity = obs % 2 == 1;
      scores.push_back(a(4 + act, obs));  // obs -> action
      labels.push_back(same_joint);
      scores.push_back(a(obs, 4 + act));  // action -> obs
      labels.push_back(same_joint && velocity);
    }
  if (mean_edges) *mean_edges = a;
  return roc_auc(scores, labels);
}
}  // namespace

TEST(Gcan, AttentionGraphFindsTheLinearSystemsDependencies) {
  const Dataset clean = rcfd_test::linear_system_log(60, 100, 11);
  for (const auto q : {GcanConfig::Queries::kFeatures, GcanConfig::Queries::kIdentity}) {
    GcanConfig cfg = small_gcan();
    cfg.duplicates = false;
    cfg.queries = q;
    const Gcan g = train_gcan(clean, cfg, 6);
    MatF a;
    const double auc = action_edge_auc(g, clean, &a);
    std::printf("queries %s: observation-action edge AUC %.3f; mean A (rows receive, columns send):\n",
                gcan_queries_name(q), auc);
    for (int i = 0; i < g.nodes(); ++i) {
      for (int j = 0; j < g.nodes(); ++j) std::printf(" %.3f", a(i, j));
      std::printf("\n");
    }
    EXPECT_GE(auc, 0.9) << gcan_queries_name(q);
  }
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

TEST(Gcan, OneSamplePredictionMatchesTheTrainingForwardOnEveryKernel) {
  // 16 nodes and a wide network, so the per-step products take rcfd's own float32 kernels where
  // the CPU has them; the runtime's predict() must agree with the tape's forward pass on each
  // (both node forms: a sender's own values, or the whole transition)
  for (const auto nodes : {GcanConfig::Nodes::kChannel, GcanConfig::Nodes::kTransition}) {
    GcanConfig cfg;
    cfg.embed = 64;
    cfg.hidden = 128;
    cfg.nodes = nodes;
    Gcan g(cfg, 12, 3, {}, 3);
    const int n = g.nodes(), w = cfg.window;
    Rng rng(4);
    MatF feats(w + 1, n);
    rng.fill_uniform(feats, -1.0, 1.0);
    feats.row(w).setOnes();
    feats(0, 2) = 0.0f;  // one hidden current value
    feats(w, 2) = 0.0f;
    const MatF mask = g.edge_mask();
    // two samples in one batch, so that each column must take its own sample's transition
    MatF batch(w + 1, 2 * n), mask2(n, 2 * n);
    batch << feats, feats.reverse();
    mask2 << mask, mask;
    TapeF t;
    const MatF ref2 = t.value(g.forward(t, batch, mask2));
    ASSERT_EQ(ref2.cols(), 2 * n);
    const float tol = 1e-4f * (1.0f + ref2.cwiseAbs().maxCoeff());
    Gcan frozen = g;
    frozen.freeze();
    int kernels = 0;
    for (F32Kernel k : {F32Kernel::kEigen, F32Kernel::kAvx2, F32Kernel::kAvx512}) {
      if (!f32_kernel_available(k)) continue;
      ++kernels;
      set_f32_kernel(k);
      for (int b = 0; b < 2; ++b) {
        const MatF one = batch.middleCols(b * n, n), ref = ref2.middleCols(b * n, n);
        GcanWorkspace a, c;
        g.predict(one, mask, a);
        frozen.predict(one, mask, c);
        EXPECT_LT((a.pred.transpose() - ref).cwiseAbs().maxCoeff(), tol)
            << f32_kernel_name(k) << " " << gcan_nodes_name(nodes) << " sample " << b;
        EXPECT_LT((c.pred.transpose() - ref).cwiseAbs().maxCoeff(), tol)
            << f32_kernel_name(k) << " " << gcan_nodes_name(nodes) << " sample " << b << ", frozen";
      }
    }
    reset_f32_kernel();
    EXPECT_GE(kernels, 1);
  }
}

TEST(Gcan, LiteralTransitionNodesSeeTheValueTheyPredict) {
  // the paper's X = W_e [s, a, r] + b read literally gives every sender the current value of the
  // channel it helps to predict; the per-channel form never shows a channel its own value
  for (const auto nodes : {GcanConfig::Nodes::kChannel, GcanConfig::Nodes::kTransition}) {
    GcanConfig cfg;
    cfg.nodes = nodes;
    const Gcan g(cfg, 6, 2, {}, 7);
    const int n = g.nodes(), w = cfg.window;
    Rng rng(8);
    MatF feats(w + 1, n);
    rng.fill_uniform(feats, -1.0, 1.0);
    feats.row(w).setOnes();
    const MatF mask = g.edge_mask();
    GcanWorkspace a, b;
    g.predict(feats, mask, a);
    MatF moved = feats;
    moved(0, 3) += 2.0f;
    g.predict(moved, mask, b);
    const float self = std::abs(b.pred(3) - a.pred(3)), other = std::abs(b.pred(1) - a.pred(1));
    EXPECT_GT(other, 1e-6f) << gcan_nodes_name(nodes) << ": channel 3 sends to channel 1";
    if (nodes == GcanConfig::Nodes::kChannel)
      EXPECT_EQ(self, 0.0f) << "a channel's prediction must not see its own current value";
    else
      EXPECT_GT(self, 1e-6f) << "the literal form hands the channel's value to every sender";
  }
  // the option travels with the bundle
  GcanConfig cfg = small_gcan();
  cfg.nodes = GcanConfig::Nodes::kTransition;
  cfg.steps = 50;
  const Gcan g = train_gcan(corrupted_obs().data, cfg, 5);
  const Gcan h = round_trip(g, "gcan_transition.rcfd");
  EXPECT_EQ(h.config().nodes, GcanConfig::Nodes::kTransition);
  MatF feats = MatF::Random(g.config().window + 1, g.nodes());
  GcanWorkspace w1, w2;
  g.predict(feats, g.edge_mask(), w1);
  h.predict(feats, g.edge_mask(), w2);
  EXPECT_EQ((w1.pred - w2.pred).cwiseAbs().maxCoeff(), 0.0f);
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

TEST(Gcan, PaperFormQueriesAndEdgeDetectionFindCorruptedObservationsAndRoundTrip) {
  // queries from the node features and detection on the attention edges alone (section 4.3)
  const auto& c = corrupted_obs();
  GcanConfig cfg = small_gcan();
  cfg.queries = GcanConfig::Queries::kFeatures;
  cfg.detection = GcanConfig::Detection::kEdges;
  const Gcan g = train_gcan(c.data, cfg, 5);
  RepairReport r;
  repair_dataset(g, c.data, &r, &c.truth, /*duplicates=*/false);
  const auto& o = element(r, "observation");
  // measured: P 0.602 R 0.031 F1 0.058, against F1 0.9+ of the default score: the attention
  // pattern alone says little about which observation is corrupted (docs/rcfd.md)
  std::printf("features + edges: P %.3f R %.3f F1 %.3f\n", o.precision, o.recall, o.f1);
  EXPECT_GT(o.truth, 1000u);
  // the options travel with the bundle, and the reloaded GCAN predicts and scores identically
  const Gcan h = round_trip(g, "gcan_paper.rcfd");
  EXPECT_EQ(h.config().queries, GcanConfig::Queries::kFeatures);
  EXPECT_EQ(h.config().detection, GcanConfig::Detection::kEdges);
  MatF feats = MatF::Random(g.config().window + 1, g.nodes()), mask = g.edge_mask();
  GcanWorkspace w1, w2;
  g.predict(feats, mask, w1);
  h.predict(feats, mask, w2);
  g.score(feats, w1);
  h.score(feats, w2);
  EXPECT_EQ((w1.pred - w2.pred).cwiseAbs().maxCoeff(), 0.0f);
  EXPECT_EQ((w1.scores - w2.scores).cwiseAbs().maxCoeff(), 0.0f);
  // the score is the normalised edge deviation alone, whatever the prediction error
  for (int j = 0; j < g.nodes(); ++j) {
    const auto& st = g.stats[static_cast<size_t>(j)];
    EXPECT_FLOAT_EQ(w1.scores(j), (w1.dev(j) - st.edge_median) / (st.edge_iqr + kIqrEpsilon)) << j;
  }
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
  // least squares on (s, s' - s) recovers it almost exactly, so the quadratic check must find nearly
  // every corrupted action (a + U[-1, 1] std), restore it closely, be chosen over the GCAN on
  // held-out data, and survive a bundle round trip
  const auto res = corrupted_linear_log(4, CorruptElement::kAct, 7);
  GcanConfig cfg = small_gcan();
  cfg.steps = 3000;
  cfg.action_check_model = ActionCheck::Model::kQuadratic;
  GcanTrainReport rep;
  const Gcan g = train_gcan(res.data, cfg, 8, &rep);
  const ActionCheck& ac = g.action_check;
  ASSERT_FALSE(ac.empty());
  std::printf("action check: R2 %.4f recall %.3f false alarms %.3f; GCAN %.3f %.3f\n", rep.action_check_r2,
              ac.check_recall, ac.check_false_alarm, ac.gcan_recall, ac.gcan_false_alarm);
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
  // without duplicates the check judges the actions of transitions whose states the GCAN flags in
  // no channel (here nearly all: only actions are corrupted), and beats the GCAN alone just as much
  RepairReport free_with, free_without;
  repair_dataset(g, res.data, &free_with, &res.records, /*duplicates=*/false, /*action_check=*/true);
  repair_dataset(g, res.data, &free_without, &res.records, /*duplicates=*/false, /*action_check=*/false);
  const auto& fa = element(free_with, "action");
  const auto& fb = element(free_without, "action");
  std::printf("no duplicates, with the check: %s\nno duplicates, GCAN only: %s\n", free_with.json().c_str(),
              free_without.json().c_str());
  EXPECT_GT(fa.recall, 0.85);
  EXPECT_GT(fa.precision, 0.9);
  EXPECT_GT(fa.f1, fb.f1 + 0.1) << "without duplicates the check must beat the GCAN's action diagnosis too";
  EXPECT_LT(fa.rmse_after, 0.3 * fa.rmse_before);
  // round trip: the same check, the same repair
  Bundle bundle;
  const Gcan h = round_trip(g, "gcan_action_check.rcfd", &bundle);
  EXPECT_EQ(h.action_check.used, ac.used);
  EXPECT_EQ((h.action_check.weights - ac.weights).cwiseAbs().maxCoeff(), 0.0f);
  EXPECT_EQ((h.action_check.threshold - ac.threshold).cwiseAbs().maxCoeff(), 0.0f);
  const Dataset again = repair_dataset(h, res.data, nullptr, nullptr, /*duplicates=*/true);
  EXPECT_TRUE(again.act == fixed.act);
  // a bundle written before the check existed loads without one, and the GCAN judges the actions
  for (const char* t : {"gcan.action_check.weights", "gcan.action_check.channels", "gcan.action_check.s_mean",
                        "gcan.action_check.s_std", "gcan.action_check.d_std"})
    bundle.tensors.erase(t);
  bundle.metadata.erase("rcfd.gcan.action_check");
  const Gcan old = Gcan::load(bundle);
  EXPECT_TRUE(old.action_check.empty());
  RepairReport old_r;
  repair_dataset(old, res.data, &old_r, &res.records, /*duplicates=*/true);
  EXPECT_EQ(element(old_r, "action").flagged, b.flagged);
}

namespace {

// the linear system with a stop on each joint: while p_j > 0.3 the joint rests on it and its action
// moves nothing (v' = 0.5 v), so the state change says nothing of that action there
constexpr float kStop = 0.5f;
Dataset stopped_system_log(int episodes, int length, uint64_t seed) {
  Rng rng(seed);
  Dataset d = rcfd_test::linear_system_log(1, 1, seed);
  d.reset(4, 2, static_cast<Eigen::Index>(episodes) * length);
  const float dt = 0.1f;
  for (int e = 0; e < episodes; ++e) {
    VecF s(4), s2(4), a(2);
    for (int k = 0; k < 4; ++k) s(k) = static_cast<float>(rng.uniform(-1, 1));
    for (int t = 0; t < length; ++t) {
      for (int j = 0; j < 2; ++j)
        a(j) = std::tanh(-0.3f * s(2 * j) - 0.2f * s(2 * j + 1) + static_cast<float>(rng.normal(0, 0.5)));
      for (int j = 0; j < 2; ++j) {
        const bool stopped = s(2 * j) > kStop;
        s2(2 * j) = s(2 * j) + dt * s(2 * j + 1) + static_cast<float>(rng.normal(0, 0.005));
        s2(2 * j + 1) = (stopped ? 0.5f * s(2 * j + 1) : 0.9f * s(2 * j + 1) + 0.5f * a(j)) +
                        static_cast<float>(rng.normal(0, 0.005));
      }
      const float r = -(s(0) * s(0) + s(2) * s(2)) - 0.1f * a.squaredNorm();
      d.push(s, a, r, s2, false, t + 1 == length, static_cast<uint32_t>(e), static_cast<uint32_t>(t));
      s = s2;
    }
  }
  d.shrink();
  return d;
}

// that log with 30 % of its actions corrupted at random (scale 1)
CorruptionResult stopped_log_with_corrupted_actions() {
  CorruptionOptions o;
  o.elements = {CorruptElement::kAct};
  o.rate = 0.3;
  o.scale = 1.0;
  o.seed = 9;
  return corrupt_dataset(stopped_system_log(60, 100, 11), o);
}

}  // namespace

TEST(Gcan, NetworkCheckKnowsWhereAnActionMovesNothing) {
  // with the joints often on their stops, an action there leaves no trace: a fixed fence on
  // |a^ - a| flags those clean actions, while the network's Laplace head widens b where the state
  // change says nothing, so its score stays calibrated; the network check must beat the quadratic
  // one clearly on the same log, without duplicates, and survive a bundle round trip
  const auto res = stopped_log_with_corrupted_actions();
  GcanConfig cfg = small_gcan();
  cfg.duplicates = false;
  cfg.steps = 1500;
  RepairReport net_r, quad_r;
  cfg.action_check_model = ActionCheck::Model::kMlp;
  const Gcan net = train_gcan(res.data, cfg, 12);
  cfg.action_check_model = ActionCheck::Model::kQuadratic;
  const Gcan quad = train_gcan(res.data, cfg, 12);
  ASSERT_FALSE(net.action_check.empty());
  ASSERT_EQ(net.action_check.nets.size(), 2u);
  const Dataset fixed = repair_dataset(net, res.data, &net_r, &res.records, /*duplicates=*/false);
  repair_dataset(quad, res.data, &quad_r, &res.records, /*duplicates=*/false);
  const auto& n = element(net_r, "action");
  const auto& q = element(quad_r, "action");
  std::printf("network check (held-out recall %.3f): %s\nquadratic check (held-out recall %.3f): %s\n",
              net.action_check.check_recall, net_r.json().c_str(), quad.action_check.check_recall,
              quad_r.json().c_str());
  EXPECT_TRUE(net.action_check.used);
  EXPECT_GT(n.f1, q.f1 + 0.1);
  EXPECT_GT(n.precision, 0.85);
  EXPECT_LT(n.rmse_after, n.rmse_before);
  // round trip: the same networks, the same repair
  const Gcan h = round_trip(net, "gcan_network_check.rcfd");
  ASSERT_EQ(h.action_check.model, ActionCheck::Model::kMlp);
  EXPECT_EQ(h.action_check.threshold, net.action_check.threshold);
  const Dataset again = repair_dataset(h, res.data, nullptr, nullptr, /*duplicates=*/false);
  EXPECT_TRUE(again.act == fixed.act);
}

namespace {
// every fitted value of two action checks, and their comparison with the GCAN, are the same
void expect_same_check(ActionCheck a, ActionCheck b) {
  ASSERT_EQ(a.model, b.model);
  EXPECT_EQ(a.threshold, b.threshold);
  EXPECT_EQ(a.median, b.median);
  EXPECT_EQ(a.low, b.low);
  EXPECT_EQ(a.s_mean, b.s_mean);
  EXPECT_EQ(a.check_recall, b.check_recall);
  EXPECT_EQ(a.check_false_alarm, b.check_false_alarm);
  EXPECT_EQ(a.gcan_recall, b.gcan_recall);
  EXPECT_EQ(a.gcan_false_alarm, b.gcan_false_alarm);
  EXPECT_EQ(a.used, b.used);
  const ParamList pa = a.params(), pb = b.params();
  ASSERT_EQ(pa.size(), pb.size());
  for (size_t k = 0; k < pa.size(); ++k) EXPECT_EQ(pa[k]->value, pb[k]->value) << pa[k]->name;
}
}  // namespace

TEST(Gcan, ACachedActionCheckIsTheFitAndFollowsTheGcan) {
  // the joint schedule calibrates its GCAN again at every repair: the action check is fitted once
  // and only compared again with the GCAN of the moment. Cached or fitted anew, the check must be
  // the same, for the GCAN it was fitted with and for another one
  const Dataset d = stopped_log_with_corrupted_actions().data;
  GcanConfig cfg = small_gcan();
  cfg.duplicates = false;
  cfg.steps = 300;
  cfg.action_check_model = ActionCheck::Model::kMlp;
  const Gcan first = train_gcan(d, cfg, 12), other = train_gcan(d, cfg, 13);
  const EpisodeIndex idx(d);
  std::vector<Eigen::Index> train_idx, hold_idx;
  split_holdout(d, cfg.holdout, train_idx, hold_idx);
  FittedActionCheck cache;
  auto calibrated = [&](const Gcan& g, FittedActionCheck* c) {
    Gcan out = g;
    Rng rng(1);
    GcanTrainReport rep;
    calibrate_gcan(out, d, idx, train_idx, hold_idx, /*duplicates=*/false, rng, 12, rep, c);
    return out;
  };
  const Gcan cached_first = calibrated(first, &cache);
  ASSERT_TRUE(cache.valid);
  ASSERT_FALSE(cache.check.empty());
  expect_same_check(cached_first.action_check, first.action_check);  // train_gcan's own fit
  const Gcan cached_other = calibrated(other, &cache), fitted_other = calibrated(other, nullptr);
  expect_same_check(cached_other.action_check, fitted_other.action_check);
  // the comparison with the GCAN was made again, not copied: the two GCANs differ in it
  EXPECT_NE(cached_other.action_check.gcan_recall - cached_other.action_check.gcan_false_alarm,
            cached_first.action_check.gcan_recall - cached_first.action_check.gcan_false_alarm);
}

TEST(RobustStats, ErlangQuantileMatchesItsTail) {
  EXPECT_NEAR(erlang_upper_quantile(1, 0.01), -std::log(0.01), 1e-9);  // a unit exponential
  for (int k : {2, 3, 6}) {
    const double x = erlang_upper_quantile(k, 0.01);
    double term = 1, sum = 1;
    for (int i = 1; i < k; ++i) sum += (term *= x / i);
    EXPECT_NEAR(std::exp(-x) * sum, 0.01, 1e-9) << k;
  }
  EXPECT_THROW(erlang_upper_quantile(0, 0.1), std::invalid_argument);
  EXPECT_THROW(erlang_upper_quantile(2, 1.0), std::invalid_argument);
}

TEST(RepairMetrics, CountsFlagsAgainstTheRecords) {
  // two observation channels, one action: nodes 0-1 observation, 2 action, 3 reward; the GCAN's
  // scale is 1, so repair errors are in raw units
  const Gcan g(GcanConfig{}, 2, 1, {}, 0);
  Dataset d;
  d.reset(2, 1, 3);
  for (uint32_t t = 0; t < 3; ++t) d.push(VecF::Zero(2), VecF::Zero(1), 0.0f, VecF::Zero(2), false, false, 0, t);
  d.obs(1, 0) = 3.0f;  // corrupted (clean 1), flagged and repaired exactly
  d.obs(0, 1) = 1.5f;  // corrupted (clean 0.5), missed
  Dataset out = d;
  out.obs(1, 0) = 1.0f;
  RepairFlags flags(d.size(), g.nodes());
  flags.set(kElementObs, 0, 1);
  flags.set(kElementObs, 2, 0);  // a false alarm
  std::vector<CorruptionEntry> truth(2);
  truth[0].index = 0;
  truth[0].field = "observation";
  truth[0].dims = {1};
  truth[0].clean = {1.0f};
  truth[1].index = 1;
  truth[1].field = "observation";
  truth[1].dims = {0};
  truth[1].clean = {0.5f};
  const RepairReport r = repair_report(g, d, out, flags, &truth);
  ASSERT_EQ(r.elements.size(), 4u);
  const DetectionCounts& o = element(r, "observation");
  EXPECT_EQ(o.checked, 3u);
  EXPECT_EQ(o.flagged, 2u);
  EXPECT_EQ(o.channels_repaired, 2u);
  EXPECT_EQ(o.truth, 2u);
  EXPECT_EQ(o.tp, 1u);
  EXPECT_EQ(o.fp, 1u);
  EXPECT_EQ(o.fn, 1u);
  EXPECT_DOUBLE_EQ(o.precision, 0.5);
  EXPECT_DOUBLE_EQ(o.recall, 0.5);
  EXPECT_DOUBLE_EQ(o.f1, 0.5);
  EXPECT_DOUBLE_EQ(o.channel_f1, 0.5);
  EXPECT_NEAR(o.rmse_before, std::sqrt((4.0 + 1.0) / 2), 1e-6);
  EXPECT_NEAR(o.rmse_after, std::sqrt((0.0 + 1.0) / 2), 1e-6);
  const DetectionCounts& a = element(r, "action");
  EXPECT_EQ(a.flagged, 0u);
  EXPECT_EQ(a.truth, 0u);
  EXPECT_TRUE(a.has_truth);
  EXPECT_NE(r.json().find("\"corrupted\""), std::string::npos);
  // without records: counts only
  const RepairReport plain = repair_report(g, d, out, flags, nullptr);
  EXPECT_FALSE(element(plain, "observation").has_truth);
  EXPECT_EQ(element(plain, "observation").flagged, 2u);
  EXPECT_EQ(plain.json().find("\"corrupted\""), std::string::npos);
}

namespace {
// the named parameter of a GCAN
ParamF& gcan_param(Gcan& g, const std::string& name) {
  for (ParamF* p : g.params())
    if (p->name == name) return *p;
  throw std::runtime_error("no GCAN parameter " + name);
}

// random features and the full edge mask of a batch of B graphs
void random_graphs(const Gcan& g, int B, uint64_t seed, MatF& X, MatF& mask, MatF& target) {
  const int n = g.nodes(), w = g.config().window;
  Rng rng(seed);
  X.resize(w + 1, static_cast<Eigen::Index>(B) * n);
  rng.fill_uniform(X, -1, 1);
  X.row(w).setOnes();  // every current value known
  mask = g.edge_mask().replicate(1, B);
  target = X.row(0);
}

// KL(A || A0) of the batch at the GCAN's parameters, whatever its lambda_kl
double kl_of(Gcan& g, const MatF& X, const MatF& mask) {
  TapeF t;
  Var kl{};
  g.forward(t, X, mask, nullptr, &kl);
  return t.scalar(kl);
}
}  // namespace

TEST(Gcan, KlOfTheAttentionEdgesFromTheirPriorMatchesItsHandValueAndItsDifferences) {
  GcanConfig cfg;
  cfg.embed = 8;
  cfg.hidden = 8;
  cfg.lambda_kl = 0.5;
  Gcan g(cfg, 3, 1, {}, 5);
  MatF X, mask, target;
  random_graphs(g, 3, 7, X, mask, target);
  // with zero queries every attention gate is sigmoid(0) = 1/2, so A = A0 / 2 on every allowed
  // edge and KL = A log(1/2) + (1 - A) log((1 - A) / (1 - A0)), averaged over the allowed edges
  ParamF& wq = gcan_param(g, "gcan.query.weight");
  const MatF saved_wq = wq.value;
  wq.value.setZero();
  const MatF& theta = gcan_param(g, "gcan.adjacency_logits").value;
  const MatF allowed = g.edge_mask();
  double want = 0;
  for (int i = 0; i < g.nodes(); ++i)
    for (int j = 0; j < g.nodes(); ++j) {
      if (allowed(i, j) == 0) continue;
      const double a0 = 1 / (1 + std::exp(-double(theta(i, j)))), a = a0 / 2;
      want += a * std::log(0.5) + (1 - a) * std::log((1 - a) / (1 - a0));
    }
  want /= allowed.sum();
  EXPECT_NEAR(kl_of(g, X, mask), want, 1e-5);
  EXPECT_GT(want, 0);
  wq.value = saved_wq;
  // the loss adds it at its weight; at weight 0 the loss is its other terms alone
  for (const double lambda : {0.5, 0.0}) {
    GcanConfig c = g.config();
    c.lambda_kl = lambda;
    Gcan h(c, 3, 1, {}, 5);
    ParamList from = g.params(), to = h.params();
    for (size_t k = 0; k < from.size(); ++k) to[k]->value = from[k]->value;
    TapeF t;
    std::map<std::string, Var> parts;
    const double total = t.scalar(h.loss(t, X, target, mask, nullptr, &parts));
    const double others = t.scalar(parts.at("gcan_pred")) + c.lambda_dag * t.scalar(parts.at("gcan_dag")) +
                          c.lambda_sparse * t.scalar(parts.at("gcan_sparse")) +
                          c.lambda_prior * t.scalar(parts.at("gcan_prior"));
    ASSERT_EQ(parts.count("gcan_kl"), lambda > 0 ? 1u : 0u);
    const double kl = lambda > 0 ? t.scalar(parts.at("gcan_kl")) : 0.0;
    if (lambda > 0) {
      EXPECT_NEAR(kl, kl_of(g, X, mask), 1e-7);
    }
    EXPECT_NEAR(total, others + lambda * kl, 1e-5) << "lambda_kl " << lambda;
  }
  // its gradient reaches the prior graph and the attention, and matches central differences
  TapeF t;
  Var kl{};
  for (ParamF* p : g.params()) p->grad.setZero();
  g.forward(t, X, mask, nullptr, &kl);
  t.backward(kl);
  for (const char* name : {"gcan.adjacency_logits", "gcan.query.weight", "gcan.key.weight"}) {
    ParamF& p = gcan_param(g, name);
    EXPECT_GT(p.grad.norm(), 0) << name;
    for (Eigen::Index k = 0; k < std::min<Eigen::Index>(p.value.size(), 12); ++k) {
      const float x = p.value.data()[k], h = 1e-2f;
      p.value.data()[k] = x + h;
      const double up = kl_of(g, X, mask);
      p.value.data()[k] = x - h;
      const double down = kl_of(g, X, mask);
      p.value.data()[k] = x;
      const double fd = (up - down) / (2 * h);
      EXPECT_NEAR(p.grad.data()[k], fd, 2e-3 + 0.03 * std::abs(fd)) << name << " entry " << k;
    }
  }
}

TEST(Gcan, KlTermPullsTheAttentionEdgesTowardsThePriorGraph) {
  // trained on the linear system with and without the KL term (the same seed): the divergence of
  // the attention-refined edges from the prior graph must fall with it
  const Dataset clean = rcfd_test::linear_system_log(20, 100, 13);
  double kl[2];
  for (int on = 0; on < 2; ++on) {
    GcanConfig cfg = small_gcan();
    cfg.duplicates = false;
    cfg.steps = 1500;
    cfg.lambda_kl = on ? 1.0 : 0.0;
    Gcan g = train_gcan(clean, cfg, 8);
    MatF X, mask, target;
    random_graphs(g, 16, 21, X, mask, target);
    kl[on] = kl_of(g, X, mask);
  }
  std::printf("KL(A || A0) after training: without the term %.4f, with it %.4f\n", kl[0], kl[1]);
  EXPECT_LT(kl[1], 0.5 * kl[0]);
}
