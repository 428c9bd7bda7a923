// rostest: sim_node and policy_node in closed loop with a Decision Transformer bundle. The node
// keeps the context, counts the return-to-go down by rcfd/reward (paired with each state by its
// stamp) and clears both at every episode end, so the returns through ROS equal `rcfd eval`'s,
// episode for episode; its diagnostics count the rewards used and the states served without one.
#include <diagnostic_msgs/DiagnosticArray.h>
#include <gtest/gtest.h>
#include <ros/ros.h>

#include <mutex>
#include <string>

#include "serve_probe.h"

namespace {
std::string g_model;

std::string value_of(const diagnostic_msgs::DiagnosticStatus& s, const std::string& key) {
  for (const auto& kv : s.values)
    if (kv.key == key) return kv.value;
  return "";
}
}  // namespace

TEST(ServeDt, ReturnsThroughRosEqualRcfdEval) {
  rcfd_test::ServeProbe p;
  rcfd_test::expect_returns_equal_rcfd_eval(p, RCFD_BIN, g_model, 3, -1);
}

TEST(ServeDt, EveryStepsRewardIsCountedDown) {
  rcfd_test::ServeProbe p;
  std::vector<diagnostic_msgs::DiagnosticStatus> statuses;
  ros::Subscriber ds = rcfd_test::record_policy_statuses(p, statuses);
  ASSERT_TRUE(p.wait("two episodes and a diagnostic status after them", [&] {
    return p.episodes.size() >= 2 && !statuses.empty() && value_of(statuses.back(), "rewards counted down") != "" &&
           std::stoull(value_of(statuses.back(), "rewards counted down")) > 100;
  }));
  std::lock_guard<std::mutex> l(p.mu);
  const auto& s = statuses.back();
  // at most the first step's: its reward can be published before the node's rcfd/reward
  // subscription has connected (the state's own subscription connected first)
  EXPECT_LE(std::stoull(value_of(s, "states served without their reward")), 1u);
  EXPECT_EQ(s.level, diagnostic_msgs::DiagnosticStatus::OK) << s.message;
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_serve_dt");
  ros::NodeHandle pnh("~");
  pnh.getParam("model", g_model);
  ros::AsyncSpinner spinner(2);
  spinner.start();
  return RUN_ALL_TESTS();
}
