// Nodes under restarts and signals, each a process of its own.
// Every node stops cleanly on SIGINT and on SIGTERM (what roslaunch, `kill`, systemd and docker
// send): exit status 0 within a second (or within three times what a bare roscpp node beside
// them takes, on a machine so loaded that this is longer), and transition_recorder's bag closed,
// indexed and readable with every transition it recorded. The nodes run as processes of their own beside a
// live chain: sim_node (realtime) -> fault_injector_node -> policy_node, with episode_monitor and
// transition_recorder listening. Restarts: policy_node through a restart of sim_node (lockstep)
// and a late start; sim_node (realtime) through a restart of policy_node.
#include <diagnostic_msgs/DiagnosticArray.h>
#include <gtest/gtest.h>
#include <ros/ros.h>
#include <sensor_msgs/JointState.h>
#include <signal.h>
#include <std_msgs/Float64MultiArray.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <functional>
#include <map>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "rcfd_ros/bag_io.h"
#include "serve_probe.h"

namespace {

struct Child {
  std::string name;
  pid_t pid = -1;
};

Child spawn(const std::string& bin, const std::string& name, std::vector<std::string> args) {
  args.insert(args.begin(), "__name:=" + name);
  return Child{name, rcfd_test::spawn_process(bin, std::move(args))};
}

// whatever happens to a test, no node it started outlives it: SIGKILL to each child still running
struct Reaper {
  std::function<std::vector<Child>()> children;
  ~Reaper() {
    for (const auto& c : children())
      if (c.pid > 0 && ::waitpid(c.pid, nullptr, WNOHANG) == 0) {
        ::kill(c.pid, SIGKILL);
        ::waitpid(c.pid, nullptr, 0);
      }
  }
};

// waits for a condition, up to `limit`; false when it never held
template <class F>
bool wait_for(F&& ok, std::chrono::seconds limit) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < end) {
    if (ok()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return ok();
}

// `prefix`: a node whose name starts with `name` (an anonymous one)
bool registered(const std::string& name, bool prefix = false) {
  std::vector<std::string> nodes;
  if (!ros::master::getNodes(nodes)) return false;
  for (const auto& n : nodes)
    if (n == "/" + name || (prefix && n.rfind("/" + name, 0) == 0)) return true;
  return false;
}

// signals `pid` and waits up to `limit` for it to exit: seconds taken (negative: still running,
// then killed), the wait status in `status`
double stop_and_time(pid_t pid, int signal, int& status, std::chrono::seconds limit) {
  const auto t0 = std::chrono::steady_clock::now();
  if (::kill(pid, signal) != 0) return -1;
  const bool exited = wait_for([&] { return ::waitpid(pid, &status, WNOHANG) == pid; }, limit);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (exited) return s;
  ::kill(pid, SIGKILL);
  ::waitpid(pid, &status, 0);
  return -1;
}

}  // namespace

TEST(NodeSignals, EveryNodeExitsCleanlyWithinASecondAndTheRecorderKeepsItsBag) {
  ros::param::set("/use_sim_time", false);
  const std::string dir = ::testing::TempDir();
  const std::string bag = dir + "/signals_recorder_" + std::to_string(::getpid()) + ".bag";
  const std::string summary = dir + "/signals_monitor_" + std::to_string(::getpid()) + ".json";
  std::remove(bag.c_str());
  {  // diagnosis_markers draws on the robot's URDF
    std::ifstream urdf(RCFD_HOPPER_URDF);
    std::stringstream text;
    text << urdf.rdbuf();
    ASSERT_FALSE(text.str().empty()) << RCFD_HOPPER_URDF;
    ros::param::set("/sig/robot_description", text.str());
  }
  // which signal each node gets: both kinds over the set, SIGTERM for the recorder (the one that
  // must save a file on its way out)
  struct Plan {
    Child child;
    int signal;
  };
  std::vector<Plan> plan;
  const Reaper reaper{[&] {
    std::vector<Child> c;
    for (const auto& p : plan) c.push_back(p.child);
    return c;
  }};
  plan = {
      {spawn(RCFD_SIM_NODE, "sig_sim", {"_robot:=hopper", "_mode:=realtime", "_seed:=2", "joint_states:=sig/raw"}),
       SIGINT},
      {spawn(
           RCFD_FAULT_NODE, "sig_faults",
           {"_kind:=random", "_rate:=0.2", "_magnitude:=1.0", "joint_states_in:=sig/raw", "joint_states:=sig/states"}),
       SIGTERM},
      {spawn(RCFD_POLICY_NODE, "sig_policy", {"_model:=" RCFD_TEST_POLICY, "joint_states:=sig/states"}), SIGTERM},
      {spawn(RCFD_MONITOR_NODE, "sig_monitor", {"_robot:=hopper", "_output:=" + summary, "joint_states:=sig/raw"}),
       SIGINT},
      {spawn(RCFD_RECORDER_NODE, "sig_recorder", {"_robot:=hopper", "_output:=" + bag, "joint_states:=sig/raw"}),
       SIGTERM},
      {spawn(RCFD_MARKERS_NODE, "sig_markers",
             {"_robot:=hopper", "robot_description:=/sig/robot_description", "joint_states_truth:=sig/raw"}),
       SIGINT},
  };
  // the baseline: per node a bare roscpp node (four subscriptions, no work) stopped with SIGINT at
  // the same moment, whose exit shows what the machine's load and the master cost any node then
  std::vector<Child> bare;
  for (size_t i = 0; i < plan.size(); ++i)
    bare.push_back(spawn(RCFD_BARE_NODE, "sig_bare" + std::to_string(i), {"listen", "joint_states:=sig/raw"}));
  const Reaper bare_reaper{[&] { return bare; }};
  for (const auto& p : plan)
    ASSERT_TRUE(wait_for([&] { return registered(p.child.name); }, std::chrono::seconds(60)))
        << p.child.name << " never registered with the master";
  for (const auto& b : bare)
    ASSERT_TRUE(wait_for([&] { return registered(b.name, true); }, std::chrono::seconds(60)))
        << "the bare roscpp node " << b.name << " never registered with the master";

  // the chain runs: states reach the policy's input, commands come back
  ros::NodeHandle nh;
  std::atomic<int> states{0};
  ros::Subscriber sub = nh.subscribe<sensor_msgs::JointState>(
      "sig/states", 100, [&](const sensor_msgs::JointState::ConstPtr&) { ++states; });
  ros::AsyncSpinner spinner(1);
  spinner.start();
  ASSERT_TRUE(wait_for([&] { return states.load() >= 200; }, std::chrono::seconds(60)))
      << "waited for 200 states on sig/states, saw " << states.load();

  for (size_t i = 0; i < plan.size(); ++i) {
    auto& p = plan[i];
    int early = 0;
    if (::waitpid(p.child.pid, &early, WNOHANG) == p.child.pid) {
      p.child.pid = -1;
      ADD_FAILURE() << p.child.name << " exited before the signal, with " << (WIFEXITED(early) ? "status " : "signal ")
                    << (WIFEXITED(early) ? WEXITSTATUS(early) : WTERMSIG(early));
      continue;
    }
    // the node and its bare twin signalled together, each timed until it exits (up to 11 s, to
    // tell a slow exit from a hang in the failure)
    int status = 0, bare_status = 0;
    double bare_s = -1;
    std::thread twin([&] { bare_s = stop_and_time(bare[i].pid, SIGINT, bare_status, std::chrono::seconds(11)); });
    const double s = stop_and_time(p.child.pid, p.signal, status, std::chrono::seconds(11));
    twin.join();
    p.child.pid = -1;
    bare[i].pid = -1;
    if (s < 0) {
      ADD_FAILURE() << p.child.name << " still running 11 s after " << (p.signal == SIGINT ? "SIGINT" : "SIGTERM");
      continue;
    }
    ASSERT_GE(bare_s, 0) << "the bare roscpp node still ran 11 s after SIGINT";
    std::printf("[signals] %s exited %.3f s after %s, a bare roscpp node beside it %.3f s after SIGINT\n",
                p.child.name.c_str(), s, p.signal == SIGINT ? "SIGINT" : "SIGTERM", bare_s);
    // the goal is a second; on a machine so loaded that the bare node itself takes long, three
    // times what it took (0.1-0.3 s measured on an idle machine)
    const double bound = std::max(1.0, 3.0 * bare_s);
    EXPECT_LE(s, bound) << p.child.name << " took " << s << " s to exit after "
                        << (p.signal == SIGINT ? "SIGINT" : "SIGTERM") << "; the bare roscpp node beside it took "
                        << bare_s << " s";
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0)
        << p.child.name << " ended with " << (WIFEXITED(status) ? "status " : "signal ")
        << (WIFEXITED(status) ? WEXITSTATUS(status) : WTERMSIG(status));
  }

  // the recorder's bag: closed, indexed, every transition readable
  rcfd_ros::BagReport report;
  rcfd::Dataset d;
  ASSERT_NO_THROW(d = rcfd_ros::read_transition_bag(bag, &report)) << bag;
  EXPECT_TRUE(report.ok());
  EXPECT_GT(d.size(), 50) << "transitions in the recorder's bag";
  std::remove(bag.c_str());
  std::remove(summary.c_str());
}

// policy_node keeps serving through a restart of sim_node in lockstep with simulated time: while
// the simulator is gone it sends the safe command; the new simulator's /clock starts again from
// its beginning, and policy_node takes that as a new time base (not as states out of order), so
// the new simulator steps again at once
TEST(NodeRestarts, PolicyNodeServesARestartedSimulator) {
  ros::param::set("/use_sim_time", true);
  std::vector<Child> kids;
  const Reaper reaper{[&] { return kids; }};
  ros::NodeHandle nh;
  std::mutex mu;
  ros::Time last_stamp;
  int fresh_states = 0, safe_commands = 0;
  ros::Subscriber js =
      nh.subscribe<sensor_msgs::JointState>("rs/states", 1000, [&](const sensor_msgs::JointState::ConstPtr& m) {
        std::lock_guard<std::mutex> lock(mu);
        if (m->header.stamp != last_stamp) ++fresh_states;
        last_stamp = m->header.stamp;
      });
  ros::Subscriber cmd = nh.subscribe<std_msgs::Float64MultiArray>("rs/command", 1000,
                                                                  [&](const std_msgs::Float64MultiArray::ConstPtr& m) {
                                                                    bool zero = !m->data.empty();
                                                                    for (double v : m->data) zero = zero && v == 0.0;
                                                                    std::lock_guard<std::mutex> lock(mu);
                                                                    if (zero) ++safe_commands;
                                                                  });
  ros::AsyncSpinner spinner(1);
  spinner.start();
  auto count = [&](int& what) {
    std::lock_guard<std::mutex> lock(mu);
    return what;
  };
  const std::vector<std::string> sim_args = {
      "_robot:=hopper",          "_mode:=lockstep",         "_seed:=5",
      "_republish_period:=0.05", "joint_states:=rs/states", "rcfd/command:=rs/command"};
  kids.push_back(spawn(RCFD_POLICY_NODE, "rs_policy",
                       {"_model:=" RCFD_TEST_POLICY, "joint_states:=rs/states", "rcfd/command:=rs/command"}));
  kids.push_back(spawn(RCFD_SIM_NODE, "rs_sim", sim_args));
  for (const auto& c : kids)
    ASSERT_TRUE(wait_for([&] { return registered(c.name); }, std::chrono::seconds(60)))
        << c.name << " never registered";
  ASSERT_TRUE(wait_for([&] { return count(fresh_states) >= 200; }, std::chrono::seconds(60)))
      << "waited for 200 states of the first simulator, saw " << count(fresh_states);

  // the simulator goes away: the policy falls back to the safe command
  int status = 0;
  ASSERT_GE(stop_and_time(kids[1].pid, SIGTERM, status, std::chrono::seconds(10)), 0)
      << "waited 10 s for " << kids[1].name << " to exit after SIGTERM; it still ran";
  kids[1].pid = -1;
  const int safe_before = count(safe_commands);
  EXPECT_TRUE(wait_for([&] { return count(safe_commands) > safe_before; }, std::chrono::seconds(5)))
      << "no safe command within 5 s of the simulator's exit";

  // a new simulator, whose clock starts again: the policy serves it
  const int before = count(fresh_states);
  kids.push_back(spawn(RCFD_SIM_NODE, "rs_sim", sim_args));
  ASSERT_TRUE(wait_for([&] { return registered("rs_sim"); }, std::chrono::seconds(60)))
      << "waited 60 s for the restarted rs_sim to register with the master";
  const auto t0 = std::chrono::steady_clock::now();
  const bool resumed = wait_for([&] { return count(fresh_states) >= before + 100; }, std::chrono::seconds(30));
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_TRUE(resumed) << "the restarted simulator stepped " << count(fresh_states) - before
                       << " times in 30 s: policy_node did not answer its states";
  std::printf("[restart] 100 steps of the restarted simulator %.3f s after it registered\n", s);
  EXPECT_LE(s, 10.0);
  EXPECT_EQ(::waitpid(kids[0].pid, nullptr, WNOHANG), 0) << "policy_node did not survive the restart";
}

// policy_node started long after a lockstep sim_node (a loaded machine, a model slow to load): the
// simulator's first state, republished with its stamp until answered, is stale by then; the node
// answers it with the safe command, so the simulator steps and serving starts (before, neither
// moved: the state was dropped, and the watchdog is armed only by a valid state)
TEST(NodeRestarts, PolicyNodeStartedLateServesALockstepSimulator) {
  ros::param::set("/use_sim_time", false);
  std::vector<Child> kids;
  const Reaper reaper{[&] { return kids; }};
  ros::NodeHandle nh;
  std::mutex mu;
  ros::Time last_stamp;
  int fresh_states = 0;
  ros::Subscriber js =
      nh.subscribe<sensor_msgs::JointState>("late/states", 1000, [&](const sensor_msgs::JointState::ConstPtr& m) {
        std::lock_guard<std::mutex> lock(mu);
        if (m->header.stamp != last_stamp) ++fresh_states;
        last_stamp = m->header.stamp;
      });
  ros::AsyncSpinner spinner(1);
  spinner.start();
  auto fresh = [&] {
    std::lock_guard<std::mutex> lock(mu);
    return fresh_states;
  };
  kids.push_back(
      spawn(RCFD_SIM_NODE, "late_sim",
            {"_robot:=hopper", "_mode:=lockstep", "joint_states:=late/states", "rcfd/command:=late/command"}));
  ASSERT_TRUE(wait_for([&] { return fresh() >= 1; }, std::chrono::seconds(60))) << "the simulator's first state";
  // later than ~max_stamp_age (1 s) after that state: the point of the test
  std::this_thread::sleep_for(std::chrono::milliseconds(2500));
  EXPECT_EQ(fresh(), 1) << "a lockstep simulator steps only when answered";
  kids.push_back(spawn(RCFD_POLICY_NODE, "late_policy",
                       {"_model:=" RCFD_TEST_POLICY, "joint_states:=late/states", "rcfd/command:=late/command"}));
  EXPECT_TRUE(wait_for([&] { return fresh() >= 101; }, std::chrono::seconds(60)))
      << "the simulator stepped " << fresh() - 1 << " times after policy_node started late";
}

// sim_node in realtime mode keeps stepping through a restart of policy_node: while no command
// comes it holds the last one (the effort it publishes stays that command's), counts the gap in
// its diagnostics, and follows the restarted policy's commands at once
TEST(NodeRestarts, RealtimeSimulatorHoldsTheLastCommandThroughAPolicyNodeRestart) {
  ros::param::set("/use_sim_time", false);
  std::vector<Child> kids;
  const Reaper reaper{[&] { return kids; }};
  ros::NodeHandle nh;
  std::mutex mu;
  int states = 0, commands = 0;
  std::vector<double> effort;  // of the latest state
  std::vector<std::vector<double>> gap_efforts;
  bool in_gap = false;
  std::map<std::string, std::string> diag;  // the simulator's latest diagnostics
  ros::Subscriber js =
      nh.subscribe<sensor_msgs::JointState>("rt/states", 1000, [&](const sensor_msgs::JointState::ConstPtr& m) {
        std::lock_guard<std::mutex> lock(mu);
        ++states;
        effort = m->effort;
        if (in_gap) gap_efforts.push_back(m->effort);
      });
  ros::Subscriber cmd =
      nh.subscribe<std_msgs::Float64MultiArray>("rt/command", 1000, [&](const std_msgs::Float64MultiArray::ConstPtr&) {
        std::lock_guard<std::mutex> lock(mu);
        ++commands;
      });
  ros::Subscriber dg = nh.subscribe<diagnostic_msgs::DiagnosticArray>(
      "/diagnostics", 100, [&](const diagnostic_msgs::DiagnosticArray::ConstPtr& m) {
        for (const auto& st : m->status) {
          if (st.name.find("rt_sim") == std::string::npos) continue;
          std::lock_guard<std::mutex> lock(mu);
          for (const auto& kv : st.values) diag[kv.key] = kv.value;
        }
      });
  ros::AsyncSpinner spinner(2);
  spinner.start();
  auto count = [&](const int& what) {
    std::lock_guard<std::mutex> lock(mu);
    return what;
  };
  auto diag_value = [&](const std::string& key) {
    std::lock_guard<std::mutex> lock(mu);
    const auto it = diag.find(key);
    return it == diag.end() ? -1.0 : std::stod(it->second);
  };
  const std::vector<std::string> policy_args = {"_model:=" RCFD_TEST_POLICY, "joint_states:=rt/states",
                                                "rcfd/command:=rt/command"};
  kids.push_back(
      spawn(RCFD_SIM_NODE, "rt_sim",
            {"_robot:=hopper", "_mode:=realtime", "_seed:=7", "joint_states:=rt/states", "rcfd/command:=rt/command"}));
  kids.push_back(spawn(RCFD_POLICY_NODE, "rt_policy", policy_args));
  for (const auto& c : kids)
    ASSERT_TRUE(wait_for([&] { return registered(c.name); }, std::chrono::seconds(60)))
        << c.name << " never registered";
  ASSERT_TRUE(wait_for([&] { return count(commands) >= 200; }, std::chrono::seconds(60)))
      << "waited for 200 commands of the first policy_node, saw " << count(commands);

  // policy_node goes away
  int status = 0;
  ASSERT_GE(stop_and_time(kids[1].pid, SIGTERM, status, std::chrono::seconds(10)), 0)
      << "waited 10 s for " << kids[1].name << " to exit after SIGTERM; it still ran";
  kids[1].pid = -1;
  // a command still in flight may land: start watching once none came for 50 ms
  int last = count(commands);
  ASSERT_TRUE(wait_for(
      [&] {
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
        const int now = count(commands);
        const bool quiet = now == last;
        last = now;
        return quiet;
      },
      std::chrono::seconds(5)))
      << "commands kept coming after policy_node exited";
  std::vector<double> held;  // the effort of the last command, applied in the last state before the gap
  {
    std::lock_guard<std::mutex> lock(mu);
    gap_efforts.clear();
    in_gap = true;
    held = effort;
  }
  ASSERT_FALSE(held.empty());
  EXPECT_TRUE(std::any_of(held.begin(), held.end(), [](double e) { return e != 0.0; }))
      << "the last command before the gap was all zeros: the test could not tell holding from zeroing";
  const int states_at_exit = count(states);
  const auto gap_start = std::chrono::steady_clock::now();
  // the simulator steps on its own clock meanwhile: 2 s at 125 Hz is 250 states (half of them
  // asked for on a loaded machine)
  EXPECT_TRUE(wait_for([&] { return count(states) >= states_at_exit + 125; }, std::chrono::seconds(10)))
      << "the simulator published " << count(states) - states_at_exit << " states in 10 s without a policy";
  std::this_thread::sleep_for(std::chrono::milliseconds(2000) - std::chrono::duration_cast<std::chrono::milliseconds>(
                                                                    std::chrono::steady_clock::now() - gap_start));
  {
    std::lock_guard<std::mutex> lock(mu);
    in_gap = false;
    ASSERT_GE(gap_efforts.size(), 2U);
    // the held command: every state of the gap reports the effort of the last command
    for (size_t i = 0; i < gap_efforts.size(); ++i)
      ASSERT_EQ(gap_efforts[i], held) << "state " << i << " of the gap applied another effort than the last command's";
  }
  EXPECT_TRUE(wait_for([&] { return diag_value("current command gap (s)") >= 1.0; }, std::chrono::seconds(10)))
      << "the simulator's diagnostics never showed the gap: current command gap (s) = "
      << diag_value("current command gap (s)");
  EXPECT_EQ(count(commands), last) << "commands without a policy_node";

  // a new policy_node: the simulator follows its commands
  const int commands_before = count(commands);
  kids.push_back(spawn(RCFD_POLICY_NODE, "rt_policy", policy_args));
  ASSERT_TRUE(wait_for([&] { return registered("rt_policy"); }, std::chrono::seconds(60)))
      << "waited 60 s for the restarted rt_policy to register with the master";
  const auto t0 = std::chrono::steady_clock::now();
  const bool resumed = wait_for([&] { return count(commands) >= commands_before + 100; }, std::chrono::seconds(30));
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_TRUE(resumed) << "the restarted policy_node sent " << count(commands) - commands_before << " commands in 30 s";
  std::printf("[restart] 100 commands of the restarted policy_node %.3f s after it registered\n", s);
  EXPECT_TRUE(wait_for([&] { return diag_value("current command gap (s)") == 0.0; }, std::chrono::seconds(10)))
      << "the simulator still counts a gap: " << diag_value("current command gap (s)") << " s";
  EXPECT_GE(diag_value("longest command gap (s)"), 1.5) << "the gap of the restart";
  EXPECT_GE(diag_value("command gaps"), 1.0);
  {
    std::lock_guard<std::mutex> lock(mu);
    EXPECT_NE(effort, gap_efforts.empty() ? std::vector<double>{} : gap_efforts.back())
        << "the simulator still applies the held command";
  }
  EXPECT_EQ(::waitpid(kids[0].pid, nullptr, WNOHANG), 0) << "sim_node did not survive the restart";
}

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_node_signals");
  return RUN_ALL_TESTS();
}
