// rostest: fault_injector_node. The fault logic for every kind (exact values, schedules,
// reproducibility by seed, ground truth), episode_monitor's scoring against that ground truth and
// the clean states (known answers), then the node through a real roscore.
#include <gtest/gtest.h>

#include <cmath>
#include <mutex>
#include <vector>

#include "rcfd_ros/episode_monitor.h"
#include "rcfd_ros/fault_injector.h"
#include "serve_probe.h"

using rcfd_ros::FaultInjector;
using rcfd_ros::FaultParams;

namespace {
sensor_msgs::JointState state(double t, double x) {
  sensor_msgs::JointState js;
  js.header.stamp = ros::Time(100.0 + t);
  js.name = {"rootz", "thigh_joint"};
  js.position = {1.0 + x, -0.5 + x};
  js.velocity = {0.1 + x, 0.2 + x};
  js.effort = {0, 0};
  return js;
}

FaultParams params(const std::string& kind, double magnitude = 1.0) {
  FaultParams p;
  p.kind = kind;
  p.channels = {"thigh_joint/velocity"};
  p.magnitude = magnitude;
  return p;
}
}  // namespace

TEST(FaultLogic, BiasStuckDropoutActOnTheNamedChannelOnly) {
  FaultInjector bias(params("bias", 2.0)), stuck(params("stuck")), drop(params("dropout"));
  for (int k = 0; k < 5; ++k) {
    auto a = state(0.01 * k, 0.1 * k), b = a, c = a;
    const auto fa = bias.apply(a), fb = stuck.apply(b), fc = drop.apply(c);
    EXPECT_DOUBLE_EQ(a.velocity[1], 0.2 + 0.1 * k + 2.0);
    EXPECT_DOUBLE_EQ(b.velocity[1], 0.2);  // held at the onset
    EXPECT_TRUE(std::isnan(c.velocity[1]));
    for (const auto* m : {&a, &b, &c}) {
      EXPECT_DOUBLE_EQ(m->position[1], -0.5 + 0.1 * k);
      EXPECT_DOUBLE_EQ(m->velocity[0], 0.1 + 0.1 * k);
    }
    for (const auto* f : {&fa, &fb, &fc}) ASSERT_EQ(f->channels, std::vector<std::string>{"thigh_joint/velocity"});
    EXPECT_EQ(fa.kind, "bias");
    EXPECT_EQ(fc.kind, "dropout");
  }
}

TEST(FaultLogic, RandomIsTheUniformCorruptionAtTheGivenRateAndReproducible) {
  FaultParams p = params("random", 0.5);
  p.channels = {"all"};
  p.rate = 0.3;
  FaultInjector a(p), b(p);
  int hits = 0;
  const int n = 4000;
  for (int k = 0; k < n; ++k) {
    auto x = state(0.01 * k, 0), y = x;
    const auto fx = a.apply(x), fy = b.apply(y);
    ASSERT_EQ(x.velocity, y.velocity) << "same seed, same stream";
    if (!fx.channels.empty()) {
      ++hits;
      EXPECT_EQ(fx.channels.size(), 4u);  // every channel of a hit message, as the paper's attack
      EXPECT_LE(std::abs(x.position[0] - 1.0), 0.5);
    } else {
      EXPECT_EQ(x.position[0], 1.0);
      EXPECT_EQ(fx.kind, "none");
    }
  }
  EXPECT_NEAR(hits / double(n), 0.3, 0.03);
}

TEST(FaultLogic, ScheduleAndDelay) {
  FaultParams p = params("bias", 1.0);
  p.start = 1.0;
  p.duration = 0.5;
  p.period = 2.0;
  FaultInjector inj(p);
  for (int k = 0; k < 60; ++k) {
    const double t = 0.1 * k;
    auto js = state(t, 0);
    const auto f = inj.apply(js);
    const double s = t - 1.0;
    const bool on = t >= 1.0 - 1e-9 && std::fmod(s + 1e-9, 2.0) < 0.5;
    EXPECT_EQ(!f.channels.empty(), on) << "t = " << t;
  }
  FaultInjector delay(params("delay", 2.0));
  for (int k = 0; k < 6; ++k) {
    auto js = state(0.01 * k, k);
    delay.apply(js);
    if (k >= 2) {
      EXPECT_DOUBLE_EQ(js.velocity[1], 0.2 + (k - 2)) << "the value of two messages before";
    }
  }
}

// a live change (dynamic_reconfigure) acts on the next message; a refused one changes nothing
TEST(FaultLogic, ReconfigureActsOnTheNextMessageAndRefusesWhatItCannotUse) {
  FaultInjector inj(params("bias", 2.0));
  auto a = state(0.0, 0);
  EXPECT_EQ(inj.apply(a).kind, "bias");
  EXPECT_DOUBLE_EQ(a.velocity[1], 2.2);
  // stuck on the other channel: held from the change, the old channel clean again
  EXPECT_EQ(inj.reconfigure("stuck", {"thigh_joint/position"}, 1.0, 1.0), "");
  for (int k = 1; k < 4; ++k) {
    auto b = state(0.01 * k, 0.1 * k);
    const auto f = inj.apply(b);
    EXPECT_EQ(f.kind, "stuck");
    EXPECT_EQ(f.channels, std::vector<std::string>{"thigh_joint/position"});
    EXPECT_DOUBLE_EQ(b.position[1], -0.5 + 0.1);  // the value at the first message after the change
    EXPECT_DOUBLE_EQ(b.velocity[1], 0.2 + 0.1 * k);
  }
  EXPECT_EQ(inj.reconfigure("stuck", {"knee_joint/position"}, 1.0, 1.0),
            "~channels: no joint 'knee_joint' in the joint_states received (rootz, thigh_joint)");
  EXPECT_EQ(inj.reconfigure("bias", {"thigh_joint/angle"}, 1.0, 1.0),
            "~channels: 'thigh_joint/angle' is not <joint>/position or <joint>/velocity");
  EXPECT_EQ(inj.reconfigure("delay", {"all"}, 1.5, 1.0), "~magnitude of a delay is a whole number of messages >= 1");
  EXPECT_EQ(inj.reconfigure("glitch", {"all"}, 1.0, 1.0),
            "~kind 'glitch': expected none, random, noise, bias, stuck, dropout, spike or delay");
  EXPECT_EQ(inj.reconfigure("bias", {"all"}, 1.0, 2.0), "~rate must be in [0, 1]");
  EXPECT_EQ(inj.params().kind, "stuck");
  EXPECT_EQ(inj.params().channels, std::vector<std::string>{"thigh_joint/position"});
  EXPECT_EQ(rcfd_ros::split_channels(" a/position, b/velocity ,,"),
            (std::vector<std::string>{"a/position", "b/velocity"}));
  EXPECT_EQ(rcfd_ros::join_channels({"a/position", "b/velocity"}), "a/position,b/velocity");
}

// ~schedule messages: the window counts messages since the first, whatever their stamps say; a
// republished state (the same stamp again) is not a new message
TEST(FaultLogic, AMessageScheduleCountsMessagesNotTime) {
  FaultParams p = params("bias", 1.0);
  p.schedule = "messages";
  p.start = 3;
  p.duration = 2;
  FaultInjector inj(p);
  // stamps far apart and irregular (a loaded machine), message 2 republished twice
  const std::vector<double> stamps = {1.0, 1.001, 7.5, 7.5, 7.5, 9.0, 9.25, 40.0, 41.0};
  const std::vector<bool> on = {false, false, false, false, false, true, true, false, false};
  for (size_t k = 0; k < stamps.size(); ++k) {
    auto js = state(stamps[k], 0);
    EXPECT_EQ(!inj.apply(js).channels.empty(), on[k]) << "message " << k << " at " << stamps[k] << " s";
  }
}

TEST(Monitor, ScoresDetectionAndTheErrorOfWhatWasUsedAgainstTheTruth) {
  // two states: the first has thigh_joint/velocity hit (+1.0), flagged and repaired to within
  // 0.1, plus a false repair of rootz/position by 0.2; the second is clean and untouched
  std::map<ros::Time, rcfd_msgs::Diagnosis> diag;
  std::map<ros::Time, rcfd_msgs::Fault> faults;
  std::map<ros::Time, sensor_msgs::JointState> truth;
  for (int k = 0; k < 2; ++k) {
    const sensor_msgs::JointState js = state(k, 0.0);
    truth[js.header.stamp] = js;
    rcfd_msgs::Fault f;
    f.header.stamp = js.header.stamp;
    if (k == 0) f.channels = {"thigh_joint/velocity"};
    faults[js.header.stamp] = f;
    rcfd_msgs::Diagnosis d;
    d.header.stamp = js.header.stamp;
    auto ch = [&](const std::string& name, double observed, double repaired, bool flag) {
      rcfd_msgs::ChannelDiagnosis c;
      c.name = name;
      c.observed = static_cast<float>(observed);
      c.repaired = static_cast<float>(repaired);
      c.corrupted = flag;
      d.channels.push_back(c);
    };
    if (k == 0) {
      ch("rootz/position", 1.0, 1.2, true);  // true values: rootz/position 1.0, thigh_joint/velocity 0.2
      ch("thigh_joint/velocity", 1.2, 0.3, true);
    } else {
      ch("rootz/position", 1.0, 1.0, false);
      ch("thigh_joint/velocity", 0.2, 0.2, false);
    }
    diag[js.header.stamp] = d;
  }
  // a third state without a fault record (no injector): its errors count, its detection does not
  {
    const sensor_msgs::JointState js = state(2, 0.0);
    truth[js.header.stamp] = js;
    rcfd_msgs::Diagnosis d;
    d.header.stamp = js.header.stamp;
    rcfd_msgs::ChannelDiagnosis c;
    c.name = "rootz/position";
    c.observed = 1.0f;
    c.repaired = 1.3f;  // a false repair by 0.3
    c.corrupted = true;
    d.channels.push_back(c);
    diag[js.header.stamp] = d;
  }
  const rcfd_ros::MonitorScores s = rcfd_ros::score({}, diag, faults, truth, 10.0);
  EXPECT_EQ(s.scored_states, 2u);
  EXPECT_EQ(s.channel.tp, 1u);
  EXPECT_EQ(s.channel.fp, 1u);
  EXPECT_EQ(s.channel.tn, 2u);
  EXPECT_EQ(s.message.tp, 1u);
  EXPECT_EQ(s.message.tn, 1u);
  EXPECT_EQ(s.faulted.n, 1u);
  EXPECT_NEAR(s.faulted.rms_received(), 1.0, 1e-6);
  EXPECT_NEAR(s.faulted.rms_used(), 0.1, 1e-6);
  EXPECT_EQ(s.all.n, 5u);
  EXPECT_NEAR(s.all.rms_received(), std::sqrt(1.0 / 5), 1e-6);
  EXPECT_NEAR(s.all.rms_used(), std::sqrt((0.01 + 0.04 + 0.09) / 5), 1e-6);
  // without the truth nothing is scored against it
  const rcfd_ros::MonitorScores n = rcfd_ros::score({}, diag, faults);
  EXPECT_EQ(n.all.n, 0u);
}

TEST(FaultNode, CorruptsLiveAndPublishesTheGroundTruth) {
  ros::NodeHandle nh;
  std::mutex mu;
  std::vector<sensor_msgs::JointState> out;
  std::vector<rcfd_msgs::Fault> faults;
  auto s1 = nh.subscribe<sensor_msgs::JointState>("joint_states", 100, [&](const auto& m) {
    std::lock_guard<std::mutex> l(mu);
    out.push_back(*m);
  });
  auto s2 = nh.subscribe<rcfd_msgs::Fault>("rcfd/faults", 100, [&](const auto& m) {
    std::lock_guard<std::mutex> l(mu);
    faults.push_back(*m);
  });
  auto pub = nh.advertise<sensor_msgs::JointState>("joint_states_in", 100);
  ASSERT_TRUE(rcfd_test::waited_for(
      mu, "the injector's connections (joint_states_in, joint_states, rcfd/faults)",
      [&] { return pub.getNumSubscribers() > 0 && s1.getNumPublishers() > 0 && s2.getNumPublishers() > 0; },
      [&] {
        return std::to_string(pub.getNumSubscribers()) + " joint_states_in subscribers, " +
               std::to_string(s1.getNumPublishers()) + " joint_states and " + std::to_string(s2.getNumPublishers()) +
               " rcfd/faults publishers";
      },
      5.0));
  for (int k = 0; k < 20; ++k) {  // message time 0 .. 1.9 s: the bias is on for [0.5, 1.5)
    pub.publish(state(0.1 * k, 0));
    ros::WallDuration(0.02).sleep();  // pacing: a stream of states at 50 Hz, as a robot sends them
  }
  ASSERT_TRUE(rcfd_test::waited_for(
      mu, "20 corrupted joint_states and 20 rcfd/faults", [&] { return out.size() >= 20 && faults.size() >= 20; },
      [&] { return std::to_string(out.size()) + " joint_states and " + std::to_string(faults.size()) + " faults"; },
      5.0));
  std::lock_guard<std::mutex> l(mu);
  ASSERT_EQ(out.size(), 20u);
  ASSERT_EQ(faults.size(), 20u);
  for (int k = 0; k < 20; ++k) {
    const bool on = k >= 5 && k < 15;
    EXPECT_DOUBLE_EQ(out[k].velocity[1], on ? 2.2 : 0.2) << "message " << k;
    EXPECT_EQ(faults[k].channels.empty(), !on) << "message " << k;
    EXPECT_EQ(faults[k].header.stamp, out[k].header.stamp);
  }
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_fault_injector");
  ros::AsyncSpinner spinner(2);
  spinner.start();
  return RUN_ALL_TESTS();
}
