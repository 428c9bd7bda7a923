// The serving rule: what is sent for a policy's output (clipped, never NaN, the safe command past
// max_repaired flagged channels), and that the policy always hears what was sent.
#include <gtest/gtest.h>
#include <rcfd_core/serving/policy.h>

#include <cmath>
#include <limits>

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
