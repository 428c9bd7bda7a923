// rostest: sim_node and policy_node in closed loop; the policy's actions, its diagnosis topic,
// the input watchdog and the handling of bad JointStates; rostopic reads every topic.
#include <diagnostic_msgs/DiagnosticArray.h>
#include <gtest/gtest.h>
#include <rcfd_core/serving/policy.h>
#include <rcfd_msgs/Diagnosis.h>
#include <rcfd_msgs/Reset.h>
#include <rcfd_msgs/Transition.h>
#include <ros/ros.h>
#include <sensor_msgs/JointState.h>
#include <std_msgs/Float64MultiArray.h>
#include <std_srvs/SetBool.h>

#include <chrono>
#include <cmath>
#include <functional>
#include <mutex>

#include "serve_probe.h"

namespace {
std::string g_model;

// What a user types: rostopic (Python) must decode every topic the nodes publish, the standard
// /diagnostics (python3-diagnostic-msgs) and our own messages (rcfd_msgs' generated Python).
std::string echo(const std::string& args) {
  const auto r = rcfd_test::run_command("timeout 30 rostopic echo -n 1 " + args + " 2>&1");
  return r.status == 0 ? r.out : "exit status " + std::to_string(r.status) + ": " + r.out;
}
// JointStates, each stamped after the last valid one: NaN, short arrays, a renamed joint; then a
// valid state and one stamped before it; each with the problem its ERROR diagnostic names ("" for
// the valid one)
std::vector<std::pair<sensor_msgs::JointState, std::string>> bad_inputs() {
  sensor_msgs::JointState nan = rcfd_test::hopper_state_with_nan_velocity();
  sensor_msgs::JointState shortened = nan, renamed = nan, valid = nan, old = nan;
  shortened.velocity = {0, 0, 0};
  renamed.name[3] = "thigh";
  valid.velocity[2] = 0.0;
  shortened.header.stamp = nan.header.stamp + ros::Duration(0.01);
  renamed.header.stamp = nan.header.stamp + ros::Duration(0.02);
  valid.header.stamp = nan.header.stamp + ros::Duration(0.03);
  old.header.stamp = nan.header.stamp + ros::Duration(0.025);
  old.velocity[2] = 0.0;
  return {{nan, "not finite"}, {shortened, "values for"}, {renamed, "missing"}, {valid, ""}, {old, "out-of-order"}};
}
}  // namespace

TEST(Serve, ReturnsThroughRosEqualRcfdEval) {
  rcfd_test::ServeProbe p;
  rcfd_test::expect_returns_equal_rcfd_eval(p, RCFD_BIN, g_model, 1, -1);
}

TEST(Serve, ClosedLoopActionsAreThePolicysOwn) {
  rcfd_test::ServeProbe p;
  ASSERT_TRUE(p.wait("200 transitions", [&] { return p.transitions.size() >= 200; }))
      << "the sim/policy loop did not run";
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
  ASSERT_TRUE(p.wait("5 diagnoses", [&] { return p.diagnoses.size() >= 5; }));
  std::lock_guard<std::mutex> l(p.mu);
  const auto& d = p.diagnoses.back();
  ASSERT_EQ(d.channels.size(), 11u);
  EXPECT_EQ(d.channels[0].name, "rootz/position");
  EXPECT_GT(d.compute_time_us, 0.0f);
}

TEST(Serve, RostopicEchoesEveryTopic) {
  rcfd_test::ServeProbe p;
  ASSERT_TRUE(p.wait("5 diagnoses", [&] { return p.diagnoses.size() >= 5; }));
  const std::string diag = echo("--filter \"any(s.name == 'policy: policy' for s in m.status)\" /diagnostics");
  EXPECT_NE(diag.find("name: \"policy: policy\""), std::string::npos) << diag;
  EXPECT_NE(diag.find("hardware_id"), std::string::npos) << diag;
  const std::string d = echo("/rcfd/diagnosis");
  EXPECT_NE(d.find("compute_time_us"), std::string::npos) << d;
  EXPECT_NE(d.find("rootz/position"), std::string::npos) << d;
  const std::string t = echo("/rcfd/transitions");
  EXPECT_NE(t.find("next_observation"), std::string::npos) << t;
}

// the loop runs flat out (in one nodelet manager: in one thread, each answer inside the step that
// asked for it); sim_node's services must still be served promptly, and the loop go on after each
TEST(Serve, ServicesAnswerWhileTheLoopRuns) {
  rcfd_test::ServeProbe p;
  ASSERT_TRUE(ros::service::waitForService("/sim/reset", ros::Duration(10)));
  ASSERT_TRUE(p.wait("10 commands", [&] { return p.commands.size() >= 10; }));
  for (uint64_t k = 0; k < 5; ++k) {
    rcfd_msgs::Reset r;
    r.request.seed = 100 + k;
    const auto t0 = std::chrono::steady_clock::now();
    ASSERT_TRUE(ros::service::call("/sim/reset", r) && r.response.success) << "reset " << k;
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    EXPECT_LT(s, 2.0) << "reset " << k << " took " << s << " s";
    const auto t1 = std::chrono::steady_clock::now();
    ASSERT_TRUE(rcfd_test::pause_sim(k % 2 == 0)) << "pause " << k;
    const double s1 = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
    EXPECT_LT(s1, 2.0) << "pause " << (k % 2 == 0) << " took " << s1 << " s";
  }
  ASSERT_TRUE(rcfd_test::pause_sim(false));
  const size_t before = [&] {
    std::lock_guard<std::mutex> l(p.mu);
    return p.transitions.size();
  }();
  EXPECT_TRUE(p.wait("20 more transitions", [&] { return p.transitions.size() > before + 20; }))
      << "the loop did not go on after the resets";
}

TEST(Serve, WatchdogAndBadInputsGiveTheSafeCommand) {
  rcfd_test::ServeProbe p;
  std::vector<diagnostic_msgs::DiagnosticStatus> statuses;
  ros::Subscriber ds = rcfd_test::record_policy_statuses(p, statuses);
  ASSERT_TRUE(ros::service::waitForService("/sim/pause", ros::Duration(10)));
  ASSERT_TRUE(p.wait("10 commands", [&] { return p.commands.size() >= 10; }));
  // policy_node must hear this test's joint_states before the bad ones are sent
  ASSERT_TRUE(rcfd_test::waited_for(
      p.mu, "policy_node to subscribe this test's joint_states and /diagnostics to connect",
      [&] { return p.js.getNumSubscribers() > 0 && ds.getNumPublishers() > 0; },
      [&] {
        return std::to_string(p.js.getNumSubscribers()) + " joint_states subscribers, " +
               std::to_string(ds.getNumPublishers()) + " /diagnostics publishers";
      },
      20.0));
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
  EXPECT_TRUE(p.wait("the safe command after the input stopped", saw_safe, 3.0));
  // bad inputs. Each: the safe command (or nothing), never NaN, and an ERROR on /diagnostics
  // naming the problem.
  for (const auto& [msg, expected] : bad_inputs()) {
    {
      std::lock_guard<std::mutex> l(p.mu);
      p.commands.clear();
      statuses.clear();
    }
    p.js.publish(msg);
    if (expected.empty()) {  // the valid one is answered by the policy
      EXPECT_TRUE(p.wait(
          "an answer to a valid state", [&] { return !p.commands.empty(); }, 3.0));
      continue;
    }
    EXPECT_TRUE(rcfd_test::waited_for(
        p.mu, "an ERROR diagnostic containing '" + expected + "'",
        [&] {
          for (const auto& st : statuses)
            if (st.level == diagnostic_msgs::DiagnosticStatus::ERROR && st.message.find(expected) != std::string::npos)
              return true;
          return false;
        },
        [&] {
          return std::to_string(statuses.size()) +
                 " policy statuses, the last: " + (statuses.empty() ? std::string("none") : statuses.back().message);
        },
        3.0));
    if (expected != "out-of-order") {
      EXPECT_TRUE(p.wait("the safe command", saw_safe, 3.0)) << expected;
    }
    std::lock_guard<std::mutex> l(p.mu);
    for (const auto& c : p.commands)
      for (double x : c.data) EXPECT_TRUE(std::isfinite(x)) << expected;
  }
  // the node is alive and the loop resumes (its states are stamped before the test's last valid
  // one, so the watchdog's safe commands step the sim until it catches up)
  ASSERT_TRUE(rcfd_test::pause_sim(false));
  const size_t before = p.transitions.size();
  EXPECT_TRUE(p.wait("20 more transitions", [&] { return p.transitions.size() > before + 20; }))
      << "the loop did not resume";
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_serve");
  ros::NodeHandle("~").getParam("model", g_model);
  ros::AsyncSpinner spinner(2);
  spinner.start();
  return RUN_ALL_TESTS();
}
