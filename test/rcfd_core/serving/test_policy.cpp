// The serving rule: what is sent for a policy's output (clipped, never NaN, the safe command past
// max_repaired flagged channels), and that the policy always hears what was sent.
#include <gtest/gtest.h>
#include <rcfd_core/serving/policy.h>

#include <cmath>
#include <limits>
#include <random>
#include <string>

using namespace rcfd;

namespace {
// a policy whose next action and diagnosis the test sets, recording what it is told was sent
class ScriptedPolicy : public Policy {
 public:
  explicit ScriptedPolicy(bool diagnoses) : diagnoses_(diagnoses) { out_.flags.assign(3, 0); }
  void act(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action) override {
    seen = obs;
    action = next;
  }
  void set_last_action(const Eigen::Ref<const VecF>& a) override { sent = a; }
  const RuntimeOutput* diagnosis() const override { return diagnoses_ ? &out_ : nullptr; }
  void flag(int n) { out_.flagged = n; }
  VecF next = VecF::Zero(2), seen, sent;

 private:
  bool diagnoses_;
  RuntimeOutput out_;
};
}  // namespace

TEST(ServeCommand, ClipsTheActionAndFeedsItBack) {
  ScriptedPolicy p(false);
  VecF obs = VecF::Constant(3, 0.5f), cmd(2);
  p.next << 1.7f, -0.25f;
  EXPECT_EQ(serve_command(p, obs, cmd), CommandSource::kPolicy);
  EXPECT_EQ(p.seen, obs);
  EXPECT_FLOAT_EQ(cmd(0), 1.0f);
  EXPECT_FLOAT_EQ(cmd(1), -0.25f);
  EXPECT_EQ(p.sent, cmd);
}

TEST(ServeCommand, NeverSendsNaNOrInf) {
  ScriptedPolicy p(false);
  VecF obs = VecF::Zero(3), cmd(2);
  for (float bad : {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()}) {
    p.next << 0.3f, bad;
    EXPECT_EQ(serve_command(p, obs, cmd), CommandSource::kNonFinite);
    EXPECT_TRUE(cmd.isZero()) << cmd.transpose();
    EXPECT_TRUE(p.sent.isZero());
  }
}

TEST(ServeCommand, SendsTheSafeCommandPastMaxRepaired) {
  ScriptedPolicy p(true);
  VecF obs = VecF::Zero(3), cmd(2);
  p.next << 0.4f, -0.6f;
  p.flag(2);
  EXPECT_EQ(serve_command(p, obs, cmd, CommandRules{1}), CommandSource::kTooManyRepaired);
  EXPECT_TRUE(cmd.isZero());
  EXPECT_TRUE(p.sent.isZero());
  EXPECT_EQ(serve_command(p, obs, cmd, CommandRules{2}), CommandSource::kPolicy);  // at the limit: acts
  EXPECT_FLOAT_EQ(cmd(1), -0.6f);
  EXPECT_EQ(serve_command(p, obs, cmd, CommandRules{-1}), CommandSource::kPolicy);  // -1: never
  EXPECT_EQ(p.sent, cmd);
}

TEST(ServeCommand, AShippedBundleServesFiniteCommandsInRange) {
  LoadedPolicy p(RCFD_SHIPPED_BUNDLE);
  ASSERT_NE(p.diagnosis(), nullptr);
  VecF obs = VecF::Zero(static_cast<Eigen::Index>(p.meta().obs_names.size()));
  obs(0) = 1.25f;  // hopper standing
  VecF cmd(static_cast<Eigen::Index>(p.meta().act_names.size()));
  for (int t = 0; t < 5; ++t) {
    serve_command(p, obs, cmd, CommandRules{3});
    EXPECT_TRUE(cmd.allFinite());
    EXPECT_LE(cmd.cwiseAbs().maxCoeff(), 1.0f);
  }
}

// The feed-forward form of a policy (what `rcfd export --onnx` writes) acts as the policy does:
// for the two actor kinds and for RCFD acting on the observation as received.
namespace {
VecF random_state(const PolicyMeta& m, std::mt19937& rng) {
  std::normal_distribution<float> z(0.0f, 2.0f);
  VecF s(m.obs_mean.size());
  for (Eigen::Index i = 0; i < s.size(); ++i) s(i) = m.obs_mean(i) + m.obs_std(i) * z(rng);
  return s;
}
void expect_feed_forward_acts_as(Policy& p, int states) {
  const FeedForward f = p.feed_forward();
  std::mt19937 rng(11);
  VecF cmd(static_cast<Eigen::Index>(p.meta().act_names.size()));
  for (int i = 0; i < states; ++i) {
    const VecF s = random_state(p.meta(), rng);
    p.reset();
    serve_command(p, s, cmd);
    const VecF g = f(s);
    ASSERT_EQ(g.size(), cmd.size());
    EXPECT_LE((g - cmd).cwiseAbs().maxCoeff(), 1e-6f) << "state " << i;
  }
}
Bundle random_actor_bundle(const std::string& kind) {
  PolicyMeta m;
  m.algo = kind == "tanh_gaussian" ? "edac" : "bc";
  m.env = "hopper";
  m.kind = kind;
  m.obs_names = {"a", "b", "c", "d"};
  m.act_names = {"x", "y"};
  m.hidden = {16, 8};
  m.obs_mean = VecF::LinSpaced(4, -1.0f, 2.0f);
  m.obs_std = VecF::LinSpaced(4, 0.5f, 3.0f);
  Mlp mlp("actor", MlpConfig{4, m.hidden, kind == "tanh_gaussian" ? 4 : 2, Activation::kRelu,
                             kind == "tanh_gaussian" ? Activation::kNone : Activation::kTanh, false, 1});
  Rng rng(3);
  mlp.init(rng);
  ParamList params;
  mlp.collect(params);
  return make_policy_bundle(m, params);
}
}  // namespace

TEST(FeedForward, ActsAsEveryKindOfPolicy) {
  for (const std::string kind : {"deterministic_tanh", "tanh_gaussian"}) {
    SCOPED_TRACE(kind);
    LoadedPolicy p(random_actor_bundle(kind), kind + " bundle");
    const FeedForward f = p.feed_forward();
    EXPECT_EQ(f.layers.size(), 3U);
    EXPECT_EQ(f.layers.back().weight.rows(), 2);  // the Gaussian's mean only
    EXPECT_EQ(f.layers.back().activation, Activation::kTanh);
    EXPECT_TRUE(f.omitted.empty());
    expect_feed_forward_acts_as(p, 100);
  }
  LoadedPolicy r(RCFD_SHIPPED_BUNDLE);
  r.set_repair(false);
  const FeedForward f = r.feed_forward();
  EXPECT_NE(f.omitted.find("GCAN"), std::string::npos) << f.omitted;
  EXPECT_EQ(f.layers.back().weight.rows(), static_cast<Eigen::Index>(r.meta().act_names.size()));
  expect_feed_forward_acts_as(r, 100);
}

TEST(FeedForward, APolicyWithoutOneSaysSo) {
  ScriptedPolicy p(false);
  EXPECT_THROW(p.feed_forward(), std::invalid_argument);
}
