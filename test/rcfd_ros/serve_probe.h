// Shared fixture of the rostests: waits for a condition with a deadline (a time-out fails saying
// what was awaited and what was seen); the serving probe records rcfd/transitions, rcfd/command,
// rcfd/diagnosis and rcfd/episode, publishes joint_states and pauses the simulator.
#pragma once

#include <diagnostic_msgs/DiagnosticArray.h>
#include <gtest/gtest.h>
#include <rcfd_msgs/Diagnosis.h>
#include <rcfd_msgs/EpisodeStats.h>
#include <rcfd_msgs/Transition.h>
#include <ros/master.h>
#include <ros/network.h>
#include <ros/ros.h>
#include <sensor_msgs/JointState.h>
#include <std_msgs/Float64MultiArray.h>
#include <std_srvs/SetBool.h>
#include <unistd.h>
#include <xmlrpcpp/XmlRpcClient.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace rcfd_test {

/// Runs done() under the lock every 5 ms until it is true (returns true) or `seconds` pass.
inline bool wait_for(std::mutex& mu, const std::function<bool()>& done, double seconds) {
  const ros::WallTime end = ros::WallTime::now() + ros::WallDuration(seconds);
  while (ros::WallTime::now() < end) {
    {
      std::lock_guard<std::mutex> l(mu);
      if (done()) return true;
    }
    ros::WallDuration(0.005).sleep();
  }
  return false;
}

/// wait_for as a test assertion: on a time-out it fails saying what it waited for and what
/// `seen()` (called under the lock) reports.
inline ::testing::AssertionResult waited_for(std::mutex& mu, const std::string& what, const std::function<bool()>& done,
                                             const std::function<std::string()>& seen, double seconds) {
  if (wait_for(mu, done, seconds)) return ::testing::AssertionSuccess();
  std::lock_guard<std::mutex> l(mu);
  return ::testing::AssertionFailure() << "waited " << seconds << " s for " << what << "; saw " << seen();
}

/// For what must NOT happen: succeeds when `happened` stays false for `seconds` (a quiet period:
/// when all goes well there is no event to wait for), fails as soon as it turns true, saying what
/// it watched for and what `seen()` reports.
inline ::testing::AssertionResult stays_false(std::mutex& mu, const std::string& what,
                                              const std::function<bool()>& happened,
                                              const std::function<std::string()>& seen, double seconds) {
  if (!wait_for(mu, happened, seconds)) return ::testing::AssertionSuccess();
  std::lock_guard<std::mutex> l(mu);
  return ::testing::AssertionFailure() << what << " within " << seconds << " s; saw " << seen();
}

/// Waits until count() (called under the lock) has not changed for `quiet` seconds: a stream that
/// has stopped, e.g. the last messages of a paused loop arrived. Fails when it still changes after
/// `seconds`, saying what and the last count.
inline ::testing::AssertionResult settled(std::mutex& mu, const std::string& what, const std::function<size_t()>& count,
                                          double quiet, double seconds) {
  size_t last = 0;
  bool counted = false;
  ros::WallTime since;
  const bool ok = wait_for(
      mu,
      [&] {
        const size_t n = count();
        const ros::WallTime now = ros::WallTime::now();
        if (!counted || n != last) {
          counted = true;
          last = n;
          since = now;
        }
        return (now - since).toSec() >= quiet;
      },
      seconds);
  if (ok) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "waited " << seconds << " s for " << what << " to stop for " << quiet
                                       << " s; it still changed (last count " << last << ")";
}

/// Subscribes `topic` and appends every message to `into` under `mu`.
template <typename M>
ros::Subscriber record(ros::NodeHandle& nh, const std::string& topic, uint32_t queue, std::mutex& mu,
                       std::vector<M>& into) {
  return nh.subscribe<M>(topic, queue, [&mu, &into](const typename M::ConstPtr& m) {
    std::lock_guard<std::mutex> l(mu);
    into.push_back(*m);
  });
}

/// Runs a shell command; its exit status (pclose's, -1 when it could not start) and stdout.
struct CommandResult {
  int status;
  std::string out;
};
inline CommandResult run_command(const std::string& cmd) {
  FILE* f = popen(cmd.c_str(), "r");
  if (!f) return {-1, ""};
  std::string out;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, f)) > 0) out.append(buf, n);
  return {pclose(f), out};
}

struct ServeProbe {
  std::mutex mu;
  std::vector<rcfd_msgs::Transition> transitions;
  std::vector<std_msgs::Float64MultiArray> commands;
  std::vector<rcfd_msgs::Diagnosis> diagnoses;
  std::vector<rcfd_msgs::EpisodeStats> episodes;
  ros::NodeHandle nh;
  ros::Subscriber tr, cmd, dg, ep;
  ros::Publisher js;
  ServeProbe() {
    tr = record(nh, "rcfd/transitions", 5000, mu, transitions);
    cmd = record(nh, "rcfd/command", 5000, mu, commands);
    dg = record(nh, "rcfd/diagnosis", 5000, mu, diagnoses);
    ep = record(nh, "rcfd/episode", 100, mu, episodes);
    js = nh.advertise<sensor_msgs::JointState>("joint_states", 10);
  }
  /// waits (up to `seconds`) until done(), called under the lock; a time-out names `what` and the
  /// probe's counts
  ::testing::AssertionResult wait(const std::string& what, const std::function<bool()>& done, double seconds = 20.0) {
    return waited_for(
        mu, what, done, [this] { return seen(); }, seconds);
  }
  /// waits until no transition or diagnosis arrived for `quiet` seconds (commands are not counted:
  /// policy_node's watchdog sends the safe command on while its input has stopped)
  ::testing::AssertionResult settle(double quiet = 0.2, double seconds = 10.0) {
    return settled(
        mu, "rcfd/transitions and rcfd/diagnosis", [this] { return transitions.size() + diagnoses.size(); }, quiet,
        seconds);
  }
  /// what the probe recorded (under the lock)
  std::string seen() const {
    std::string eps;
    for (const auto& e : episodes) eps += (eps.empty() ? "" : ",") + std::to_string(e.episode);
    return std::to_string(transitions.size()) + " transitions, " + std::to_string(commands.size()) + " commands, " +
           std::to_string(diagnoses.size()) + " diagnoses, episodes [" + eps + "]";
  }
};

/// Records policy_node's statuses on /diagnostics into `out` (under p.mu). diagnostic_updater
/// names the status "<node>: policy", after the node (named policy in every launch file), not
/// after a nodelet manager hosting it.
inline ros::Subscriber record_policy_statuses(ServeProbe& p, std::vector<diagnostic_msgs::DiagnosticStatus>& out) {
  return p.nh.subscribe<diagnostic_msgs::DiagnosticArray>("/diagnostics", 100, [&p, &out](const auto& m) {
    std::lock_guard<std::mutex> l(p.mu);
    for (const auto& st : m->status)
      if (st.name == "policy: policy") out.push_back(st);
  });
}

/// A Hopper JointState, stamped half a second ahead, whose rooty velocity is NaN.
inline sensor_msgs::JointState hopper_state_with_nan_velocity() {
  sensor_msgs::JointState js;
  js.header.stamp = ros::Time::now() + ros::Duration(0.5);
  js.name = {"rootx", "rootz", "rooty", "thigh_joint", "leg_joint", "foot_joint"};
  js.position = {0, 1.25, 0, 0, 0, 0};
  js.velocity = {0, 0, std::nan(""), 0, 0, 0};
  js.effort = {0, 0, 0, 0, 0, 0};
  return js;
}

/// The episode returns through ROS equal `rcfd eval` in-process for the same model and seed:
/// takes three consecutive episodes after the first (the first may start with a safe command
/// while the connections come up) and runs the real `rcfd eval` binary for as many episodes.
inline void expect_returns_equal_rcfd_eval(ServeProbe& p, const std::string& rcfd_bin, const std::string& model,
                                           int seed, int max_repaired) {
  size_t first = 0;
  ASSERT_TRUE(p.wait("three consecutive episodes after the first on rcfd/episode", [&] {
    for (size_t i = 0; i + 2 < p.episodes.size(); ++i)
      if (p.episodes[i].episode >= 1 && p.episodes[i + 1].episode == p.episodes[i].episode + 1 &&
          p.episodes[i + 2].episode == p.episodes[i].episode + 2) {
        first = i;
        return true;
      }
    return false;
  }));
  std::vector<rcfd_msgs::EpisodeStats> eps;
  {
    std::lock_guard<std::mutex> l(p.mu);
    eps.assign(p.episodes.begin() + static_cast<long>(first), p.episodes.begin() + static_cast<long>(first) + 3);
  }
  const unsigned k = eps[0].episode;
  const std::string cmd = rcfd_bin + " eval --env hopper --model " + model + " --episodes " + std::to_string(k + 3) +
                          " --seed " + std::to_string(seed) + " --max-repaired " + std::to_string(max_repaired) +
                          " --json 2>/dev/null";
  const CommandResult r = run_command(cmd);
  ASSERT_EQ(r.status, 0) << cmd << "\n" << r.out;
  const std::string& out = r.out;
  std::string last;
  for (size_t a = 0, b; (b = out.find('\n', a)) != std::string::npos; a = b + 1)
    if (out[a] == '{') last = out.substr(a, b - a);
  const auto j = nlohmann::json::parse(last);
  for (unsigned e = 0; e < 3; ++e) {
    EXPECT_DOUBLE_EQ(eps[e].return_value, j["returns"][k + e].get<double>()) << "episode " << k + e;
    EXPECT_EQ(eps[e].length, j["lengths"][k + e].get<unsigned>()) << "episode " << k + e;
  }
}

/// Starts `bin` with `args` (argv[1...]) as a child process; its pid.
inline pid_t spawn_process(const std::string& bin, std::vector<std::string> args) {
  args.insert(args.begin(), bin);
  const pid_t pid = ::fork();
  if (pid == 0) {
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execv(bin.c_str(), argv.data());
    std::perror(("exec " + bin).c_str());
    ::_exit(127);
  }
  return pid;
}

inline bool pause_sim(bool on, const std::string& sim = "/sim") {
  std_srvs::SetBool s;
  s.request.data = on;
  return ros::service::call(sim + "/pause", s) && s.response.success;
}

/// The subscriber nodes that `publisher` (a node name) sends `topic` to now, from its own bus
/// information (the slave API's getBusInfo): a subscriber is listed once the publisher has its
/// connection, so everything published after that reaches it. Empty when the node is unknown.
inline std::vector<std::string> served_subscribers(const std::string& publisher, const std::string& topic) {
  XmlRpc::XmlRpcValue req, res, payload;
  req[0] = ros::this_node::getName();
  req[1] = publisher;
  if (!ros::master::execute("lookupNode", req, res, payload, false)) return {};
  std::string host;
  uint32_t port = 0;
  if (!ros::network::splitURI(static_cast<std::string>(payload), host, port)) return {};
  XmlRpc::XmlRpcClient client(host.c_str(), static_cast<int>(port), "/");
  XmlRpc::XmlRpcValue args, info;
  args[0] = ros::this_node::getName();
  if (!client.execute("getBusInfo", args, info) || info.getType() != XmlRpc::XmlRpcValue::TypeArray ||
      info.size() < 3 || static_cast<int>(info[0]) != 1)
    return {};
  std::vector<std::string> out;
  XmlRpc::XmlRpcValue& links = info[2];
  for (int i = 0; i < links.size(); ++i) {
    XmlRpc::XmlRpcValue& l = links[i];
    if (l.size() >= 5 && static_cast<std::string>(l[2]) == "o" && static_cast<std::string>(l[4]) == topic)
      out.push_back(static_cast<std::string>(l[1]));
  }
  return out;
}

}  // namespace rcfd_test
