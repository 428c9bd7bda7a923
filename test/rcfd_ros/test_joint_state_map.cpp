// JointStateMap: JointState <-> observation and action vectors (by joint name, size and finite
// checks, the gym velocity clip, effort <-> action), and the messages its consumers report.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "rcfd_ros/joint_state_map.h"

using rcfd_ros::JointChannel;
using rcfd_ros::JointStateMap;

namespace {

// a hopper state in MJCF joint order, with a known action applied
sensor_msgs::JointState hopper_state(const JointStateMap& map, rcfd::MujocoEnv& env) {
  env.reset(1);
  rcfd::VecD a(3);
  a << 0.5, -2.0, 0.25;  // -2: clipped to -1 in the effort
  return map.state(env, a);
}

}  // namespace

TEST(JointStateMap, StateAndObservationAgreeWithTheEnvironment) {
  rcfd::MujocoEnv env("hopper");
  const JointStateMap map(env);
  const sensor_msgs::JointState js = hopper_state(map, env);
  EXPECT_EQ(js.name, env.joint_names());
  rcfd::VecF obs(map.obs_dim()), act(map.act_dim());
  ASSERT_EQ(map.check_sizes(js), "");
  ASSERT_EQ(map.observation(js, obs), "");
  EXPECT_TRUE(obs.isApprox(env.observation().cast<float>())) << obs.transpose() << "\n"
                                                             << env.observation().transpose();
  ASSERT_EQ(map.action(js, act), "");
  EXPECT_FLOAT_EQ(act(0), 0.5f);
  EXPECT_FLOAT_EQ(act(1), -1.0f);
  EXPECT_FLOAT_EQ(act(2), 0.25f);
  // joints found by name: the same values from a message in another order
  sensor_msgs::JointState reversed;
  for (size_t k = js.name.size(); k-- > 0;) {
    reversed.name.push_back(js.name[k]);
    reversed.position.push_back(js.position[k]);
    reversed.velocity.push_back(js.velocity[k]);
    reversed.effort.push_back(js.effort[k]);
  }
  rcfd::VecF obs2(map.obs_dim()), act2(map.act_dim());
  ASSERT_EQ(map.observation(reversed, obs2), "");
  ASSERT_EQ(map.action(reversed, act2), "");
  EXPECT_EQ(obs2, obs);
  EXPECT_EQ(act2, act);
}

TEST(JointStateMap, ClipsVelocitiesWhereTheEnvironmentDoes) {
  for (const char* name : {"hopper", "halfcheetah"}) {
    rcfd::MujocoEnv env(name);
    const JointStateMap map(env);
    sensor_msgs::JointState js = map.state(env, rcfd::VecD::Zero(env.act_dim()));
    for (auto& v : js.velocity) v = 25.0;
    for (auto& q : js.position) q = 25.0;
    rcfd::VecF obs(map.obs_dim());
    ASSERT_EQ(map.observation(js, obs), "");
    const double clip = std::string(name) == "hopper" ? 10.0 : 0.0;  // gym v2: hopper clips, the cheetah does not
    EXPECT_EQ(map.velocity_clip(), clip);
    for (int c = 0; c < map.obs_dim(); ++c) {
      const bool velocity = env.obs_names()[static_cast<size_t>(c)].find("/velocity") != std::string::npos;
      EXPECT_EQ(obs(c), velocity && clip > 0 ? static_cast<float>(clip) : 25.0f)
          << name << " " << env.obs_names()[static_cast<size_t>(c)];
    }
  }
}

TEST(JointStateMap, ReportsWhatIsWrong) {
  rcfd::MujocoEnv env("hopper");
  std::vector<double> gear;
  for (int a = 0; a < env.act_dim(); ++a) gear.push_back(env.gear(a));
  // policy_node's map names its topic
  const JointStateMap node(env.obs_names(), env.act_names(), gear, true, "joint_states");
  const JointStateMap log(env);
  const sensor_msgs::JointState good = hopper_state(log, env);
  rcfd::VecF obs(11), act(3);

  sensor_msgs::JointState renamed = good;
  renamed.name[3] = "thigh";
  EXPECT_EQ(node.observation(renamed, obs), "joint 'thigh_joint' missing from joint_states");
  EXPECT_EQ(log.observation(renamed, obs), "joint 'thigh_joint' missing");
  EXPECT_EQ(log.action(renamed, act), "actuated joint 'thigh_joint' missing");

  sensor_msgs::JointState shortened = good;
  shortened.velocity.resize(3);
  EXPECT_EQ(node.observation(shortened, obs), "velocity has 3 values for 6 names");
  EXPECT_EQ(log.check_sizes(shortened), "position/velocity have 6/3 values for 6 names");

  sensor_msgs::JointState nan = good;
  nan.velocity[2] = std::nan("");
  EXPECT_EQ(node.observation(nan, obs), "joint 'rooty' velocity is not finite");
  ASSERT_EQ(node.observation(nan, obs, /*allow_nonfinite=*/true), "");  // a repairing policy gets the NaN
  EXPECT_TRUE(std::isnan(obs(7)));

  sensor_msgs::JointState no_effort = good;
  no_effort.effort.clear();
  EXPECT_EQ(log.action(no_effort, act),
            "effort has 0 values for 6 names (the applied action is read from the actuated joints' effort)");
  act.setConstant(7.0f);
  EXPECT_FALSE(node.action_or_zero(no_effort, act));
  EXPECT_EQ(act(0), 7.0f);  // unchanged

  sensor_msgs::JointState bad_effort = good;
  bad_effort.effort[3] = std::nan("");  // thigh_joint, action 0
  EXPECT_EQ(log.action(bad_effort, act), "joint 'thigh_joint' effort is not finite");
  ASSERT_TRUE(node.action_or_zero(renamed, act));  // lenient: a missing or non-finite effort is 0
  EXPECT_EQ(act(0), 0.0f);
  EXPECT_FLOAT_EQ(act(1), -1.0f);
  ASSERT_TRUE(node.action_or_zero(bad_effort, act));
  EXPECT_EQ(act(0), 0.0f);

  EXPECT_THROW(JointStateMap({"rootz/position", "thigh_joint/effort"}, {}, {}, 0.0), std::invalid_argument);
  try {
    JointStateMap({"rootz"}, {}, {}, 0.0);
    FAIL() << "a channel without a field was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "model channel 'rootz' is not <joint>/position|velocity");
  }
}

TEST(JointChannel, ParsesAndReadsOneChannel) {
  JointChannel c;
  EXPECT_FALSE(JointChannel::parse("thigh_joint", c));
  EXPECT_FALSE(JointChannel::parse("thigh_joint/effort", c));
  ASSERT_TRUE(JointChannel::parse("a/b/velocity", c));
  EXPECT_EQ(c.joint, "a/b");
  EXPECT_FALSE(c.position);
  sensor_msgs::JointState js;
  js.name = {"x", "a/b"};
  js.velocity = {1.0};
  double v = 0;
  EXPECT_FALSE(c.read(js, 10.0, v)) << "the joint has no velocity value";
  js.velocity = {1.0, -30.0};
  ASSERT_TRUE(c.read(js, 10.0, v));
  EXPECT_EQ(v, -10.0);
  ASSERT_TRUE(c.read(js, 0.0, v));
  EXPECT_EQ(v, -30.0);
  ASSERT_TRUE(JointChannel::parse("x/position", c));
  EXPECT_EQ(c.observed(30.0, 10.0), 30.0);  // positions are never clipped
}
