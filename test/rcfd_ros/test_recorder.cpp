// rostest: transition_recorder. Live: sim_node + policy_node run; the recorder's bag must hold
// exactly the transitions sim_node itself reports on rcfd/transitions (same states, applied
// actions, rewards, ends), although it only sees joint_states and rcfd/reward. Replay: the raw
// topics as this test received them (cross-topic order as it came) are written to a bag, `rosbag
// play` replays them to a second recorder, whose bag must hold the same transitions.
#include <diagnostic_msgs/DiagnosticArray.h>
#include <gtest/gtest.h>
#include <rcfd_msgs/StepReward.h>
#include <rcfd_msgs/Transition.h>
#include <rcfd_ros/bag_io.h>
#include <ros/ros.h>
#include <rosbag/bag.h>
#include <sensor_msgs/JointState.h>
#include <signal.h>
#include <std_srvs/Trigger.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <mutex>
#include <vector>

#include "serve_probe.h"

namespace {

struct Recording {
  std::mutex mu;
  std::vector<rcfd_msgs::Transition> truth;
  rosbag::Bag raw;
  bool open = false;
  uint64_t raw_states = 0, raw_rewards = 0;  // messages in the raw log
  uint64_t raw_gaps = 0;                     // rewards in it that do not follow the one before
  bool have_reward = false;
  uint32_t last_episode = 0, last_step = 0;
  ros::Time last_state, last_reward;               // and the newest stamps in it
  uint64_t replay_states = 0, replay_rewards = 0;  // what the replay recorder reports receiving
  uint64_t live_states = 0, live_rewards = 0;      // and the live recorder
};

bool save(const std::string& service) {
  std_srvs::Trigger t;
  if (!ros::service::waitForService(service, ros::Duration(10))) return false;
  if (!ros::service::call(service, t)) return false;
  ROS_INFO("%s: %s", service.c_str(), t.response.message.c_str());
  return t.response.success;
}

// the recorder's transitions must be a contiguous run of the truth (the recorder may start
// earlier or later than this test): find the first truth transition in it and compare from there
size_t compare(const rcfd::Dataset& d, const std::vector<rcfd_msgs::Transition>& truth, const char* what) {
  EXPECT_GT(d.size(), 0) << what;
  if (d.size() == 0) return 0;
  Eigen::Index start = -1;
  for (Eigen::Index i = 0; i < d.size() && start < 0; ++i) {
    bool same = true;
    for (size_t k = 0; k < 11; ++k) same = same && d.obs(static_cast<Eigen::Index>(k), i) == truth[0].observation[k];
    same = same && d.rew(0, i) == truth[0].reward;
    if (same) start = i;
  }
  EXPECT_GE(start, 0) << what << ": the first transition this test saw is not in the recorder's bag (" << d.size()
                      << " transitions there, " << d.num_episodes() << " episodes)";
  if (start < 0) return 0;
  size_t n = 0;
  uint32_t ep0 = d.episode[static_cast<size_t>(start)];
  for (size_t j = 0; j < truth.size() && start + static_cast<Eigen::Index>(j) < d.size(); ++j, ++n) {
    const Eigen::Index i = start + static_cast<Eigen::Index>(j);
    const auto& t = truth[j];
    for (size_t k = 0; k < 11; ++k) {
      EXPECT_EQ(d.obs(static_cast<Eigen::Index>(k), i), t.observation[k]) << what << " transition " << j;
      EXPECT_EQ(d.next_obs(static_cast<Eigen::Index>(k), i), t.next_observation[k]) << what << " transition " << j;
    }
    for (size_t k = 0; k < 3; ++k)
      EXPECT_NEAR(d.act(static_cast<Eigen::Index>(k), i), t.action[k], 1e-6) << what << " transition " << j;
    EXPECT_EQ(d.rew(0, i), t.reward) << what << " transition " << j;
    EXPECT_EQ(static_cast<bool>(d.terminal[static_cast<size_t>(i)]), static_cast<bool>(t.terminal))
        << what << " transition " << j;
    EXPECT_EQ(static_cast<bool>(d.timeout[static_cast<size_t>(i)]), static_cast<bool>(t.timeout))
        << what << " transition " << j;
    // episodes: the recorder renumbers from 0, the boundaries are the sim's
    EXPECT_EQ(d.episode[static_cast<size_t>(i)] - ep0, t.episode - truth[0].episode) << what << " transition " << j;
    const uint32_t step =
        t.episode == truth[0].episode ? d.step[static_cast<size_t>(start)] + t.step - truth[0].step : t.step;
    EXPECT_EQ(d.step[static_cast<size_t>(i)], step) << what << " transition " << j;
    if (::testing::Test::HasFailure()) break;
  }
  return n;
}

// the raw log (what a `rosbag record joint_states rcfd/reward` would hold, in arrival order) and
// the recorders' own counts of what they received (diagnostics, once a second). The raw log's
// queues are as deep as the recorders': the lockstep loop publishes a few thousand messages a
// second, and queues of 1000 lost states to a stall of this test on a loaded machine, which the
// replay then lacked.
std::vector<ros::Subscriber> subscribe(ros::NodeHandle& nh, Recording& rec) {
  constexpr uint32_t kQueue = 100000;
  std::vector<ros::Subscriber> subs;
  auto wall = [] { return ros::Time(ros::WallTime::now().toSec()); };  // record time
  subs.push_back(nh.subscribe<sensor_msgs::JointState>("joint_states", kQueue,
                                                       [&rec, wall](const sensor_msgs::JointState::ConstPtr& m) {
                                                         std::lock_guard<std::mutex> l(rec.mu);
                                                         if (!rec.open) return;
                                                         rec.raw.write("joint_states", wall(), *m);
                                                         ++rec.raw_states;
                                                         rec.last_state = std::max(rec.last_state, m->header.stamp);
                                                       }));
  subs.push_back(nh.subscribe<rcfd_msgs::StepReward>(
      "rcfd/reward", kQueue, [&rec, wall](const rcfd_msgs::StepReward::ConstPtr& m) {
        std::lock_guard<std::mutex> l(rec.mu);
        if (!rec.open) return;
        rec.raw.write("rcfd/reward", wall(), *m);
        ++rec.raw_rewards;
        const bool follows = m->step == 0 || (m->episode == rec.last_episode && m->step == rec.last_step + 1);
        if (rec.have_reward && !follows) ++rec.raw_gaps;
        rec.have_reward = true;
        rec.last_episode = m->episode;
        rec.last_step = m->step;
        rec.last_reward = std::max(rec.last_reward, m->header.stamp);
      }));
  subs.push_back(nh.subscribe<diagnostic_msgs::DiagnosticArray>(
      "/diagnostics", 100, [&rec](const diagnostic_msgs::DiagnosticArray::ConstPtr& m) {
        for (const auto& st : m->status) {
          const bool live = st.name == "recorder: recorder";
          if (!live && st.name != "replay_recorder: recorder") continue;
          std::lock_guard<std::mutex> l(rec.mu);
          for (const auto& kv : st.values) {
            if (kv.key == "states") (live ? rec.live_states : rec.replay_states) = std::stoull(kv.value);
            if (kv.key == "rewards") (live ? rec.live_rewards : rec.replay_rewards) = std::stoull(kv.value);
          }
        }
      }));
  return subs;
}

}  // namespace

TEST(Recorder, LiveAndReplayedRawTopicsGiveTheSimsTransitions) {
  ros::NodeHandle nh, pnh("~");
  std::string raw_path, live_path, replay_path;
  ASSERT_TRUE(pnh.getParam("raw_log", raw_path));
  ASSERT_TRUE(pnh.getParam("live_output", live_path));
  ASSERT_TRUE(pnh.getParam("replay_output", replay_path));
  Recording rec;
  rec.raw.open(raw_path, rosbag::bagmode::Write);
  rec.open = true;
  const std::vector<ros::Subscriber> subs = subscribe(nh, rec);
  ros::AsyncSpinner spinner(2);
  spinner.start();
  // every state and reward from here on reaches the raw log and the live recorder; then the sim's
  // own report is taken as the truth
  ASSERT_TRUE(rcfd_test::waited_for(
      rec.mu, "joint_states and rcfd/reward in the raw log and at the live recorder",
      [&] { return rec.raw_states > 0 && rec.raw_rewards > 0 && rec.live_states > 0 && rec.live_rewards > 0; },
      [&] {
        return "raw log " + std::to_string(rec.raw_states) + " states, " + std::to_string(rec.raw_rewards) +
               " rewards; live recorder " + std::to_string(rec.live_states) + " states, " +
               std::to_string(rec.live_rewards) + " rewards";
      },
      30.0));
  auto tr_sub =
      nh.subscribe<rcfd_msgs::Transition>("rcfd/transitions", 100000, [&](const rcfd_msgs::Transition::ConstPtr& m) {
        std::lock_guard<std::mutex> l(rec.mu);
        if (rec.open) rec.truth.push_back(*m);
      });
  // the raw log holds every state and reward of the first 300 (its topics may lag this one: a
  // fresh clone's make test once closed it 52 transitions short)
  ASSERT_TRUE(rcfd_test::waited_for(
      rec.mu, "400 transitions from the sim/policy loop, and the raw topics up to the 300th",
      [&] {
        if (rec.truth.size() < 400 || rec.last_state < rec.truth[300].header.stamp ||
            rec.last_reward < rec.truth[300].header.stamp)
          return false;
        rec.open = false;  // closed with the lock held: no callback writes to it after this
        rec.raw.close();
        return true;
      },
      [&] {
        return std::to_string(rec.truth.size()) + " transitions; raw log up to state " +
               std::to_string(rec.last_state.toSec()) + " s, reward " + std::to_string(rec.last_reward.toSec()) + " s" +
               (rec.truth.size() > 300 ? ", the 300th at " + std::to_string(rec.truth[300].header.stamp.toSec()) + " s"
                                       : "");
      },
      60.0));
  // the truth: the first 300 (states up to the last one must have reached the recorder)
  std::vector<rcfd_msgs::Transition> truth(rec.truth.begin(), rec.truth.begin() + 300);
  size_t ends = 0;
  for (const auto& t : truth) ends += t.terminal || t.timeout;
  EXPECT_GE(ends, 2u) << "the test policy should end a few episodes";

  ASSERT_TRUE(save("/recorder/save"));
  const rcfd::Dataset live = rcfd_ros::read_transition_bag(live_path);
  EXPECT_EQ(compare(live, truth, "live"), 300u);

  // what is replayed must be complete for the replay to be compared with the truth
  EXPECT_EQ(rec.raw_gaps, 0u) << "rewards in the raw log that do not follow the one before (this test's own "
                                 "subscription lost messages)";

  // replay the raw log to the second recorder, its only subscriber: rosbag play publishes once
  // the recorder's subscriptions are connected (a fixed delay lost the first thousand states to a
  // slow connection on a loaded machine), and stays alive (-k) until the recorder has every message:
  // a player that exits at the end of the bag takes what its connections have not yet sent with it
  // (a loaded run lost the last 29 states that way)
  const std::string pidfile = ::testing::TempDir() + "/recorder_play_" + std::to_string(::getpid()) + ".pid";
  const std::string cmd = "rosbag play -q -k --wait-for-subscribers -r 0.5 --queue=100000 " + raw_path +
                          " joint_states:=replay/joint_states rcfd/reward:=replay/rcfd/reward"
                          " < /dev/null > /dev/null 2>&1 & echo $! > " +
                          pidfile;
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  pid_t player = 0;
  {
    std::ifstream f(pidfile);
    f >> player;
  }
  std::remove(pidfile.c_str());
  ASSERT_GT(player, 0) << "no pid of " << cmd;
  // the replay recorder has every replayed message before it saves (under load it lags the play)
  const bool complete = rcfd_test::waited_for(
      rec.mu, "the replay recorder to receive every replayed message",
      [&] { return rec.replay_states >= rec.raw_states && rec.replay_rewards >= rec.raw_rewards; },
      [&] {
        return std::to_string(rec.replay_states) + " of " + std::to_string(rec.raw_states) + " joint_states and " +
               std::to_string(rec.replay_rewards) + " of " + std::to_string(rec.raw_rewards) + " rewards";
      },
      60.0);
  ::kill(player, SIGINT);
  for (int i = 0; i < 100 && ::kill(player, 0) == 0; ++i) ros::WallDuration(0.1).sleep();
  if (::kill(player, 0) == 0) ::kill(player, SIGKILL);
  ASSERT_TRUE(complete);
  ASSERT_TRUE(save("/replay_recorder/save"));
  const rcfd::Dataset replayed = rcfd_ros::read_transition_bag(replay_path);
  EXPECT_EQ(compare(replayed, truth, "replay"), 300u);
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_recorder");
  return RUN_ALL_TESTS();
}
