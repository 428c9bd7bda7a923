// Transition bags: round trip, and clear refusal of bad bags (topic and message index named).
#include <rcfd_msgs/DatasetInfo.h>
#include <rcfd_msgs/Transition.h>
#include <rcfd_ros/bag_io.h>
#include <rosbag/bag.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <tuple>

namespace fs = std::filesystem;
using rcfd_ros::BagReport;

namespace {
fs::path tmp_dir() {
  fs::path p = fs::temp_directory_path() / ("rcfd_bag_test_" + std::to_string(::getpid()));
  fs::create_directories(p);
  return p;
}

rcfd::Dataset small_dataset() {
  rcfd::Dataset d;
  d.info.env = "hopper";
  d.info.observation_names = {"a/position", "a/velocity"};
  d.info.action_names = {"a"};
  d.info.action_low = {-1};
  d.info.action_high = {1};
  d.info.producer = "test";
  rcfd::Rng rng(3);
  for (uint32_t ep = 0; ep < 3; ++ep)
    for (uint32_t st = 0; st < 5; ++st) {
      Eigen::VectorXf o(2), a(1), o2(2);
      rng.fill_normal(o);
      rng.fill_normal(a);
      rng.fill_normal(o2);
      d.push(o, a, static_cast<float>(rng.normal()), o2, ep == 0 && st == 4, ep > 0 && st == 4, ep, st);
    }
  d.shrink();
  return d;
}

std::string read_error(const std::string& path) {
  try {
    rcfd_ros::read_transition_bag(path);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

void write_raw(const std::string& path, bool with_info, const std::function<void(rosbag::Bag&)>& body) {
  rosbag::Bag bag(path, rosbag::bagmode::Write);
  if (with_info) {
    rcfd_msgs::DatasetInfo info;
    info.env = "hopper";
    info.observation_names = {"a/position", "a/velocity"};
    info.action_names = {"a"};
    bag.write(rcfd_ros::kDatasetInfoTopic, ros::Time(1.0), info);
  }
  body(bag);
  bag.close();
}

rcfd_msgs::Transition transition(uint32_t ep, uint32_t st, float v, size_t obs = 2, double stamp = 2) {
  rcfd_msgs::Transition m;
  m.header.stamp = ros::Time(stamp);
  m.episode = ep;
  m.step = st;
  m.observation.assign(obs, v);
  m.next_observation.assign(obs, v);
  m.action = {0.5f};
  m.reward = 1;
  return m;
}
}  // namespace

TEST(BagIo, RoundTripIsExact) {
  const fs::path dir = tmp_dir();
  const rcfd::Dataset d = small_dataset();
  for (const std::string c : {"none", "lz4", "bz2"}) {
    const std::string p = (dir / ("rt_" + c + ".bag")).string();
    rcfd_ros::write_transition_bag(p, d, 0.008, c);
    BagReport rep;
    const rcfd::Dataset r = rcfd_ros::read_transition_bag(p, &rep);
    EXPECT_TRUE(rep.ok());
    EXPECT_EQ(r.size(), d.size());
    EXPECT_EQ(r.obs, d.obs);
    EXPECT_EQ(r.act, d.act);
    EXPECT_EQ(r.rew, d.rew);
    EXPECT_EQ(r.next_obs, d.next_obs);
    EXPECT_EQ(r.terminal, d.terminal);
    EXPECT_EQ(r.timeout, d.timeout);
    EXPECT_EQ(r.episode, d.episode);
    EXPECT_EQ(r.info.observation_names, d.info.observation_names);
    EXPECT_EQ(r.info.producer, "test");
    EXPECT_NEAR(rep.duration_s, 0.008 * 14, 1e-6);
    EXPECT_TRUE(rep.findings.empty());
    EXPECT_EQ(r.episode_returns().size(), 3u);
  }
  fs::remove_all(dir);
}

TEST(BagIo, CorruptionRecordsRoundTrip) {
  const fs::path dir = tmp_dir();
  const rcfd::Dataset d = small_dataset();
  rcfd::CorruptionOptions o;
  o.elements = rcfd::parse_elements("obs,rew");
  o.rate = 0.5;
  o.seed = 3;
  const rcfd::CorruptionResult r = rcfd::corrupt_dataset(d, o);
  ASSERT_FALSE(r.records.empty());
  const std::string p = (dir / "corrupted.bag").string();
  rcfd_ros::write_transition_bag(p, r.data, 0.008, "lz4", &r.records);
  std::vector<rcfd::CorruptionEntry> back, want = r.records;
  const rcfd::Dataset rd = rcfd_ros::read_transition_bag(p, nullptr, &back);
  EXPECT_EQ(rd.obs, r.data.obs);
  ASSERT_EQ(back.size(), want.size());
  // the bag orders records by time (transition index); compare in that order
  auto by_index = [](const rcfd::CorruptionEntry& a, const rcfd::CorruptionEntry& b) {
    return std::tie(a.index, a.field) < std::tie(b.index, b.field);
  };
  std::sort(back.begin(), back.end(), by_index);
  std::sort(want.begin(), want.end(), by_index);
  const auto& rr = want;
  for (size_t i = 0; i < back.size(); ++i) {
    EXPECT_EQ(back[i].index, rr[i].index);
    EXPECT_EQ(back[i].field, rr[i].field);
    EXPECT_EQ(back[i].mode, rr[i].mode);
    EXPECT_EQ(back[i].dims, rr[i].dims);
    EXPECT_EQ(back[i].clean, rr[i].clean);
    EXPECT_EQ(back[i].corrupted, rr[i].corrupted);
  }
  fs::remove_all(dir);
}

TEST(BagIo, RefusesBadBagsNamingTopicAndIndex) {
  const fs::path dir = tmp_dir();
  const std::string missing_info = (dir / "noinfo.bag").string();
  write_raw(missing_info, false, [](rosbag::Bag& b) { b.write(rcfd_ros::kTransitionTopic, ros::Time(2), transition(0, 0, 1)); });
  EXPECT_NE(read_error(missing_info).find("missing topic rcfd/dataset_info"), std::string::npos) << read_error(missing_info);

  const std::string empty = (dir / "empty.bag").string();
  write_raw(empty, true, [](rosbag::Bag&) {});
  EXPECT_NE(read_error(empty).find("missing topic rcfd/transitions"), std::string::npos);

  const std::string wrong_size = (dir / "size.bag").string();
  write_raw(wrong_size, true, [](rosbag::Bag& b) {
    b.write(rcfd_ros::kTransitionTopic, ros::Time(2), transition(0, 0, 1));
    b.write(rcfd_ros::kTransitionTopic, ros::Time(3), transition(0, 1, 1, 3));
  });
  const std::string e = read_error(wrong_size);
  EXPECT_NE(e.find("size.bag"), std::string::npos) << e;
  EXPECT_NE(e.find("topic rcfd/transitions, message 1"), std::string::npos) << e;
  EXPECT_NE(e.find("expected 2/2/1"), std::string::npos) << e;

  EXPECT_NE(read_error((dir / "nope.bag").string()).find("cannot open"), std::string::npos);
  fs::remove_all(dir);
}

TEST(BagIo, ReportsNanTimeAndEpisodeProblems) {
  const fs::path dir = tmp_dir();
  const std::string p = (dir / "findings.bag").string();
  write_raw(p, true, [](rosbag::Bag& b) {
    b.write(rcfd_ros::kTransitionTopic, ros::Time(2), transition(0, 0, 1, 2, 2.0));
    b.write(rcfd_ros::kTransitionTopic, ros::Time(3), transition(0, 1, std::nanf(""), 2, 3.0));  // NaN
    b.write(rcfd_ros::kTransitionTopic, ros::Time(4), transition(0, 3, 1, 2, 2.5));  // skips step 2, stamp back
    b.write(rcfd_ros::kTransitionTopic, ros::Time(5), transition(1, 0, 1, 2, 4.0));  // episode 0 never ended
  });
  BagReport rep;
  rcfd_ros::read_transition_bag(p, &rep);
  EXPECT_FALSE(rep.ok());
  auto has = [&](const std::string& sev, const std::string& text) {
    for (const auto& f : rep.findings)
      if (f.severity == sev && f.message.find(text) != std::string::npos) return true;
    return false;
  };
  EXPECT_TRUE(has("error", "message 1: NaN or Inf")) << rep.findings.size();
  EXPECT_TRUE(has("warning", "step 3 follows step 1"));
  EXPECT_TRUE(has("warning", "episodes end without a terminal or timeout"));
  EXPECT_TRUE(has("warning", "message 2: header stamp goes backwards"));
  fs::remove_all(dir);
}

// ---- raw robot logs: JointState + command + reward (+ EpisodeStats), aligned by time ----
#include <rcfd_core/eval.h>
#include <rcfd_msgs/EpisodeStats.h>
#include <sensor_msgs/JointState.h>
#include <std_msgs/Float64.h>
#include <std_msgs/Float64MultiArray.h>

namespace {
sensor_msgs::JointState joint_state(const rcfd::MujocoEnv& env, bool reversed) {
  sensor_msgs::JointState js;
  const auto q = env.qpos(), v = env.qvel();
  for (size_t j = 0; j < env.joint_names().size(); ++j) {
    const size_t k = reversed ? env.joint_names().size() - 1 - j : j;
    js.name.push_back(env.joint_names()[k]);
    js.position.push_back(q(static_cast<Eigen::Index>(k)));
    js.velocity.push_back(v(static_cast<Eigen::Index>(k)));
    js.effort.push_back(0.0);
  }
  return js;
}

// a real MuJoCo rollout logged the way a robot would log it, plus the transitions it should give
rcfd::Dataset write_robot_log(const std::string& path, int steps, size_t action_size = 3) {
  rcfd::MujocoEnv env("hopper");
  rosbag::Bag bag(path, rosbag::bagmode::Write);
  auto policy = rcfd::random_policy(3, 1);
  rcfd::Dataset truth;
  rcfd::VecD obs = env.reset(5), next(11), a;
  double T = 10.0;
  uint32_t ep = 0, st = 0;
  bag.write("joint_states", ros::Time(T), joint_state(env, false));
  for (int k = 0; k < steps; ++k) {
    policy(obs, a);
    std_msgs::Float64MultiArray cmd;
    cmd.data.assign(a.data(), a.data() + a.size());
    cmd.data.resize(action_size, 0.0);
    bag.write("rcfd/command", ros::Time(T + 0.001), cmd);
    const rcfd::StepResult r = env.step(a, next);
    std_msgs::Float64 rew;
    rew.data = r.reward;
    bag.write("rcfd/reward", ros::Time(T + 0.002), rew);
    bag.write("joint_states", ros::Time(T + 0.003), joint_state(env, k % 3 == 1));  // order changes: by name
    truth.push(obs.cast<float>(), a.cast<float>(), static_cast<float>(r.reward), next.cast<float>(), r.terminated,
               r.truncated, ep, st++);
    T += env.dt();
    obs = next;
    if (r.terminated || r.truncated) {
      rcfd_msgs::EpisodeStats es;
      es.terminated = r.terminated;
      es.truncated = r.truncated;
      bag.write("rcfd/episode", ros::Time(T + 0.004), es);
      obs = env.reset(100 + ep);
      bag.write("joint_states", ros::Time(T + 0.005), joint_state(env, false));
      ++ep;
      st = 0;
      T += 0.01;
    }
  }
  bag.close();
  truth.shrink();
  return truth;
}
}  // namespace

TEST(RawLog, AlignsJointStatesCommandsAndRewardsIntoTransitions) {
  const fs::path dir = tmp_dir();
  const std::string p = (dir / "robot.bag").string();
  const rcfd::Dataset truth = write_robot_log(p, 120);
  BagReport rep;
  const rcfd::Dataset d = rcfd_ros::read_raw_log_bag(p, "hopper", {}, &rep);
  ASSERT_EQ(d.size(), truth.size());
  EXPECT_TRUE(d.obs.isApprox(truth.obs, 1e-6f));
  EXPECT_TRUE(d.next_obs.isApprox(truth.next_obs, 1e-6f));
  EXPECT_EQ(d.act, truth.act);
  EXPECT_EQ(d.rew, truth.rew);
  EXPECT_EQ(d.terminal, truth.terminal);
  EXPECT_EQ(d.episode, truth.episode);
  EXPECT_GE(d.num_episodes(), 2u) << "the random hopper falls within 120 steps";
  bool drift_reported = false;
  for (const auto& f : rep.findings) drift_reported |= f.message.find("joint names or order changed") != std::string::npos;
  EXPECT_TRUE(drift_reported);
  EXPECT_TRUE(rep.ok());
  fs::remove_all(dir);
}

TEST(RawLog, RefusesMissingJointsTopicsAndWrongActionSizes) {
  const fs::path dir = tmp_dir();
  const std::string wrong = (dir / "wrong_action.bag").string();
  write_robot_log(wrong, 5, 4);
  try {
    rcfd_ros::read_raw_log_bag(wrong, "hopper");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("topic rcfd/command, message 0: 4 action values, expected 3"), std::string::npos) << e.what();
  }
  // the walker needs joints the hopper log does not have
  const std::string ok = (dir / "hopper.bag").string();
  write_robot_log(ok, 5);
  try {
    rcfd_ros::read_raw_log_bag(ok, "walker2d");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("joint 'thigh_left_joint' missing"), std::string::npos) << e.what();
  }
  rcfd_ros::RawLogTopics t;
  t.reward = "reward_typo";
  try {
    rcfd_ros::read_raw_log_bag(ok, "hopper", t);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("missing topic reward_typo"), std::string::npos) << e.what();
  }
  fs::remove_all(dir);
}
