// Transition bags: round trip, and clear refusal of bad bags (topic and message index named).
#include <rcfd_msgs/DatasetInfo.h>
#include <rcfd_msgs/Transition.h>
#include <rcfd_ros/bag_io.h>
#include <rosbag/bag.h>

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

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
