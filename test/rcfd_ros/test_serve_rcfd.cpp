// rostest: policy_node serving an RCFD bundle in closed loop with sim_node. The commands equal
// what the RCFD runtime gives in-process for the same observations (the ROS path changes
// nothing); every diagnosis carries per-channel scores, flags, repaired values and the causal
// features; a JointState with a missing (NaN) channel is repaired, not refused.
#include <gtest/gtest.h>
#include <rcfd_core/rcfd/runtime.h>
#include <rcfd_msgs/Diagnosis.h>
#include <rcfd_msgs/Transition.h>
#include <ros/ros.h>
#include <sensor_msgs/JointState.h>
#include <std_msgs/Float64MultiArray.h>
#include <std_srvs/SetBool.h>

#include <cmath>
#include <functional>
#include <mutex>

#include "serve_probe.h"

namespace {
std::string g_model;
int g_max_repaired = 3;

}  // namespace

TEST(ServeRcfd, ReturnsThroughRosEqualRcfdEval) {
  rcfd_test::ServeProbe p;
  rcfd_test::expect_returns_equal_rcfd_eval(p, RCFD_BIN, g_model, 2, g_max_repaired);
}

TEST(ServeRcfd, CommandsEqualTheRuntimeInProcess) {
  rcfd_test::ServeProbe p;
  ASSERT_TRUE(p.wait("400 transitions", [&] { return p.transitions.size() >= 400; }))
      << "the sim/policy loop did not run";
  const rcfd::RcfdRuntime rt(g_model);
  auto st = rt.make_state();
  auto out = rt.make_output();
  std::lock_guard<std::mutex> l(p.mu);
  rcfd::VecF sent(3);
  size_t compared = 0;
  // from the first episode start in the recording on, the node's window and this one start empty
  // together (the node resets at each episode's first state), so every command must match
  size_t first = 0;
  while (first < p.transitions.size() && p.transitions[first].step != 0) ++first;
  ASSERT_LT(first, 200u) << "no episode started in the first 200 recorded transitions";
  for (size_t i = first; i < first + 200; ++i) {
    const auto& t = p.transitions[i];
    rt.step(st, Eigen::Map<const rcfd::VecF>(t.observation.data(), 11), out);
    const bool fallback = out.flagged > g_max_repaired;
    for (int k = 0; k < 3; ++k) sent(k) = fallback ? 0.0f : std::clamp(out.action(k), -1.0f, 1.0f);
    rt.set_last_action(st, sent);
    for (int k = 0; k < 3; ++k) {
      ASSERT_TRUE(std::isfinite(t.action[k]));
      EXPECT_NEAR(t.action[k], sent(k), 1e-5) << "transition " << i << " (step " << t.step << ")";
    }
    ++compared;
    if (t.terminal || t.timeout) {
      // the node also answered the episode's last state (sim_node discards that answer and resets)
      rt.step(st, Eigen::Map<const rcfd::VecF>(t.next_observation.data(), 11), out);
      const bool fb = out.flagged > g_max_repaired;
      for (int k = 0; k < 3; ++k) sent(k) = fb ? 0.0f : std::clamp(out.action(k), -1.0f, 1.0f);
      rt.set_last_action(st, sent);
      rt.reset(st);  // the node resets its window at the next episode's first state (rcfd/episode)
    }
  }
  EXPECT_EQ(compared, 200u);
}

TEST(ServeRcfd, DiagnosisCarriesScoresFlagsAndCausalFeatures) {
  rcfd_test::ServeProbe p;
  ASSERT_TRUE(p.wait("20 diagnoses", [&] { return p.diagnoses.size() >= 20; }));
  const rcfd::RcfdRuntime rt(g_model);
  std::lock_guard<std::mutex> l(p.mu);
  const auto& d = p.diagnoses.back();
  ASSERT_EQ(d.channels.size(), 11u);
  EXPECT_EQ(d.causal_features.size(), static_cast<size_t>(rt.latent()));
  uint32_t flagged = 0;
  for (const auto& c : d.channels) {
    EXPECT_TRUE(std::isfinite(c.anomaly_score));
    EXPECT_TRUE(std::isfinite(c.repaired));
    flagged += c.corrupted;
    if (!c.corrupted) {
      EXPECT_EQ(c.observed, c.repaired);
    }
  }
  EXPECT_EQ(flagged, d.num_repaired);
}

TEST(ServeRcfd, AMissingChannelIsRepairedNotRefused) {
  rcfd_test::ServeProbe p;
  ASSERT_TRUE(ros::service::waitForService("/sim/pause", ros::Duration(10)));
  ASSERT_TRUE(p.wait("10 commands", [&] { return p.commands.size() >= 10; }));
  ASSERT_TRUE(
      p.wait("policy_node to subscribe this test's joint_states", [&] { return p.js.getNumSubscribers() > 0; }));
  ASSERT_TRUE(rcfd_test::pause_sim(true));
  // the paused loop's last messages (and /clock) arrive first: this state is stamped after them
  ASSERT_TRUE(p.settle());
  const sensor_msgs::JointState js = rcfd_test::hopper_state_with_nan_velocity();
  auto answered = [&] {
    for (const auto& d : p.diagnoses)
      if (d.header.stamp == js.header.stamp) return &d;
    return static_cast<const rcfd_msgs::Diagnosis*>(nullptr);
  };
  p.js.publish(js);
  ASSERT_TRUE(p.wait(
      "the diagnosis of the JointState with a NaN", [&] { return answered() != nullptr; }, 5.0));
  {
    std::lock_guard<std::mutex> l(p.mu);
    const auto& d = *answered();
    // observation layout: 5 positions (rootz, rooty, thigh, leg, foot), then 6 velocities; the
    // NaN is rooty's velocity, channel 7
    ASSERT_EQ(d.channels.size(), 11u);
    EXPECT_TRUE(d.channels[7].corrupted);
    EXPECT_TRUE(std::isfinite(d.channels[7].repaired));
    EXPECT_GE(d.num_repaired, 1u);
  }
  ASSERT_TRUE(rcfd_test::pause_sim(false));
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_serve_rcfd");
  ros::NodeHandle pnh("~");
  pnh.getParam("model", g_model);
  pnh.getParam("max_repaired", g_max_repaired);
  ros::AsyncSpinner spinner(2);
  spinner.start();
  return RUN_ALL_TESTS();
}
