// rcfd_ros: episode_monitor.
#include "rcfd_ros/episode_monitor.h"

#include <rcfd_core/env/env.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "rcfd_ros/joint_state_map.h"

namespace rcfd_ros {

namespace {
constexpr double kSettleSeconds = 1.0;  // wall time between the last episode and the summary
}  // namespace

MonitorScores score(const std::vector<rcfd_msgs::EpisodeStats>& episodes,
                    const std::map<ros::Time, rcfd_msgs::Diagnosis>& diagnoses,
                    const std::map<ros::Time, rcfd_msgs::Fault>& faults,
                    const std::map<ros::Time, sensor_msgs::JointState>& truth, double velocity_clip, ros::Time until) {
  MonitorScores s;
  s.episodes = episodes;
  const auto last = until.isZero() ? diagnoses.end() : diagnoses.upper_bound(until);
  for (auto dit = diagnoses.begin(); dit != last; ++dit) {
    const auto& [t, d] = *dit;
    s.fallbacks += d.fallback;
    s.repaired += d.num_repaired;
    const auto it = faults.find(t);
    static const std::vector<std::string> kNoFault;
    const auto& hit = it != faults.end() ? it->second.channels : kNoFault;
    // errors need only the clean state (a run without an injector scores its false repairs)
    const auto tr = truth.find(t);
    if (tr != truth.end()) {
      for (const auto& c : d.channels) {
        // the true value in observation units, as policy_node converts a JointState; a NaN
        // received value (a dropout) has no error to score
        JointChannel ch;
        double v = 0;
        if (!JointChannel::parse(c.name, ch) || !ch.read(tr->second, velocity_clip, v) || !std::isfinite(c.observed) ||
            !std::isfinite(c.repaired))
          continue;
        const double er = (c.observed - v) * (c.observed - v), eu = (c.repaired - v) * (c.repaired - v);
        s.all.received += er;
        s.all.used += eu;
        ++s.all.n;
        if (std::find(hit.begin(), hit.end(), c.name) != hit.end()) {
          s.faulted.received += er;
          s.faulted.used += eu;
          ++s.faulted.n;
        }
      }
    }
    if (it == faults.end()) continue;  // no fault record: detection is not scored for this state
    ++s.scored_states;
    bool any_hit = false, any_flag = false;
    for (const auto& c : d.channels) {
      const bool truth = std::find(hit.begin(), hit.end(), c.name) != hit.end();
      any_hit |= truth;
      any_flag |= c.corrupted;
      s.channel.tp += truth && c.corrupted;
      s.channel.fp += !truth && c.corrupted;
      s.channel.fn += truth && !c.corrupted;
      s.channel.tn += !truth && !c.corrupted;
    }
    s.message.tp += any_hit && any_flag;
    s.message.fp += !any_hit && any_flag;
    s.message.fn += any_hit && !any_flag;
    s.message.tn += !any_hit && !any_flag;
  }
  return s;
}

EpisodeMonitor::EpisodeMonitor(ros::NodeHandle nh, ros::NodeHandle pnh) : nh_(nh), pnh_(pnh) {
  pnh_.param("episodes", episodes_, 0);
  pnh_.param("output", output_, std::string());
  pnh_.param("label", label_, std::string());
  pnh_.param("truth_topic", truth_topic_, std::string());
  pnh_.param("robot", robot_, std::string());
  if (!truth_topic_.empty() && robot_.empty())
    throw std::invalid_argument(
        "~truth_topic needs ~robot (a built-in robot or a robot spec file: the observation's velocity clip)");
  if (!robot_.empty()) velocity_clip_ = rcfd::load_robot_spec(robot_).velocity_clip;
  if (episodes_ < 0) throw std::invalid_argument("~episodes must be >= 0, got " + std::to_string(episodes_));
  // deep queues: a lockstep chain publishes thousands of messages a second, and a monitor that the
  // machine's load holds back for a moment must score every one of them (with queues of 1000, a
  // live-faults rostest beside the test suite scored 404 states of the 500 it needs)
  constexpr uint32_t kQueue = 100000;
  ep_sub_ = nh_.subscribe("rcfd/episode", 1000, &EpisodeMonitor::on_episode, this);
  dg_sub_ =
      nh_.subscribe<rcfd_msgs::Diagnosis>("rcfd/diagnosis", kQueue, [this](const rcfd_msgs::Diagnosis::ConstPtr& m) {
        std::lock_guard<std::mutex> l(mu_);
        diag_.emplace(m->header.stamp, *m);  // the first diagnosis of a stamp is the one acted on
      });
  ft_sub_ = nh_.subscribe<rcfd_msgs::Fault>("rcfd/faults", kQueue, [this](const rcfd_msgs::Fault::ConstPtr& m) {
    std::lock_guard<std::mutex> l(mu_);
    faults_.emplace(m->header.stamp, *m);
  });
  if (!truth_topic_.empty())
    truth_sub_ = nh_.subscribe<sensor_msgs::JointState>(truth_topic_, kQueue,
                                                        [this](const sensor_msgs::JointState::ConstPtr& m) {
                                                          std::lock_guard<std::mutex> l(mu_);
                                                          truth_.emplace(m->header.stamp, *m);
                                                        });
  ROS_INFO("episode_monitor: %s%s", episodes_ ? (std::to_string(episodes_) + " episodes").c_str() : "until shutdown",
           output_.empty() ? "" : (", summary -> " + output_).c_str());
}

void EpisodeMonitor::on_episode(const rcfd_msgs::EpisodeStats::ConstPtr& m) {
  {
    std::lock_guard<std::mutex> l(mu_);
    if (done_) return;
    if (!eps_.empty() && m->episode <= eps_.back().episode) return;  // the latched repeat
    eps_.push_back(*m);
    std::printf("[monitor]%s episode %u: return %.1f, %u steps, normalised %.1f%s\n",
                label_.empty() ? "" : (" " + label_).c_str(), m->episode, m->return_value, m->length,
                m->normalized_score, m->terminated ? " (fell)" : "");
    std::fflush(stdout);
    if (episodes_ == 0 || static_cast<int>(eps_.size()) < episodes_) return;
    done_ = true;
    end_stamp_ = m->header.stamp;
  }
  // the last states' diagnoses and fault records come on their own topics and may still be on
  // their way (a summary written at once scored 399 of 400 states under load): the summary waits
  settle_ = nh_.createWallTimer(
      ros::WallDuration(kSettleSeconds), [this](const ros::WallTimerEvent&) { finish(); }, /*oneshot=*/true);
}

std::string EpisodeMonitor::summary_json() { return summary().dump(); }

nlohmann::json EpisodeMonitor::summary() {
  std::lock_guard<std::mutex> l(mu_);
  // the states up to the end of the last scored episode (all of them while it runs)
  const MonitorScores s = score(eps_, diag_, faults_, truth_, velocity_clip_, end_stamp_);
  using nlohmann::json;
  json eps = json::array();
  double mr = 0, mn = 0, vr = 0, vn = 0;
  for (const auto& e : s.episodes) {
    eps.push_back({{"episode", e.episode},
                   {"return", e.return_value},
                   {"length", e.length},
                   {"normalized_score", e.normalized_score},
                   {"terminated", static_cast<bool>(e.terminated)}});
    mr += e.return_value;
    mn += e.normalized_score;
  }
  const double n = std::max<size_t>(1, s.episodes.size());
  mr /= n;
  mn /= n;
  for (const auto& e : s.episodes) {
    vr += (e.return_value - mr) * (e.return_value - mr);
    vn += (e.normalized_score - mn) * (e.normalized_score - mn);
  }
  auto conf = [](const Confusion& c) {
    return json{{"tp", c.tp},           {"fp", c.fp},  {"fn", c.fn}, {"tn", c.tn}, {"precision", c.precision()},
                {"recall", c.recall()}, {"f1", c.f1()}};
  };
  json j = {{"label", label_},
            {"episodes", eps},
            {"mean_return", mr},
            {"std_return", std::sqrt(vr / n)},
            {"mean_normalized_score", mn},
            {"std_normalized_score", std::sqrt(vn / n)},
            {"scored_states", s.scored_states},
            {"fallbacks", s.fallbacks},
            {"repaired_channels", s.repaired},
            {"detection", {{"channel", conf(s.channel)}, {"message", conf(s.message)}}}};
  if (!truth_topic_.empty()) {
    auto err = [](const ErrorSums& e) {
      return json{{"values", e.n}, {"rms_received", e.rms_received()}, {"rms_used", e.rms_used()}};
    };
    j["error"] = {{"faulted_channels", err(s.faulted)}, {"all_channels", err(s.all)}};
  }
  return j;
}

void EpisodeMonitor::finish() {
  const nlohmann::json parsed = summary();
  const std::string j = parsed.dump();
  std::printf(
      "[monitor]%s %zu episodes: return %.1f +- %.1f, normalised %.1f +- %.1f; detection per channel P %.3f R %.3f "
      "F1 %.3f, per message P %.3f R %.3f over %llu states; %llu safe-command fallbacks\n",
      label_.empty() ? "" : (" " + label_).c_str(), parsed["episodes"].size(), parsed["mean_return"].get<double>(),
      parsed["std_return"].get<double>(), parsed["mean_normalized_score"].get<double>(),
      parsed["std_normalized_score"].get<double>(), parsed["detection"]["channel"]["precision"].get<double>(),
      parsed["detection"]["channel"]["recall"].get<double>(), parsed["detection"]["channel"]["f1"].get<double>(),
      parsed["detection"]["message"]["precision"].get<double>(), parsed["detection"]["message"]["recall"].get<double>(),
      static_cast<unsigned long long>(parsed["scored_states"].get<uint64_t>()),
      static_cast<unsigned long long>(parsed["fallbacks"].get<uint64_t>()));
  if (parsed.contains("error"))
    std::printf(
        "[monitor]%s error against the truth (RMS, raw units): faulted channels received %.3f, used %.3f; all "
        "channels received %.3f, used %.3f\n",
        label_.empty() ? "" : (" " + label_).c_str(), parsed["error"]["faulted_channels"]["rms_received"].get<double>(),
        parsed["error"]["faulted_channels"]["rms_used"].get<double>(),
        parsed["error"]["all_channels"]["rms_received"].get<double>(),
        parsed["error"]["all_channels"]["rms_used"].get<double>());
  std::fflush(stdout);
  if (!output_.empty()) {
    const std::string tmp = output_ + ".tmp";
    {
      std::ofstream f(tmp);
      if (!f) throw std::runtime_error("~output " + output_ + ": cannot write " + tmp);
      f << j << "\n";
    }
    std::filesystem::rename(tmp, output_);
  }
  ros::shutdown();
}

}  // namespace rcfd_ros
