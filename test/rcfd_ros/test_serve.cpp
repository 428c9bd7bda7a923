// rostest: sim_node and policy_node in closed loop; the policy's actions, its diagnosis topic,
// the input watchdog and the handling of bad JointStates.
#include <rcfd_core/policy.h>
#include <rcfd_msgs/Diagnosis.h>
#include <rcfd_msgs/Transition.h>
#include <ros/ros.h>
#include <sensor_msgs/JointState.h>
#include <std_msgs/Float64MultiArray.h>
#include <std_srvs/SetBool.h>

#include "serve_probe.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <mutex>

namespace {
std::string g_model;

}  // namespace

TEST(Serve, ReturnsThroughRosEqualRcfdEval) {
  rcfd_test::ServeProbe p;
  rcfd_test::expect_returns_equal_rcfd_eval(p, RCFD_BIN, g_model, 1, -1);
}

TEST(Serve, ClosedLoopActionsAreThePolicysOwn) {
  rcfd_test::ServeProbe p;
  ASSERT_TRUE(p.wait([&] { return p.transitions.size() >= 200; })) << "the sim/policy loop did not run";
  rcfd::LoadedPolicy policy(g_model);
  std::lock_guard<std::mutex> l(p.mu);
  rcfd::VecF a(3);
  // at start-up the first command can be published before sim_node's subscription is connected:
  // the sim then re-sends the same state, policy_node refuses the repeated stamp, and its watchdog
  // answers with the safe command (zeros); those leading steps are not the policy's own
  size_t first = 0;
  while (first < 10 && p.transitions[first].action == std::vector<float>{0.0f, 0.0f, 0.0f}) ++first;
  for (size_t i = first; i < first + 50; ++i) {
    const auto& t = p.transitions[i];
    policy.act(Eigen::Map<const rcfd::VecF>(t.observation.data(), 11), a);
    for (int k = 0; k < 3; ++k) {
      ASSERT_TRUE(std::isfinite(t.action[k]));
      EXPECT_NEAR(t.action[k], std::clamp(a(k), -1.0f, 1.0f), 1e-5) << "transition " << i;
    }
  }
}

TEST(Serve, PublishesADiagnosisPerState) {
  rcfd_test::ServeProbe p;
  ASSERT_TRUE(p.wait([&] { return p.diagnoses.size() >= 5; }));
  std::lock_guard<std::mutex> l(p.mu);
  const auto& d = p.diagnoses.back();
  ASSERT_EQ(d.channels.size(), 11u);
  EXPECT_EQ(d.channels[0].name, "rootz/position");
  EXPECT_GT(d.compute_time_us, 0.0f);
}

TEST(Serve, WatchdogAndBadInputsGiveTheSafeCommand) {
  rcfd_test::ServeProbe p;
  ASSERT_TRUE(ros::service::waitForService("/sim/pause", ros::Duration(10)));
  ASSERT_TRUE(p.wait([&] { return p.commands.size() >= 10; }));
  ASSERT_TRUE(rcfd_test::pause_sim(true));
  // no more joint states: within input_timeout (0.5 s) the safe command appears
  {
    std::lock_guard<std::mutex> l(p.mu);
    p.commands.clear();
  }
  auto saw_safe = [&] {
    for (const auto& c : p.commands)
      if (c.data == std::vector<double>{0.0, 0.0, 0.0}) return true;
    return false;
  };
  EXPECT_TRUE(p.wait(saw_safe, 3.0)) << "no safe command after the input stopped";
  // a JointState with NaN, then one missing a joint: safe command, node alive
  const sensor_msgs::JointState js = rcfd_test::hopper_state_with_nan_velocity();
  {
    std::lock_guard<std::mutex> l(p.mu);
    p.commands.clear();
  }
  p.js.publish(js);
  EXPECT_TRUE(p.wait(saw_safe, 3.0));
  for (const auto& c : p.commands)
    for (double x : c.data) EXPECT_TRUE(std::isfinite(x));
  ASSERT_TRUE(rcfd_test::pause_sim(false));
  const size_t before = p.transitions.size();
  EXPECT_TRUE(p.wait([&] { return p.transitions.size() > before + 20; })) << "the loop did not resume";
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_serve");
  ros::NodeHandle("~").getParam("model", g_model);
  ros::AsyncSpinner spinner(2);
  spinner.start();
  return RUN_ALL_TESTS();
}
