// The robot in rviz without rviz: every link of robot_description reaches /tf from odom (the truth
// and the repaired ghost), every MarkerArray of diagnosis_markers colours each link as the diagnosis
// of the same stamp flags its joints' channels (the joint -> link map read here from the URDF, not
// from the node's code), the stuck channel's link turns red, and the ghost's JointState carries
// the repaired value of every channel and the truth of the rest.
#include <gtest/gtest.h>
#include <rcfd_msgs/Diagnosis.h>
#include <rcfd_ros/joint_state_map.h>
#include <ros/ros.h>
#include <sensor_msgs/JointState.h>
#include <tf2_ros/transform_listener.h>
#include <urdf/model.h>
#include <visualization_msgs/MarkerArray.h>

#include <algorithm>
#include <map>
#include <mutex>
#include <set>
#include <string>

namespace {

struct Seen {
  std::mutex mu;
  std::map<ros::Time, rcfd_msgs::Diagnosis> diagnoses;
  std::map<ros::Time, visualization_msgs::MarkerArray> markers;
  std::map<ros::Time, sensor_msgs::JointState> ghost, truth;
};

TEST(View, FramesMarkersAndGhostFollowTheDiagnosis) {
  ros::NodeHandle nh;
  std::string xml;
  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(30);
  while (!nh.getParam("robot_description", xml) && ros::WallTime::now() < deadline) ros::WallDuration(0.1).sleep();
  urdf::Model model;
  ASSERT_TRUE(model.initString(xml)) << "robot_description";
  std::map<std::string, std::string> link_of;  // joint -> the link its marker sits on
  for (const auto& [name, joint] : model.joints_) link_of[name] = joint->child_link_name;
  for (const char* root_joint : {"rootx", "rootz", "rooty"}) link_of[root_joint] = model.getRoot()->name;

  Seen seen;
  auto keep = [&seen](auto& map) {
    return [&seen, &map](const auto& msg) {
      std::lock_guard<std::mutex> lock(seen.mu);
      map.emplace(msg->header.stamp, *msg);
    };
  };
  auto keep_markers = [&seen](const visualization_msgs::MarkerArray::ConstPtr& m) {
    if (m->markers.empty()) return;
    std::lock_guard<std::mutex> lock(seen.mu);
    seen.markers.emplace(m->markers.front().header.stamp, *m);
  };
  ros::Subscriber s1 = nh.subscribe<rcfd_msgs::Diagnosis>("rcfd/diagnosis", 100000, keep(seen.diagnoses));
  ros::Subscriber s2 = nh.subscribe<visualization_msgs::MarkerArray>("rcfd/diagnosis_markers", 100000, keep_markers);
  ros::Subscriber s3 = nh.subscribe<sensor_msgs::JointState>("rcfd/repaired_joint_states", 100000, keep(seen.ghost));
  ros::Subscriber s4 = nh.subscribe<sensor_msgs::JointState>("joint_states_raw", 100000, keep(seen.truth));
  ros::AsyncSpinner spinner(2);
  spinner.start();

  // every link, truth and ghost, from odom
  tf2_ros::Buffer buffer;
  tf2_ros::TransformListener listener(buffer);
  for (const auto& [name, link] : model.links_)
    for (const std::string prefix : {"", "repaired/"}) {
      std::string why;
      EXPECT_TRUE(buffer.canTransform("odom", prefix + name, ros::Time(0), ros::Duration(30), &why))
          << prefix + name << ": " << why;
    }

  // enough matched states
  const ros::WallTime until = ros::WallTime::now() + ros::WallDuration(60);
  for (;;) {
    size_t matched = 0;
    {
      std::lock_guard<std::mutex> lock(seen.mu);
      for (const auto& [stamp, m] : seen.markers) matched += seen.diagnoses.count(stamp) && seen.ghost.count(stamp);
    }
    if (matched >= 300 || ros::WallTime::now() > until) break;
    ros::WallDuration(0.1).sleep();
  }
  spinner.stop();
  std::lock_guard<std::mutex> lock(seen.mu);
  size_t matched = 0, red_thigh = 0, green = 0, repaired_values = 0;
  for (const auto& [stamp, m] : seen.markers) {
    const auto d = seen.diagnoses.find(stamp);
    if (d == seen.diagnoses.end()) continue;
    ++matched;
    std::set<std::string> red_links;
    for (const auto& c : d->second.channels)
      if (c.corrupted) red_links.insert(link_of.at(c.name.substr(0, c.name.rfind('/'))));
    size_t spheres = 0;
    for (const auto& mk : m.markers) {
      if (mk.ns != "joints") continue;
      ++spheres;
      const bool red = mk.color.r > 0.5f && mk.color.g < 0.5f;
      EXPECT_EQ(red, red_links.count(mk.header.frame_id) > 0) << mk.header.frame_id << " at " << stamp;
      red_thigh += red && mk.header.frame_id == "thigh";
      green += !red;
    }
    EXPECT_EQ(spheres, model.links_.size());
    // the ghost: the repaired value of every channel, the truth of the rest
    const auto g = seen.ghost.find(stamp);
    const auto t = seen.truth.find(stamp);
    if (g == seen.ghost.end() || t == seen.truth.end()) continue;
    EXPECT_EQ(g->second.name, t->second.name);
    std::set<std::string> positions;
    for (const auto& c : d->second.channels) {
      const std::string joint = c.name.substr(0, c.name.rfind('/'));
      const bool position = c.name.substr(c.name.rfind('/') + 1) == "position";
      const long j = rcfd_ros::joint_index(g->second, joint);
      ASSERT_GE(j, 0) << joint;
      const double v = (position ? g->second.position : g->second.velocity)[static_cast<size_t>(j)];
      EXPECT_NEAR(v, c.repaired, 1e-6) << c.name << " at " << stamp;
      if (position) positions.insert(joint);
      repaired_values += c.corrupted && std::abs(c.repaired - c.observed) > 1e-6;
    }
    for (size_t j = 0; j < t->second.name.size(); ++j) {
      if (!positions.count(t->second.name[j])) {
        EXPECT_EQ(g->second.position[j], t->second.position[j]) << t->second.name[j];
      }
    }
  }
  EXPECT_GE(matched, 300u) << "marker arrays matched to a diagnosis";
  EXPECT_GT(red_thigh, matched / 2) << "the stuck thigh_joint/position: its link red in most states";
  EXPECT_GT(green, 0u);
  EXPECT_GT(repaired_values, 0u) << "flagged channels whose repaired value differs from the received one";
}

}  // namespace

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_view");
  return RUN_ALL_TESTS();
}
