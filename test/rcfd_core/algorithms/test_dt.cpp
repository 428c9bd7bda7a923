// Decision Transformer and RDT: return conditioning learnt over multi-step episodes and served
// from a bundle (the context and the return-to-go counted down by the rewards), RDT's iterative
// correction finding corrupted actions, and the trajectory view's padding.
#include <gtest/gtest.h>
#include <rcfd_core/algorithms/dt.h>
#include <rcfd_core/nn/transformer.h>
#include <rcfd_core/serving/policy.h>

#include <cmath>

using namespace rcfd;

namespace {

constexpr int kLen = 6;  // steps per episode

// Episodes of kLen steps over the same states (the step's phase, observed as cos/sin); an expert
// episode acts +0.5 and earns 1 per step (return 6), a poor one acts -0.5 and earns nothing. Only
// the return-to-go tells them apart: conditioned on 6 the policy must act +0.5 at every step as
// its return-to-go counts down 6, 5, ..., 1; conditioned on 0, -0.5.
Dataset conditioned_episodes(int episodes, uint64_t seed) {
  Dataset d;
  d.info.env = "test";
  d.info.observation_names = {"phase/cos", "phase/sin"};
  d.info.action_names = {"u"};
  d.reset(2, 1, episodes * kLen);
  Rng rng(seed);
  for (int e = 0; e < episodes; ++e) {
    const bool expert = e % 2 == 0;
    for (int t = 0; t < kLen; ++t) {
      VecF o(2), o2(2), a(1);
      o << std::cos(0.5f * t), std::sin(0.5f * t);
      o2 << std::cos(0.5f * (t + 1)), std::sin(0.5f * (t + 1));
      a(0) = (expert ? 0.5f : -0.5f) + static_cast<float>(rng.normal(0.0, 0.02));
      d.push(o, a, expert ? 1.0f : 0.0f, o2, false, t + 1 == kLen, static_cast<uint32_t>(e), static_cast<uint32_t>(t));
    }
  }
  d.shrink();
  return d;
}

DtConfig small_config() {
  DtConfig c;
  c.net.obs_dim = 2;
  c.net.act_dim = 1;
  c.net.embed = 32;
  c.net.layers = 1;
  c.net.heads = 2;
  c.net.context = 4;
  c.net.max_steps = kLen;
  c.net.embedding_dropout = 0.0;
  c.net.residual_dropout = 0.0;
  c.lr = 1e-3;
  c.warmup_steps = 50;
  c.clip_grad = 1.0;
  c.reward_scale = 0.1;
  c.target_return = kLen;
  return c;
}

// windows from uniformly drawn transitions, as the training loop draws them
Batch uniform_batch(const Dataset& d, Rng& rng, int B) {
  Batch b;
  b.resize(d.obs_dim(), d.act_dim(), B);
  sample_batch(d.obs, d.next_obs, d, rng, b);
  return b;
}

PolicyMeta meta_for(const Dataset& d, const std::string& algo) {
  PolicyMeta m;
  m.algo = algo;
  m.env = d.info.env;
  m.kind = "decision_transformer";
  m.obs_names = d.info.observation_names;
  m.act_names = d.info.action_names;
  m.obs_mean = VecF::Zero(d.obs_dim());
  m.obs_std = VecF::Ones(d.obs_dim());
  return m;
}

// the served policy's actions over one episode of the problem, the rewards it would have earned
// fed back (1 for acting like the expert)
std::vector<float> serve_episode(LoadedPolicy& p) {
  std::vector<float> acts;
  p.reset();
  VecF o(2), a(1);
  for (int t = 0; t < kLen; ++t) {
    o << std::cos(0.5f * t), std::sin(0.5f * t);
    serve_command(p, o, a);
    acts.push_back(a(0));
    p.set_last_reward(a(0) > 0 ? 1.0 : 0.0);
  }
  return acts;
}

}  // namespace

TEST(DecisionTransformer, DropoutDropsItsShareAndKeepsTheMean) {
  // 100,000 elements of ones (odd column count: the last mask element has no partner draw)
  const double p = 0.1;
  TapeF t;
  const MatF x = MatF::Ones(100, 1001);
  Rng rng(7), again(7);
  MatF mask, mask_again, mask_next;
  Var y = dropout(t, t.constant(x), p, &rng, mask);
  const MatF& Y = t.value(y);
  const double dropped = static_cast<double>((Y.array() == 0.0f).count()) / static_cast<double>(Y.size());
  // binomial sd of the share over 100,100 elements: 0.00095
  EXPECT_NEAR(dropped, p, 0.004);
  EXPECT_TRUE(((Y.array() == 0.0f) || (Y.array() - static_cast<float>(1.0 / (1.0 - p))).abs() < 1e-6f).all());
  EXPECT_NEAR(Y.mean(), 1.0, 0.006);
  // neighbouring elements (the two halves of one draw) drop independently: P(both) = p^2
  double both = 0, pairs = 0;
  for (Eigen::Index i = 0; i + 1 < Y.size(); i += 2, ++pairs) both += Y.data()[i] == 0.0f && Y.data()[i + 1] == 0.0f;
  EXPECT_NEAR(both / pairs, p * p, 0.003);
  // the same seed gives the same mask, the next call another one; gradient = the mask
  TapeF t2;
  dropout(t2, t2.constant(x), p, &again, mask_again);
  EXPECT_TRUE(mask_again == mask);
  dropout(t2, t2.constant(x), p, &again, mask_next);
  EXPECT_GT((mask_next.array() != mask.array()).count(), 1000);
  TapeF t3;
  Param<float> w("w", 100, 1001);
  w.value.setOnes();
  Rng r3(7);
  MatF m3;
  t3.backward(t3.sum(dropout(t3, t3.param(w), p, &r3, m3)));
  EXPECT_TRUE(w.grad.isApprox(m3));
  // p = 0 or no generator: the input itself
  TapeF t4;
  Var in = t4.constant(x);
  EXPECT_EQ(dropout(t4, in, 0.0, &rng, mask).id, in.id);
  EXPECT_EQ(dropout(t4, in, p, nullptr, mask).id, in.id);
  EXPECT_THROW(dropout(t4, in, 1.0, &rng, mask), std::invalid_argument);
}

TEST(DecisionTransformer, LearnsReturnConditioningAndServesItFromABundle) {
  const Dataset d = conditioned_episodes(40, 1);
  const DtConfig c = small_config();
  DecisionTransformer dt(c, d, VecF::Zero(2), VecF::Ones(2), 0);
  Rng rng(2);
  double loss = 0;
  for (int i = 0; i < 600; ++i) loss = dt.update(uniform_batch(d, rng, 32)).at("action");
  EXPECT_LT(loss, 0.01);
  EXPECT_EQ(dt.steps(), 600);
  // served with the target return the bundle holds (6): the expert's action at every step
  Bundle b = dt.make_bundle(meta_for(d, "dt"), {});
  LoadedPolicy hi(b, "dt bundle");
  EXPECT_TRUE(hi.needs_reward());
  for (float a : serve_episode(hi)) EXPECT_NEAR(a, 0.5f, 0.1f);
  // the same network asked for nothing: the poor behaviour
  b.metadata["rcfd.dt.target_return"] = "0";
  LoadedPolicy lo(b, "dt bundle, target 0");
  for (float a : serve_episode(lo)) EXPECT_NEAR(a, -0.5f, 0.1f);
  // a bundle with a broken size is refused by name
  b.metadata["rcfd.dt.layers"] = "1e9";
  try {
    LoadedPolicy bad(b, "broken.rcfd");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("broken.rcfd"), std::string::npos) << e.what();
  }
}

TEST(DecisionTransformer, PaddedTailsDoNotCountAndTheLogIsUnchanged) {
  const Dataset d = conditioned_episodes(4, 3);
  DtConfig c = small_config();
  DecisionTransformer dt(c, d, VecF::Zero(2), VecF::Ones(2), 0);
  // windows starting at each episode's last step: one real token, three padded
  Batch b;
  b.resize(2, 1, 4);
  for (int j = 0; j < 4; ++j) b.index[static_cast<size_t>(j)] = j * kLen + kLen - 1;
  const double l = dt.update(b).at("action");
  EXPECT_TRUE(std::isfinite(l));
  EXPECT_GT(l, 0.0);
  // plain DT corrects nothing
  EXPECT_EQ(dt.actions(), d.act);
  EXPECT_EQ(dt.rewards(), d.rew);
  EXPECT_TRUE(dt.report_json().empty());
}

TEST(RobustDecisionTransformer, CorrectionFindsCorruptedActions) {
  Dataset d = conditioned_episodes(80, 4);
  // one logged action in 40 replaced by the opposite behaviour's, recorded as the truth (the
  // z-score of a rare outlier in a two-point mixture of rate p is at most sqrt((1 - p) / p): about
  // 6 here; at RIQL's rate 0.3 it would be 1.5 and no threshold of RDT's would fire)
  std::vector<CorruptionEntry> truth;
  for (Eigen::Index i = 3; i < d.size(); i += 40) {
    CorruptionEntry e;
    e.index = static_cast<uint32_t>(i);
    e.field = "action";
    e.mode = "random";
    e.dims = {0};
    e.clean = {d.act(0, i)};
    d.act(0, i) = -d.act(0, i) * 1.6f;
    e.corrupted = {d.act(0, i)};
    truth.push_back(e);
  }
  DtConfig c = small_config();
  c.robust = true;
  c.action_weight_coef = 1.0;
  c.correct_actions_z = 4.0;
  c.correct_start = 600;
  DecisionTransformer rdt(c, d, VecF::Zero(2), VecF::Ones(2), 0, &truth);
  EXPECT_STREQ(rdt.name(), "rdt");
  Rng rng(5);
  for (int i = 0; i < 1000; ++i) rdt.update(uniform_batch(d, rng, 32));
  const CorrectionStats s = rdt.action_correction();
  EXPECT_EQ(s.corrupted, static_cast<int64_t>(truth.size()));
  EXPECT_GT(s.recall(), 0.8) << rdt.report_json();
  EXPECT_GT(s.precision(), 0.9) << rdt.report_json();
  // a corrected action is the behaviour's again, near +-0.5
  for (const auto& e : truth)
    if (rdt.actions()(0, e.index) != d.act(0, e.index)) {
      EXPECT_NEAR(std::abs(rdt.actions()(0, e.index)), 0.5f, 0.15f);
    }
  EXPECT_NE(rdt.report_json().find("\"recall\""), std::string::npos);
  // what it learnt despite the corrupted actions: the expert's action, asked for the expert's return
  LoadedPolicy served(rdt.make_bundle(meta_for(d, "rdt"), {}), "rdt bundle");
  for (float a : serve_episode(served)) EXPECT_NEAR(a, 0.5f, 0.1f);
}
