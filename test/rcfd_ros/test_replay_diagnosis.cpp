// rostest: `rosbag play --clock` of a JointState log through policy_node produces the log's
// diagnosis stream: one rcfd/diagnosis per logged state, stamped like it, finite scores, and the
// states a test corruption hit are the ones flagged most (~last_action_from_effort: the diagnoser
// takes the log's own actions from the effort field, not the node's commands).
#include <gtest/gtest.h>
#include <rcfd_core/env/env.h>
#include <rcfd_msgs/Diagnosis.h>
#include <rcfd_ros/joint_state_map.h>
#include <ros/ros.h>
#include <rosbag/bag.h>
#include <sensor_msgs/JointState.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <mutex>
#include <vector>

#include "serve_probe.h"

TEST(ReplayDiagnosis, RosbagPlayThroughPolicyNodeGivesOneDiagnosisPerState) {
  ros::NodeHandle nh, pnh("~");
  std::string log;
  ASSERT_TRUE(pnh.getParam("log", log));
  // a hopper rollout logged as JointState, every 5th state with one channel pushed far off
  rcfd::MujocoEnv env("hopper");
  rcfd::VecD o = env.reset(4), o2(env.obs_dim()), a = rcfd::VecD::Zero(env.act_dim());
  const rcfd_ros::JointStateMap map(env);
  std::vector<ros::Time> stamps;
  std::vector<bool> corrupted;
  {
    rosbag::Bag bag(log, rosbag::bagmode::Write);
    double t = 1.0;
    for (int k = 0; k < 400; ++k) {
      sensor_msgs::JointState js = map.state(env, a);  // effort: the action that led here, as sim_node reports it
      js.header.stamp = ros::Time(t);
      if (k % 5 == 4) {
        js.velocity[3] += 8.0;  // thigh_joint velocity, several stds off
      }
      corrupted.push_back(k % 5 == 4);
      bag.write("joint_states", ros::Time(t), js);
      stamps.push_back(js.header.stamp);
      for (int i = 0; i < a.size(); ++i) a(i) = 0.4 * std::sin(0.2 * k + i);
      const auto r = env.step(a, o2);
      t += env.dt();
      if (r.terminated || r.truncated) {
        env.reset(static_cast<uint64_t>(k));
        t += env.dt();
      }
    }
  }
  std::mutex mu;
  std::vector<rcfd_msgs::Diagnosis> diags;
  ros::Subscriber sub =
      nh.subscribe<rcfd_msgs::Diagnosis>("rcfd/diagnosis", 10000, [&](const rcfd_msgs::Diagnosis::ConstPtr& d) {
        std::lock_guard<std::mutex> l(mu);
        diags.push_back(*d);
      });
  ros::AsyncSpinner spinner(1);
  spinner.start();
  // published once policy_node is connected to joint_states (the delay: for /clock's subscribers)
  const std::string cmd = "rosbag play -q --clock -d 2 --wait-for-subscribers " + log;
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  // policy_node may still be working through its queue when the play ends (slow under load)
  auto count = [&] {
    return std::to_string(diags.size()) + " diagnoses for " + std::to_string(stamps.size()) + " logged states";
  };
  ASSERT_TRUE(rcfd_test::waited_for(
      mu, "one diagnosis per logged state", [&] { return diags.size() >= stamps.size(); }, count, 30.0));
  // and nothing more arrives
  EXPECT_TRUE(rcfd_test::stays_false(
      mu, "more diagnoses than logged states", [&] { return diags.size() > stamps.size(); }, count, 0.3));
  std::lock_guard<std::mutex> l(mu);
  ASSERT_EQ(diags.size(), stamps.size()) << "one diagnosis per logged state";
  size_t flagged_hit = 0, flagged_clean = 0;
  for (size_t i = 0; i < diags.size(); ++i) {
    EXPECT_EQ(diags[i].header.stamp, stamps[i]);
    ASSERT_EQ(diags[i].channels.size(), 11u);
    bool any = false;
    for (const auto& c : diags[i].channels) {
      EXPECT_TRUE(std::isfinite(c.anomaly_score));
      EXPECT_TRUE(std::isfinite(c.repaired));
      any = any || c.corrupted;
    }
    (corrupted[i] ? flagged_hit : flagged_clean) += any;
  }
  // the fixture's GCAN is trained briefly on random-policy data: a coarse bound, not a benchmark
  const double n_hit = double(std::count(corrupted.begin(), corrupted.end(), true));
  const double hit_rate = double(flagged_hit) / n_hit,
               clean_rate = double(flagged_clean) / (double(stamps.size()) - n_hit);
  ROS_INFO("flagged %.3f of corrupted and %.3f of clean states", hit_rate, clean_rate);
  EXPECT_GT(hit_rate, clean_rate + 0.2) << "flagged " << hit_rate << " of corrupted and " << clean_rate
                                        << " of clean states";
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_replay_diagnosis");
  return RUN_ALL_TESTS();
}
