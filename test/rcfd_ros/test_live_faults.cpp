// rostest: live faults. Two identical chains sim_node -> fault_injector_node -> policy_node run
// side by side (namespaces on/ and off/), the same seeds and the same faults, with repair on and
// off; each chain's episode_monitor scores detection against rcfd/faults and what the policy acted
// on against the clean states (joint_states_raw), and writes its summary. Detection F1 must clear
// the stated bound, and with repair the values the policy acts on must be closer to the truth than
// the values received, on the faulted channels and over all channels (false repairs included).
// With ~return_gain (faults that hurt this policy, e.g. a stuck or biased channel), the return
// with repair must also beat the return without. Under random noise it need not: the shipped
// policy loses nothing to it (`rcfd eval --obs-noise 0.3 --no-repair` scores as high as clean).
#include <gtest/gtest.h>
#include <ros/ros.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>

#include "serve_probe.h"

namespace {
nlohmann::json read_json(const std::string& path) {
  std::ifstream f(path);
  return nlohmann::json::parse(f);
}
}  // namespace

TEST(LiveFaults, DetectionAboveTheBoundAndRepairBringsTheStateCloserToTheTruth) {
  ros::NodeHandle pnh("~");
  std::string on_path, off_path;
  double min_f1 = 0;
  bool return_gain = false;
  ASSERT_TRUE(pnh.getParam("on_output", on_path));
  ASSERT_TRUE(pnh.getParam("off_output", off_path));
  ASSERT_TRUE(pnh.getParam("min_f1", min_f1));
  ASSERT_TRUE(pnh.getParam("return_gain", return_gain));
  // the launch names the summaries after this run ($(anon run)): one left by an earlier run cannot
  // stand in for this one's, and a monitor may write its summary before this node starts; they
  // go when the test ends, however it ends
  const struct Cleanup {
    std::string a, b;
    ~Cleanup() {
      std::filesystem::remove(a);
      std::filesystem::remove(b);
    }
  } cleanup{on_path, off_path};
  // both simulators start paused; each runs once its monitor is connected to every topic it scores
  // (a monitor that connected late under load scored too few states), as its publishers see it
  std::mutex none;  // the files are written by other processes: nothing to lock here
  for (const std::string ns : {"/on", "/off"}) {
    const std::vector<std::pair<std::string, std::string>> links = {{ns + "/sim", ns + "/rcfd/episode"},
                                                                    {ns + "/sim", ns + "/joint_states_raw"},
                                                                    {ns + "/injector", ns + "/rcfd/faults"},
                                                                    {ns + "/policy", ns + "/rcfd/diagnosis"}};
    std::string missing;
    ASSERT_TRUE(rcfd_test::waited_for(
        none, ns + "/monitor connected to its publishers",
        [&] {
          missing.clear();
          for (const auto& [node, topic] : links) {
            const auto subs = rcfd_test::served_subscribers(node, topic);
            if (std::find(subs.begin(), subs.end(), ns + "/monitor") == subs.end()) missing += " " + topic;
          }
          return missing.empty();
        },
        [&] { return "not yet on" + missing; }, 120.0));
  }
  for (const std::string ns : {"/on", "/off"}) ASSERT_TRUE(rcfd_test::pause_sim(false, ns + "/sim")) << ns << "/sim";
  // each monitor writes its summary at once (a rename), after its last episode
  auto written = [&] {
    return on_path + (std::filesystem::exists(on_path) ? " written, " : " not written, ") + off_path +
           (std::filesystem::exists(off_path) ? " written" : " not written");
  };
  ASSERT_TRUE(rcfd_test::waited_for(
      none, "both monitors' summaries",
      [&] { return std::filesystem::exists(on_path) && std::filesystem::exists(off_path); }, written, 300.0));
  const auto on = read_json(on_path), off = read_json(off_path);
  const auto& c = on["detection"]["channel"];
  ROS_INFO("repair on: return %.1f, %llu states scored, channel P %.3f R %.3f F1 %.3f; repair off: return %.1f",
           on["mean_return"].get<double>(), static_cast<unsigned long long>(on["scored_states"].get<uint64_t>()),
           c["precision"].get<double>(), c["recall"].get<double>(), c["f1"].get<double>(),
           off["mean_return"].get<double>());
  ASSERT_GT(on["scored_states"].get<uint64_t>(), 500u) << "too few diagnoses matched to faults";
  EXPECT_GT(c["tp"].get<uint64_t>() + c["fn"].get<uint64_t>(), 0u) << "the injector corrupted nothing";
  EXPECT_GT(c["f1"].get<double>(), min_f1);
  ASSERT_TRUE(on.contains("error")) << "the monitor did not score against the truth";
  const auto& fe = on["error"]["faulted_channels"];
  const auto& ae = on["error"]["all_channels"];
  ROS_INFO(
      "error against the truth (RMS): faulted channels received %.3f used %.3f; all channels received %.3f used %.3f",
      fe["rms_received"].get<double>(), fe["rms_used"].get<double>(), ae["rms_received"].get<double>(),
      ae["rms_used"].get<double>());
  ASSERT_GT(fe["values"].get<uint64_t>(), 100u);
  EXPECT_LT(fe["rms_used"].get<double>(), fe["rms_received"].get<double>());
  EXPECT_LT(ae["rms_used"].get<double>(), ae["rms_received"].get<double>());
  // repair off: the policy acts on what it received
  EXPECT_EQ(off["error"]["all_channels"]["rms_used"].get<double>(),
            off["error"]["all_channels"]["rms_received"].get<double>());
  if (return_gain) {
    EXPECT_GT(on["mean_return"].get<double>(), off["mean_return"].get<double>());
  }
  // the same episodes ran in both chains
  ASSERT_EQ(on["episodes"].size(), off["episodes"].size());
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_live_faults");
  return RUN_ALL_TESTS();
}
