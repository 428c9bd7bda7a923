// ros_bench: the ROS-side speed benchmarks of the node suite (run by bench/ros.sh with a roscore).
//   ros_bench echo                       bare roscpp JointState -> Float64MultiArray answerer (the baseline)
//   ros_bench rtt N                      N ping-pongs against whatever answers joint_states on
//                                        rcfd/command: round-trip p50/p99 (and compute time from
//                                        rcfd/diagnosis when policy_node answers)
//   ros_bench flood HZ SECONDS           JointState at HZ for SECONDS; counts rcfd/diagnosis (one
//                                        per processed state: dropped = sent - diagnosed) and rcfd/command
//                                        and the latencies per processed state: policy_node's
//                                        callback-to-publish time and the state's age on arrival of
//                                        its diagnosis (p50, p99, max)
//   ros_bench lockstep SECONDS           steps/s of a running lockstep sim/policy loop (from rcfd/episode)
//   ros_bench listen                     a second subscriber on joint_states, rcfd/command,
//                                        rcfd/diagnosis and /diagnostics until SIGINT (counts)
// Each prints one JSON line last.
#include <diagnostic_msgs/DiagnosticArray.h>
#include <rcfd_core/env/env.h>
#include <rcfd_msgs/Diagnosis.h>
#include <rcfd_msgs/EpisodeStats.h>
#include <rcfd_msgs/Transition.h>
#include <ros/callback_queue.h>
#include <ros/ros.h>
#include <sensor_msgs/JointState.h>
#include <std_msgs/Float64MultiArray.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <mutex>
#include <numeric>
#include <string>
#include <thread>
#include <vector>

#include "rcfd_ros/joint_state_map.h"

namespace {

std::vector<sensor_msgs::JointState> hopper_states(int n) {
  rcfd::MujocoEnv env("hopper");
  rcfd::VecD o = env.reset(0), o2(env.obs_dim()), a = rcfd::VecD::Zero(env.act_dim());
  const rcfd_ros::JointStateMap map(env);
  std::vector<sensor_msgs::JointState> out;
  for (int i = 0; i < n; ++i) {
    out.push_back(map.state(env, rcfd::VecD::Zero(env.act_dim())));  // effort 0
    for (int k = 0; k < a.size(); ++k) a(k) = 0.3 * std::sin(0.1 * i + k);
    if (env.step(a, o2).terminated) env.reset(static_cast<uint64_t>(i));
  }
  return out;
}

double pct(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(p * static_cast<double>(v.size() - 1))];
}

int echo() {
  ros::NodeHandle nh;
  ros::Publisher pub = nh.advertise<std_msgs::Float64MultiArray>("rcfd/command", 10);
  std_msgs::Float64MultiArray cmd;
  cmd.data.assign(3, 0.0);
  ros::Subscriber sub = nh.subscribe<sensor_msgs::JointState>(
      "joint_states", 10,
      [&](const sensor_msgs::JointState::ConstPtr& m) {
        for (size_t i = 0; i < 3 && i < m->position.size(); ++i) cmd.data[i] = m->position[i];
        pub.publish(cmd);
      },
      ros::VoidConstPtr(), ros::TransportHints().tcpNoDelay());
  ros::spin();
  return 0;
}

int rtt(int n) {
  // one thread: publish, then serve the callback queue until the answer is in (no thread handoff
  // on this side, so the round trip is the answerer's and the transport's)
  ros::NodeHandle nh;
  uint64_t answers = 0;
  std::vector<double> compute;
  ros::Publisher pub = nh.advertise<sensor_msgs::JointState>("joint_states", 10);
  ros::Subscriber sub = nh.subscribe<std_msgs::Float64MultiArray>(
      "rcfd/command", 10, [&](const std_msgs::Float64MultiArray::ConstPtr&) { ++answers; }, ros::VoidConstPtr(),
      ros::TransportHints().tcpNoDelay());
  ros::Subscriber dsub = nh.subscribe<rcfd_msgs::Diagnosis>(
      "rcfd/diagnosis", 1000, [&](const rcfd_msgs::Diagnosis::ConstPtr& d) { compute.push_back(d->compute_time_us); },
      ros::VoidConstPtr(), ros::TransportHints().tcpNoDelay());
  ros::CallbackQueue* q = ros::getGlobalCallbackQueue();
  while (pub.getNumSubscribers() == 0 || sub.getNumPublishers() == 0) q->callAvailable(ros::WallDuration(0.01));
  for (const auto t_end = ros::WallTime::now() + ros::WallDuration(0.5); ros::WallTime::now() < t_end;)
    q->callAvailable(ros::WallDuration(0.01));
  const auto states = hopper_states(1000);
  std::vector<double> us;
  int lost = 0;
  for (int i = 0; i < n + 200; ++i) {
    auto js = states[static_cast<size_t>(i) % states.size()];
    js.header.stamp = ros::Time::now();
    const uint64_t before = answers;
    const auto t0 = std::chrono::steady_clock::now();
    pub.publish(js);
    while (answers == before && std::chrono::steady_clock::now() - t0 < std::chrono::milliseconds(200))
      q->callAvailable(ros::WallDuration(0.0002));
    if (answers == before) {
      ++lost;
      continue;
    }
    const double dt = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
    if (i >= 200) us.push_back(dt);  // 200 warm-up round trips
  }
  for (const auto t_end = ros::WallTime::now() + ros::WallDuration(0.2); ros::WallTime::now() < t_end;)
    q->callAvailable(ros::WallDuration(0.01));
  const double sum = std::accumulate(us.begin(), us.end(), 0.0);
  std::printf(
      "{\"mode\":\"rtt\",\"round_trips\":%zu,\"lost\":%d,\"p50_us\":%.1f,\"p99_us\":%.1f,\"mean_us\":%.1f,"
      "\"per_second\":%.0f,\"compute_p50_us\":%.1f,\"compute_p99_us\":%.1f}\n",
      us.size(), lost, pct(us, 0.5), pct(us, 0.99), us.empty() ? 0.0 : sum / static_cast<double>(us.size()),
      us.empty() ? 0.0 : 1e6 * static_cast<double>(us.size()) / sum, pct(compute, 0.5), pct(compute, 0.99));
  return 0;
}

int flood(double hz, double seconds) {
  ros::NodeHandle nh;
  std::atomic<uint64_t> answered{0}, diagnosed{0};
  ros::Publisher pub = nh.advertise<sensor_msgs::JointState>("joint_states", 1000);
  ros::Subscriber csub = nh.subscribe<std_msgs::Float64MultiArray>(
      "rcfd/command", 10000, [&](const std_msgs::Float64MultiArray::ConstPtr&) { ++answered; }, ros::VoidConstPtr(),
      ros::TransportHints().tcpNoDelay());
  // per processed state: policy_node's callback-to-publish time, and the state's age when its
  // diagnosis arrives here (publish -> policy_node -> back: two loopback hops)
  std::mutex mu;
  std::vector<double> compute, age;
  bool measuring = false;
  ros::Subscriber dsub = nh.subscribe<rcfd_msgs::Diagnosis>(
      "rcfd/diagnosis", 10000,
      [&](const rcfd_msgs::Diagnosis::ConstPtr& d) {
        ++diagnosed;
        const double a = (ros::WallTime::now().toSec() - d->header.stamp.toSec()) * 1e6;
        std::lock_guard<std::mutex> l(mu);
        if (!measuring) return;
        compute.push_back(d->compute_time_us);
        age.push_back(a);
      },
      ros::VoidConstPtr(), ros::TransportHints().tcpNoDelay());
  ros::AsyncSpinner spinner(1);
  spinner.start();
  while (pub.getNumSubscribers() == 0 || csub.getNumPublishers() == 0 || dsub.getNumPublishers() == 0)
    ros::WallDuration(0.01).sleep();
  ros::WallDuration(0.5).sleep();
  {
    std::lock_guard<std::mutex> l(mu);
    measuring = true;
  }
  const uint64_t base = answered, dbase = diagnosed;
  const auto states = hopper_states(1000);
  const auto period = std::chrono::nanoseconds(static_cast<int64_t>(1e9 / hz));
  const auto start = std::chrono::steady_clock::now();
  uint64_t sent = 0;
  std::vector<double> late;
  while (std::chrono::steady_clock::now() - start < std::chrono::duration<double>(seconds)) {
    const auto due = start + period * static_cast<int64_t>(sent);
    std::this_thread::sleep_until(due);
    late.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - due).count());
    auto js = states[sent % states.size()];
    js.header.stamp = ros::Time::now();
    pub.publish(js);
    ++sent;
  }
  ros::WallDuration(0.3).sleep();  // the last answers (before policy_node's 0.5 s watchdog adds safe commands)
  const uint64_t got = answered - base, dgot = diagnosed - dbase;
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() - 0.3;
  std::lock_guard<std::mutex> l(mu);
  measuring = false;
  auto max_of = [](const std::vector<double>& v) { return v.empty() ? 0.0 : *std::max_element(v.begin(), v.end()); };
  std::printf(
      "{\"mode\":\"flood\",\"hz\":%.0f,\"seconds\":%.1f,\"sent\":%llu,\"answered\":%llu,\"diagnosed\":%llu,\"dropped\":"
      "%lld,\"achieved_hz\":%.1f,\"send_late_p99_us\":%.1f,\"compute_p50_us\":%.1f,\"compute_p99_us\":%.1f,"
      "\"compute_max_us\":%.1f,\"age_p50_us\":%.1f,\"age_p99_us\":%.1f,\"age_max_us\":%.1f}\n",
      hz, seconds, static_cast<unsigned long long>(sent), static_cast<unsigned long long>(got),
      static_cast<unsigned long long>(dgot), static_cast<long long>(sent) - static_cast<long long>(dgot),
      static_cast<double>(sent) / wall, pct(late, 0.99), pct(compute, 0.5), pct(compute, 0.99), max_of(compute),
      pct(age, 0.5), pct(age, 0.99), max_of(age));
  return 0;
}

// a second subscriber on every topic of the serving loop, counting what it receives until SIGINT
int listen() {
  ros::NodeHandle nh;
  std::atomic<uint64_t> states{0}, commands{0}, diagnoses{0}, diagnostics{0};
  ros::Subscriber a = nh.subscribe<sensor_msgs::JointState>(
      "joint_states", 10000, [&](const sensor_msgs::JointState::ConstPtr&) { ++states; });
  ros::Subscriber b = nh.subscribe<std_msgs::Float64MultiArray>(
      "rcfd/command", 10000, [&](const std_msgs::Float64MultiArray::ConstPtr&) { ++commands; });
  ros::Subscriber c = nh.subscribe<rcfd_msgs::Diagnosis>("rcfd/diagnosis", 10000,
                                                         [&](const rcfd_msgs::Diagnosis::ConstPtr&) { ++diagnoses; });
  ros::Subscriber d = nh.subscribe<diagnostic_msgs::DiagnosticArray>(
      "/diagnostics", 1000, [&](const diagnostic_msgs::DiagnosticArray::ConstPtr&) { ++diagnostics; });
  ros::spin();
  std::printf("{\"mode\":\"listen\",\"joint_states\":%llu,\"commands\":%llu,\"diagnoses\":%llu,\"diagnostics\":%llu}\n",
              static_cast<unsigned long long>(states.load()), static_cast<unsigned long long>(commands.load()),
              static_cast<unsigned long long>(diagnoses.load()), static_cast<unsigned long long>(diagnostics.load()));
  return 0;
}

int lockstep(double seconds) {
  // counts steps from rcfd/episode lengths (a transitions subscriber would cost the loop itself)
  ros::NodeHandle nh;
  std::mutex mu;
  std::vector<std::pair<std::chrono::steady_clock::time_point, uint32_t>> ends;
  ros::Subscriber sub =
      nh.subscribe<rcfd_msgs::EpisodeStats>("rcfd/episode", 10000, [&](const rcfd_msgs::EpisodeStats::ConstPtr& m) {
        std::lock_guard<std::mutex> l(mu);
        ends.emplace_back(std::chrono::steady_clock::now(), m->length);
      });
  ros::AsyncSpinner spinner(1);
  spinner.start();
  while (sub.getNumPublishers() == 0) ros::WallDuration(0.01).sleep();
  ros::WallDuration(1.0 + seconds).sleep();
  std::lock_guard<std::mutex> l(mu);
  // steps between the first and the last episode end after the warm-up second
  size_t a = 0;
  while (a < ends.size() && ends[a].first - ends.front().first < std::chrono::seconds(1)) ++a;
  uint64_t steps = 0;
  for (size_t i = a + 1; i < ends.size(); ++i) steps += ends[i].second;
  const double wall =
      ends.size() > a + 1 ? std::chrono::duration<double>(ends.back().first - ends[a].first).count() : 0.0;
  std::printf("{\"mode\":\"lockstep\",\"seconds\":%.1f,\"steps\":%llu,\"episodes\":%zu,\"steps_per_second\":%.0f}\n",
              wall, static_cast<unsigned long long>(steps), ends.size() > a ? ends.size() - a - 1 : 0,
              wall > 0 ? static_cast<double>(steps) / wall : 0.0);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  ros::init(argc, argv, "ros_bench", ros::init_options::AnonymousName);
  const std::string mode = argc > 1 ? argv[1] : "";
  if (mode == "echo") return echo();
  if (mode == "rtt" && argc == 3) return rtt(std::stoi(argv[2]));
  if (mode == "flood" && argc == 4) return flood(std::stod(argv[2]), std::stod(argv[3]));
  if (mode == "lockstep" && argc == 3) return lockstep(std::stod(argv[2]));
  if (mode == "listen") return listen();
  std::fprintf(stderr, "usage: ros_bench echo | rtt N | flood HZ SECONDS | lockstep SECONDS | listen\n");
  return 2;
}
