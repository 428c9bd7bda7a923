// rostest: sim_node with a real roscore, driven through its topics and services.
#include <gtest/gtest.h>
#include <rcfd_msgs/EpisodeStats.h>
#include <rcfd_msgs/Reset.h>
#include <rcfd_msgs/Transition.h>
#include <ros/ros.h>
#include <rosgraph_msgs/Clock.h>
#include <sensor_msgs/JointState.h>
#include <std_msgs/Float64MultiArray.h>
#include <std_srvs/SetBool.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <mutex>
#include <set>
#include <vector>

#include "serve_probe.h"

namespace {
struct Probe {
  std::mutex mu;
  std::vector<sensor_msgs::JointState> states;
  std::vector<rcfd_msgs::Transition> transitions;
  std::vector<rcfd_msgs::EpisodeStats> episodes;
  std::vector<ros::Time> clocks;
  ros::NodeHandle nh;
  ros::Subscriber js, tr, ep, clk;
  ros::Publisher cmd;
  Probe() {
    js = rcfd_test::record(nh, "joint_states", 100, mu, states);
    tr = rcfd_test::record(nh, "rcfd/transitions", 1000, mu, transitions);
    ep = rcfd_test::record(nh, "rcfd/episode", 10, mu, episodes);
    clk = nh.subscribe<rosgraph_msgs::Clock>("/clock", 1000, [this](const auto& m) {
      std::lock_guard<std::mutex> l(mu);
      clocks.push_back(m->clock);
    });
    cmd = nh.advertise<std_msgs::Float64MultiArray>("rcfd/command", 10);
  }
  /// waits (up to `seconds`) until done(), called under the lock; a time-out names `what` and the
  /// probe's counts
  ::testing::AssertionResult wait(const std::string& what, const std::function<bool()>& done, double seconds = 10.0) {
    return rcfd_test::waited_for(
        mu, what, done, [this] { return seen(); }, seconds);
  }
  std::string seen() const {
    return std::to_string(states.size()) + " joint_states, " + std::to_string(transitions.size()) + " transitions, " +
           std::to_string(episodes.size()) + " episodes, " + std::to_string(clocks.size()) + " clocks; " +
           std::to_string(cmd.getNumSubscribers()) + " rcfd/command subscribers";
  }
  /// Succeeds once sim_node hears our commands and we hear its transitions, episodes and clock: a
  /// command sent before that would step the simulator without this probe seeing the step.
  ::testing::AssertionResult connected() {
    return wait("sim_node's connections (rcfd/command, rcfd/transitions, rcfd/episode, /clock, joint_states)", [&] {
      return cmd.getNumSubscribers() > 0 && tr.getNumPublishers() > 0 && ep.getNumPublishers() > 0 &&
             clk.getNumPublishers() > 0 && !states.empty();
    });
  }
  /// whether a transition from index `i` on applied the action `a` (under the lock)
  bool stepped_with(const std::vector<float>& a, size_t i) const {
    for (; i < transitions.size(); ++i)
      if (transitions[i].action == a) return true;
    return false;
  }
  void send(std::vector<double> a) {
    std_msgs::Float64MultiArray m;
    m.data = std::move(a);
    cmd.publish(m);
  }
  size_t n_transitions() {
    std::lock_guard<std::mutex> l(mu);
    return transitions.size();
  }
};
}  // namespace

TEST(SimNode, PublishesNamedJointStatesAndStepsInLockstep) {
  Probe p;
  ASSERT_TRUE(p.wait("joint_states from sim_node", [&] { return !p.states.empty(); }));
  ASSERT_TRUE(p.connected());
  {
    std::lock_guard<std::mutex> l(p.mu);
    const auto& js = p.states.back();
    EXPECT_EQ(js.name, (std::vector<std::string>{"rootx", "rootz", "rooty", "thigh_joint", "leg_joint", "foot_joint"}));
    EXPECT_EQ(js.position.size(), 6u);
    EXPECT_NEAR(js.position[1], 1.25, 0.01);  // torso height after reset noise
  }
  // ten steps, one per command
  for (int k = 0; k < 10; ++k) {
    const size_t before = p.n_transitions();
    p.send({0.1, -0.1, 0.0});
    ASSERT_TRUE(
        p.wait("the transition of step " + std::to_string(k), [&] { return p.transitions.size() == before + 1; }));
  }
  std::lock_guard<std::mutex> l(p.mu);
  for (size_t i = 1; i < p.transitions.size(); ++i) {
    EXPECT_NEAR((p.transitions[i].header.stamp - p.transitions[i - 1].header.stamp).toSec(), 0.008, 1e-6);
    EXPECT_EQ(p.transitions[i].step, p.transitions[i - 1].step + 1);
    EXPECT_EQ(p.transitions[i].observation, p.transitions[i - 1].next_observation);
  }
  EXPECT_EQ(p.transitions.back().action, (std::vector<float>{0.1f, -0.1f, 0.0f}));
  for (size_t i = 1; i < p.clocks.size(); ++i) EXPECT_GE(p.clocks[i], p.clocks[i - 1]);
}

// /clock ticks once per ~clock_every fresh states (1 in sim_node.test, 4 in its second entry),
// and at every republished state (the count starts again), reset and pause; each tick is the
// time of a published state
TEST(SimNode, ClockTicksOncePerClockEverySteps) {
  int every = 1;
  ros::param::get("/sim/clock_every", every);
  Probe p;
  ASSERT_TRUE(p.connected());
  constexpr int kSteps = 13;
  size_t s0 = 0, c0 = 0, t0 = 0;
  {
    std::lock_guard<std::mutex> l(p.mu);
    s0 = p.states.size();
    c0 = p.clocks.size();
    t0 = p.transitions.size();
  }
  for (int k = 0; k < kSteps; ++k) {
    const size_t before = p.n_transitions();
    p.send({0.0, 0.0, 0.0});
    ASSERT_TRUE(
        p.wait("the transition of step " + std::to_string(k), [&] { return p.transitions.size() == before + 1; }));
  }
  ros::WallDuration(0.3).sleep();  // the last tick travels on its own connection
  {
    std::lock_guard<std::mutex> l(p.mu);
    // the states in order: fresh ones (a new stamp) and republished ones (the last stamp again)
    std::vector<std::pair<ros::Time, bool>> events;  // (stamp, fresh)
    ros::Time last = p.states[s0 - 1].header.stamp;
    for (size_t i = s0; i < p.states.size(); ++i) {
      const ros::Time t = p.states[i].header.stamp;
      events.emplace_back(t, t != last);
      last = t;
    }
    ASSERT_GE(events.size(), static_cast<size_t>(kSteps));
    for (size_t i = t0; i < p.transitions.size(); ++i)  // a new episode's state would tick too
      ASSERT_FALSE(p.transitions[i].terminal || p.transitions[i].timeout) << "an episode ended at step " << i - t0;
    const std::set<ros::Time> ticks(p.clocks.begin() + static_cast<std::ptrdiff_t>(c0), p.clocks.end());
    // the ticks sim_node's rule gives from some count carried over from before this test
    bool matched = false;
    for (int phase = 0; phase < every && !matched; ++phase) {
      std::set<ros::Time> expected;
      int wait = phase;
      for (const auto& [t, fresh] : events)
        if (!fresh || ++wait >= every) {
          expected.insert(t);
          wait = 0;
        }
      matched = expected == ticks;
    }
    EXPECT_TRUE(matched) << ticks.size() << " ticks for " << events.size() << " states, clock_every " << every;
    for (size_t i = c0 + 1; i < p.clocks.size(); ++i) EXPECT_GE(p.clocks[i], p.clocks[i - 1]);
  }
  // a reset ticks at its state's time whatever the count
  rcfd_msgs::Reset r;
  r.request.seed = 5;
  size_t s1 = 0;
  {
    std::lock_guard<std::mutex> l(p.mu);
    s1 = p.states.size();
  }
  ASSERT_TRUE(ros::service::call("/sim/reset", r));
  ASSERT_TRUE(p.wait("the reset state", [&] { return p.states.size() > s1; }));
  ASSERT_TRUE(p.wait("a tick at the reset state's time", [&] {
    return std::find(p.clocks.begin(), p.clocks.end(), p.states[s1].header.stamp) != p.clocks.end();
  }));
  // a pause holds the clock at the last state's time, ticked or not
  const size_t before = p.n_transitions();
  p.send({0.0, 0.0, 0.0});
  ASSERT_TRUE(p.wait("one step before the pause", [&] { return p.transitions.size() == before + 1; }));
  std_srvs::SetBool pause;
  pause.request.data = true;
  ASSERT_TRUE(ros::service::call("/sim/pause", pause));
  EXPECT_TRUE(p.wait("a tick at the paused state's time",
                     [&] { return !p.clocks.empty() && p.clocks.back() == p.transitions.back().header.stamp; }));
  pause.request.data = false;
  ASSERT_TRUE(ros::service::call("/sim/pause", pause));
}

TEST(SimNode, RejectsBadCommandsAndKeepsRunning) {
  Probe p;
  ASSERT_TRUE(p.connected());
  const size_t before = p.n_transitions();
  p.send({0.1, 0.2});                // wrong size
  p.send({0.1, std::nan(""), 0.0});  // NaN
  // then a good one on the same connection: its step comes after any step of the bad ones
  p.send({0.0, 0.0, 0.0});
  ASSERT_TRUE(p.wait("the step of the good command after the bad ones", [&] {
    return p.stepped_with({0.0f, 0.0f, 0.0f}, before);
  })) << "sim_node stopped answering";
  EXPECT_EQ(p.n_transitions(), before + 1) << "a bad command made the simulation step";
}

TEST(SimNode, EpisodesEndAndTimeNeverGoesBack) {
  Probe p;
  ASSERT_TRUE(p.connected());
  // no torque: the hopper falls within a few hundred steps. Stop at the terminal transition: in
  // lockstep the answer to a terminal state starts the next episode and publishes no transition
  // (the episode message may still be on its way then: it has its own connection).
  bool fell = false;
  for (int k = 0; k < 1000 && !fell; ++k) {
    const size_t before = p.n_transitions();
    p.send({0.0, 0.0, 0.0});
    ASSERT_TRUE(
        p.wait("the transition of command " + std::to_string(k), [&] { return p.transitions.size() == before + 1; }));
    std::lock_guard<std::mutex> l(p.mu);
    fell = p.transitions.back().terminal;
  }
  ASSERT_TRUE(fell) << "the hopper did not fall in 1000 steps without torque";
  ASSERT_TRUE(p.wait("rcfd/episode after the hopper fell", [&] { return !p.episodes.empty(); }));
  std::lock_guard<std::mutex> l(p.mu);
  EXPECT_TRUE(p.episodes.back().terminated);
  EXPECT_GT(p.episodes.back().length, 5u);
  for (size_t i = 1; i < p.clocks.size(); ++i) ASSERT_GE(p.clocks[i], p.clocks[i - 1]) << "clock went back at " << i;
}

TEST(SimNode, ResetAndPauseServices) {
  ros::NodeHandle nh;
  ASSERT_TRUE(ros::service::waitForService("/sim/reset", ros::Duration(10)));
  rcfd_msgs::Reset r;
  r.request.seed = 42;
  ASSERT_TRUE(ros::service::call("/sim/reset", r));
  EXPECT_TRUE(r.response.success);
  std_srvs::SetBool pause;
  pause.request.data = true;
  ASSERT_TRUE(ros::service::call("/sim/pause", pause));
  Probe p;
  ASSERT_TRUE(p.wait("sim_node to subscribe rcfd/command and publish rcfd/transitions to this probe",
                     [&] { return p.cmd.getNumSubscribers() > 0 && p.tr.getNumPublishers() > 0; }));
  const size_t before = p.n_transitions();
  p.send({0.0, 0.0, 0.0});
  // a paused sim publishes nothing in answer: what is checked is that no step comes within 0.4 s
  // (which also gives the command the time to arrive before the sim is resumed)
  EXPECT_TRUE(rcfd_test::stays_false(
      p.mu, "stepped while paused", [&] { return p.transitions.size() != before; }, [&] { return p.seen(); }, 0.4));
  pause.request.data = false;
  ASSERT_TRUE(ros::service::call("/sim/pause", pause));
  p.send({0.0, 0.0, 0.0});
  EXPECT_TRUE(p.wait("one step after the resume", [&] { return p.transitions.size() == before + 1; }));
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_sim_node");
  ros::AsyncSpinner spinner(2);
  spinner.start();
  return RUN_ALL_TESTS();
}
