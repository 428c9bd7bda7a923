// A robot that is not built in, end to end on a short budget: the planar arm (a URDF and its
// spec, config/robots/planar_arm.yaml) from its shipped log through `rcfd corrupt` and
// `rcfd train --algo rcfd`, then served through ROS: sim_node simulating the spec, the fault
// injector corrupting its joint_states, policy_node serving the bundle (which carries the arm's
// channel contract), episode_monitor scoring the episodes against the truth. And a bundle of
// another robot served on the arm: every message refused naming the joint it lacks, the safe
// command sent, no crash. Each node is a process of its own.
#include <diagnostic_msgs/DiagnosticArray.h>
#include <gtest/gtest.h>
#include <ros/ros.h>
#include <signal.h>
#include <std_msgs/Float64MultiArray.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "serve_probe.h"

namespace fs = std::filesystem;

namespace {

// whatever happens to the test, no node it started outlives it
struct Children {
  std::vector<pid_t> pids;
  ~Children() {
    for (pid_t p : pids)
      if (p > 0 && ::waitpid(p, nullptr, WNOHANG) == 0) {
        ::kill(p, SIGINT);
        for (int i = 0; i < 100 && ::waitpid(p, nullptr, WNOHANG) == 0; ++i) ::usleep(20000);
        if (::waitpid(p, nullptr, WNOHANG) == 0) {
          ::kill(p, SIGKILL);
          ::waitpid(p, nullptr, 0);
        }
      }
  }
  bool alive(size_t i) const { return ::waitpid(pids[i], nullptr, WNOHANG) == 0; }
};

std::string rcfd(const std::string& args) {
  const rcfd_test::CommandResult r = rcfd_test::run_command(std::string(RCFD_BIN) + " " + args + " 2>&1");
  EXPECT_EQ(r.status, 0) << "rcfd " << args << "\n" << r.out;
  return r.out;
}

}  // namespace

TEST(AnyRobot, ThePlanarArmFromItsLogToAServedRcfdPolicyUnderFaults) {
  ros::param::set("/use_sim_time", false);
  const std::string ws = RCFD_WORKSPACE_DIR, spec = ws + "/config/robots/planar_arm.yaml";
  const fs::path dir = fs::temp_directory_path() / ("rcfd_any_robot_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string bag = (dir / "arm-obs.bag").string(), model = (dir / "arm-rcfd.rcfd").string();
  const std::string summary = (dir / "monitor.json").string();

  // the log: the shipped full-replay log of the arm, observations corrupted at random
  rcfd("corrupt --in " + ws + "/bags/planar_arm-full-replay.bag --out " + bag +
       " --element obs --mode random --rate 0.3 --scale 1.0 --seed 0");
  // RCFD on it, a short budget; the config names the arm's spec (env: robots/planar_arm.yaml)
  const std::string trained = rcfd("train --algo rcfd --bag " + bag + " --config " + ws +
                                   "/config/planar_arm.yaml --steps 400 --eval-every 400 --eval-episodes 1 --seed 0"
                                   " --matmul fp32 --out " +
                                   model + " --run-dir " + (dir / "run").string() + " --json");
  ASSERT_TRUE(fs::exists(model)) << trained;

  Children nodes;
  const std::string bin = RCFD_NODE_DIR;
  nodes.pids.push_back(
      rcfd_test::spawn_process(bin + "/sim_node", {"__name:=sim", "joint_states:=joint_states_raw", "_robot:=" + spec,
                                                   "_mode:=lockstep", "_seed:=3", "_start_paused:=true"}));
  nodes.pids.push_back(rcfd_test::spawn_process(
      bin + "/fault_injector_node",
      {"__name:=injector", "joint_states_in:=joint_states_raw", "_kind:=random", "_magnitude:=1.0", "_rate:=0.3",
       "_schedule:=messages", "_seed:=0", "_model:=" + model}));
  nodes.pids.push_back(rcfd_test::spawn_process(bin + "/policy_node", {"__name:=policy", "_model:=" + model}));
  nodes.pids.push_back(rcfd_test::spawn_process(
      bin + "/episode_monitor", {"__name:=monitor", "_episodes:=2", "_label:=arm", "_truth_topic:=joint_states_raw",
                                 "_robot:=" + spec, "_output:=" + summary}));
  // a bundle of another robot (the hopper) on the arm's joint_states: refused, not crashed
  nodes.pids.push_back(rcfd_test::spawn_process(
      bin + "/policy_node",
      {"__name:=hopper_policy", "__ns:=/other", "joint_states:=/joint_states", "_model:=" RCFD_SHIPPED_BUNDLE}));

  ros::NodeHandle nh;
  std::mutex mu;
  std::vector<std_msgs::Float64MultiArray> commands, other_commands;
  std::vector<std::string> other_status;
  auto c1 = rcfd_test::record(nh, "/rcfd/command", 10000, mu, commands);
  auto c2 = rcfd_test::record(nh, "/other/rcfd/command", 10000, mu, other_commands);
  auto diag = nh.subscribe<diagnostic_msgs::DiagnosticArray>(
      "/diagnostics", 1000, [&](const diagnostic_msgs::DiagnosticArray::ConstPtr& m) {
        std::lock_guard<std::mutex> l(mu);
        for (const auto& s : m->status)
          if (s.name.find("hopper_policy") != std::string::npos) {
            std::string all = s.message;  // the summary and its values ("last problem": ...)
            for (const auto& kv : s.values) all += "; " + kv.key + ": " + kv.value;
            other_status.push_back(all);
          }
      });
  // the monitor connected to every topic it scores, and this test to the commands, before the arm moves
  struct Link {
    std::string publisher, topic, subscriber;
  };
  const std::string me = ros::this_node::getName();
  const std::vector<Link> links = {{"/sim", "/rcfd/episode", "/monitor"},
                                   {"/sim", "/joint_states_raw", "/monitor"},
                                   {"/injector", "/rcfd/faults", "/monitor"},
                                   {"/policy", "/rcfd/diagnosis", "/monitor"},
                                   {"/policy", "/rcfd/command", me}};
  std::string missing;
  ASSERT_TRUE(rcfd_test::waited_for(
      mu, "the monitor and the test connected to their publishers",
      [&] {
        missing.clear();
        for (const auto& l : links) {
          const auto subs = rcfd_test::served_subscribers(l.publisher, l.topic);
          if (std::find(subs.begin(), subs.end(), l.subscriber) == subs.end()) missing += " " + l.topic;
        }
        return missing.empty();
      },
      [&] { return "not yet on" + missing; }, 120.0));
  ASSERT_TRUE(rcfd_test::pause_sim(false, "/sim"));
  ASSERT_TRUE(rcfd_test::waited_for(
      mu, "the monitor's summary", [&] { return fs::exists(summary); },
      [&] { return std::to_string(commands.size()) + " commands so far"; }, 240.0));

  std::ifstream in(summary);
  const nlohmann::json j = nlohmann::json::parse(in);
  ASSERT_EQ(j["episodes"].size(), 2u) << j.dump();
  for (const auto& e : j["episodes"]) {
    EXPECT_EQ(e["length"].get<int>(), 200) << "the spec's time limit: " << e.dump();
    EXPECT_TRUE(std::isfinite(e["return"].get<double>())) << e.dump();
  }
  // every state scored against the truth; the injector's faults were there to be found
  EXPECT_GE(j["scored_states"].get<int>(), 400) << j.dump();
  const auto& ch = j["detection"]["channel"];
  EXPECT_GT(ch["tp"].get<int>() + ch["fn"].get<int>(), 100) << "faulted channels: " << ch.dump();
  EXPECT_GT(j["error"]["faulted_channels"]["values"].get<int>(), 0) << j.dump();
  {
    std::lock_guard<std::mutex> l(mu);
    ASSERT_GE(commands.size(), 400u);
    for (const auto& c : commands) {
      ASSERT_EQ(c.data.size(), 2u);
      for (double v : c.data) ASSERT_TRUE(std::isfinite(v) && std::abs(v) <= 1.0) << v;
    }
  }
  // the hopper bundle on the arm: alive, sending its (finite) safe command, saying what it lacks
  ASSERT_TRUE(rcfd_test::waited_for(
      mu, "the hopper policy's diagnostics naming the missing joint",
      [&] {
        for (const auto& st : other_status)
          if (st.find("joint 'rootz' missing") != std::string::npos) return !other_commands.empty();
        return false;
      },
      [&] { return std::to_string(other_status.size()) + " statuses"; }, 30.0));
  EXPECT_TRUE(nodes.alive(4)) << "the mismatched policy_node crashed";
  {
    std::lock_guard<std::mutex> l(mu);
    for (const auto& c : other_commands)
      for (double v : c.data) ASSERT_TRUE(std::isfinite(v));
  }
  for (size_t i = 0; i < nodes.pids.size(); ++i) EXPECT_TRUE(nodes.alive(i)) << "node " << i << " exited";
  fs::remove_all(dir);
}

// A spec that names a joint the model lacks stops every tool and node that reads it, saying which
// file, field and joint (on stderr: a node that fails while starting has no rosconsole left)
TEST(AnyRobot, ASpecNamingAJointTheModelLacksIsRefusedByNodesAndTools) {
  const fs::path dir = fs::temp_directory_path() / ("rcfd_any_robot_bad_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string ws = RCFD_WORKSPACE_DIR, spec = (dir / "arm.yaml").string();
  std::ofstream(spec) << "name: planar_arm\nmodel: " << ws << "/config/robots/planar_arm.urdf\n"
                      << "actuators: [{joint: shoulder, gear: 15}, {joint: wrist, gear: 3}]\n";
  const std::string want = "robot spec " + spec + ": field 'actuators': joint 'wrist' is not in the model";
  const std::string bin = RCFD_NODE_DIR;
  for (const std::string node : {"sim_node", "transition_recorder"}) {
    const auto r = rcfd_test::run_command(bin + "/" + node + " __name:=bad_" + node + " _robot:=" + spec +
                                          " _output:=" + (dir / "x.bag").string() + " 2>&1");
    EXPECT_NE(r.status, 0) << node;
    EXPECT_NE(r.out.find(want), std::string::npos) << node << ": " << r.out;
  }
  const auto e = rcfd_test::run_command(std::string(RCFD_BIN) + " eval --env " + spec + " --episodes 1 2>&1");
  EXPECT_EQ(WEXITSTATUS(e.status), 2);
  EXPECT_NE(e.out.find(want), std::string::npos) << e.out;
  fs::remove_all(dir);
}

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_any_robot");
  ros::AsyncSpinner spinner(2);
  spinner.start();
  return RUN_ALL_TESTS();
}
