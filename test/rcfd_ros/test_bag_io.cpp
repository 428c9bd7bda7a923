// Transition bags: round trip, and clear refusal of bad bags (topic and message index named).
#include <gtest/gtest.h>
#include <rcfd_msgs/DatasetInfo.h>
#include <rcfd_msgs/Transition.h>
#include <rcfd_ros/bag_io.h>
#include <rcfd_ros/transition_assembler.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>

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
  write_raw(missing_info, false,
            [](rosbag::Bag& b) { b.write(rcfd_ros::kTransitionTopic, ros::Time(2), transition(0, 0, 1)); });
  EXPECT_NE(read_error(missing_info).find("missing topic rcfd/dataset_info"), std::string::npos)
      << read_error(missing_info);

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

// ---- raw robot logs: JointState + StepReward, aligned by stamps (never by record time) ----
#include <rcfd_core/env/eval.h>
#include <rcfd_msgs/StepReward.h>
#include <sensor_msgs/JointState.h>
#include <std_msgs/Float64.h>

namespace {
sensor_msgs::JointState joint_state(const rcfd::MujocoEnv& env, const rcfd::VecD& applied, bool reversed,
                                    ros::Time stamp) {
  sensor_msgs::JointState js;
  js.header.stamp = stamp;
  const auto q = env.qpos(), v = env.qvel();
  for (size_t j = 0; j < env.joint_names().size(); ++j) {
    const size_t k = reversed ? env.joint_names().size() - 1 - j : j;
    const std::string& name = env.joint_names()[k];
    js.name.push_back(name);
    js.position.push_back(q(static_cast<Eigen::Index>(k)));
    js.velocity.push_back(v(static_cast<Eigen::Index>(k)));
    double effort = 0;  // gear * applied action on the actuated joints, as sim_node publishes
    for (int a = 0; a < env.act_dim(); ++a)
      if (env.act_names()[static_cast<size_t>(a)] == name) effort = env.gear(a) * std::clamp(applied(a), -1.0, 1.0);
    js.effort.push_back(effort);
  }
  return js;
}

struct RobotLogOptions {
  std::string robot = "hopper";  // a built-in robot or a robot spec file
  int steps = 120;
  long lose_state = -1;  // index of a step whose s' JointState is not in the log
  bool float64_rewards = false;
};

// A real MuJoCo rollout logged the way a robot's raw log arrives: per topic in order, but across
// topics the record times interleave (a reward may be recorded before the state its step
// produced), states are republished with their stamp while the robot waits, joint order varies.
// Returns the transitions it should give (a lost state removes its step and the next one).
rcfd::Dataset write_robot_log(const std::string& path, const RobotLogOptions& o = {}) {
  rcfd::MujocoEnv env(o.robot);
  rosbag::Bag bag(path, rosbag::bagmode::Write);
  auto policy = rcfd::random_policy(env.act_dim(), 1);
  rcfd::Dataset truth;
  truth.reset(env.obs_dim(), env.act_dim(), 16);
  rcfd::VecD obs = env.reset(5), next(env.obs_dim()), a = rcfd::VecD::Zero(env.act_dim());
  double T = 10.0, S = 1.0;  // record time, stamp
  uint32_t ep = 0, st = 0, out_ep = 0, out_st = 0;
  bag.write("joint_states", ros::Time(T), joint_state(env, a, false, ros::Time(S)));
  long skip_next = -1;
  for (int k = 0; k < o.steps; ++k) {
    policy(obs, a);
    a *= 1.5;  // some actions outside [-1, 1]: the log holds what was applied (clipped)
    const rcfd::StepResult r = env.step(a, next);
    S += env.dt();
    rcfd_msgs::StepReward rew;
    rew.header.stamp = ros::Time(S);
    rew.episode = ep;
    rew.step = st;
    rew.reward = r.reward;
    rew.terminal = r.terminated;
    rew.timeout = r.truncated;
    const double reward_at = k % 2 ? T + 0.002 : T + 0.004;  // before or after the state
    if (o.float64_rewards) {
      std_msgs::Float64 f;
      f.data = r.reward;
      bag.write("rcfd/reward", ros::Time(reward_at), f);
    } else {
      bag.write("rcfd/reward", ros::Time(reward_at), rew);
    }
    const auto js = joint_state(env, a, k % 3 == 1, ros::Time(S));  // joint order changes: mapped by name
    if (k != o.lose_state) bag.write("joint_states", ros::Time(T + 0.003), js);
    if (k % 7 == 3) bag.write("joint_states", ros::Time(T + 0.006), js);  // republished, same stamp
    if (k == o.lose_state) {
      skip_next = k + 1;
      if (out_st > 0) ++out_ep;
      out_st = 0;
    } else if (k == skip_next) {
      // the step after a lost state has no proven predecessor
    } else {
      truth.push(obs.cast<float>(), a.cwiseMax(-1.0).cwiseMin(1.0).cast<float>(), static_cast<float>(r.reward),
                 next.cast<float>(), r.terminated, r.truncated, out_ep, out_st++);
    }
    T += env.dt();
    obs = next;
    ++st;
    if (r.terminated || r.truncated) {
      S += env.dt();
      obs = env.reset(100 + ep);
      bag.write("joint_states", ros::Time(T + 0.005), joint_state(env, a, false, ros::Time(S)));
      ++ep;
      st = 0;
      if (truth.size() && out_st > 0) ++out_ep;
      out_st = 0;
      T += 0.01;
    }
  }
  bag.close();
  truth.shrink();
  return truth;
}

void expect_same(const rcfd::Dataset& d, const rcfd::Dataset& truth) {
  ASSERT_EQ(d.size(), truth.size());
  EXPECT_EQ(d.obs, truth.obs);
  EXPECT_EQ(d.next_obs, truth.next_obs);
  EXPECT_TRUE(d.act.isApprox(truth.act, 1e-6f));
  EXPECT_EQ(d.rew, truth.rew);
  EXPECT_EQ(d.terminal, truth.terminal);
  EXPECT_EQ(d.timeout, truth.timeout);
  EXPECT_EQ(d.episode, truth.episode);
  EXPECT_EQ(d.step, truth.step);
}
}  // namespace

TEST(RawLog, AlignsJointStatesAndRewardsByStampIntoTransitions) {
  const fs::path dir = tmp_dir();
  const std::string p = (dir / "robot.bag").string();
  const rcfd::Dataset truth = write_robot_log(p);
  BagReport rep;
  const rcfd::Dataset d = rcfd_ros::read_raw_log_bag(p, "hopper", {}, &rep);
  expect_same(d, truth);
  EXPECT_GE(d.num_episodes(), 2u) << "the random hopper falls within 120 steps";
  bool drift_reported = false;
  for (const auto& f : rep.findings) {
    drift_reported |= f.message.find("joint names or order changed") != std::string::npos;
    EXPECT_EQ(f.message.find("skipped"), std::string::npos) << f.message;
  }
  EXPECT_TRUE(drift_reported);
  EXPECT_TRUE(rep.ok());
  fs::remove_all(dir);
}

TEST(RawLog, ALostStateSkipsTheTwoStepsItBelongsToAndSplitsTheEpisode) {
  const fs::path dir = tmp_dir();
  const std::string p = (dir / "lossy.bag").string();
  RobotLogOptions o;
  o.lose_state = 5;
  const rcfd::Dataset truth = write_robot_log(p, o);
  BagReport rep;
  const rcfd::Dataset d = rcfd_ros::read_raw_log_bag(p, "hopper", {}, &rep);
  expect_same(d, truth);
  bool reported = false;
  for (const auto& f : rep.findings) reported |= f.message.find("2 steps could not be aligned") != std::string::npos;
  EXPECT_TRUE(reported);
  // the importer's output is a valid transition bag (episodes renumbered, steps contiguous)
  const std::string out = (dir / "out.bag").string();
  rcfd_ros::write_transition_bag(out, d, 0.008);
  BagReport rep2;
  const rcfd::Dataset back = rcfd_ros::read_transition_bag(out, &rep2);
  for (const auto& f : rep2.findings) EXPECT_EQ(f.message.find("step"), std::string::npos) << f.message;
  expect_same(back, truth);
  fs::remove_all(dir);
}

TEST(RawLog, TheAssemblerIsIndependentOfArrivalOrderAcrossTopics) {
  // the same log fed with every reward first, then every state: the same transitions
  const fs::path dir = tmp_dir();
  const std::string p = (dir / "robot.bag").string();
  const rcfd::Dataset truth = write_robot_log(p);
  rosbag::Bag bag(p, rosbag::bagmode::Read);
  rcfd_ros::TransitionAssembler as("hopper");
  for (const auto& mi : rosbag::View(bag, rosbag::TopicQuery("rcfd/reward")))
    as.add_reward(*mi.instantiate<rcfd_msgs::StepReward>());
  for (const auto& mi : rosbag::View(bag, rosbag::TopicQuery("joint_states")))
    as.add_state(*mi.instantiate<sensor_msgs::JointState>());
  as.finish();
  expect_same(as.take(), truth);
  EXPECT_GT(as.stats().duplicate_states, 10u);
  fs::remove_all(dir);
}

// a robot of one's own (a URDF and its spec): its raw log imports the same way, and a log of
// another robot is refused naming the joint the spec expects
TEST(RawLog, ImportsTheLogOfARobotFromItsSpec) {
  const fs::path dir = tmp_dir();
  const std::string spec = std::string(RCFD_CONFIG_DIR) + "/robots/planar_arm.yaml";
  const std::string p = (dir / "arm_raw.bag").string();
  RobotLogOptions o;
  o.robot = spec;
  o.steps = 450;  // two time limits (200 steps) inside
  const rcfd::Dataset truth = write_robot_log(p, o);
  rcfd_ros::BagReport rep;
  const rcfd::Dataset d = rcfd_ros::read_raw_log_bag(p, spec, {}, &rep);
  EXPECT_TRUE(rep.ok());
  expect_same(d, truth);
  EXPECT_EQ(d.info.env, "planar_arm");
  EXPECT_EQ(d.info.observation_names,
            (std::vector<std::string>{"shoulder/position", "elbow/position", "shoulder/velocity", "elbow/velocity"}));
  EXPECT_EQ(std::count(d.timeout.begin(), d.timeout.end(), true), 2);
  const std::string hopper = (dir / "hopper_raw.bag").string();
  write_robot_log(hopper, {});
  try {
    rcfd_ros::read_raw_log_bag(hopper, spec);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("topic joint_states, message 0: joint 'shoulder' missing"), std::string::npos)
        << e.what();
  }
  fs::remove_all(dir);
}

TEST(RawLog, RefusesMissingJointsTopicsAndUnstampedRewards) {
  const fs::path dir = tmp_dir();
  const std::string f64 = (dir / "float64_rewards.bag").string();
  RobotLogOptions o;
  o.steps = 5;
  o.float64_rewards = true;
  write_robot_log(f64, o);
  try {
    rcfd_ros::read_raw_log_bag(f64, "hopper");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("topic rcfd/reward, message 0: expected rcfd_msgs/StepReward"),
              std::string::npos)
        << e.what();
  }
  // the walker needs joints the hopper log does not have
  const std::string ok = (dir / "hopper.bag").string();
  o.float64_rewards = false;
  write_robot_log(ok, o);
  try {
    rcfd_ros::read_raw_log_bag(ok, "walker2d");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("topic joint_states, message 0: joint 'thigh_left_joint' missing"),
              std::string::npos)
        << e.what();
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
