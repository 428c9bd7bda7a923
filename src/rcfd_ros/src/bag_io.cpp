// rcfd_ros: transition bag I/O.
#include "rcfd_ros/bag_io.h"

#include <rcfd_core/env/env.h>
#include <rcfd_msgs/CorruptionRecord.h>
#include <rcfd_msgs/DatasetInfo.h>
#include <rcfd_msgs/Transition.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/JointState.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include "rcfd_ros/transition_assembler.h"

namespace rcfd_ros {

namespace {
[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw std::runtime_error("bag " + path + ": " + what);
}

bool all_finite(const std::vector<float>& v) {
  for (float x : v)
    if (!std::isfinite(x)) return false;
  return true;
}
}  // namespace

void write_transition_bag(const std::string& path, const rcfd::Dataset& d, double dt, const std::string& compression,
                          const std::vector<rcfd::CorruptionEntry>* records) {
  if (d.obs.cols() != d.size()) throw std::invalid_argument("write_transition_bag: dataset not shrunk");
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  try {
    rosbag::Bag bag;
    bag.open(tmp, rosbag::bagmode::Write);
    if (compression == "bz2")
      bag.setCompression(rosbag::compression::BZ2);
    else if (compression == "lz4")
      bag.setCompression(rosbag::compression::LZ4);
    else if (compression != "none")
      throw std::invalid_argument("compression '" + compression + "': expected none, lz4 or bz2");
    const ros::Time t0(1.0);
    rcfd_msgs::DatasetInfo info;
    info.header.stamp = t0;
    info.env = d.info.env;
    info.observation_names = d.info.observation_names;
    info.action_names = d.info.action_names;
    info.action_low = d.info.action_low;
    info.action_high = d.info.action_high;
    info.producer = d.info.producer;
    info.rcfd_version = "0.1.0";
    bag.write(kDatasetInfoTopic, t0, info);
    rcfd_msgs::Transition m;
    for (Eigen::Index i = 0; i < d.size(); ++i) {
      const ros::Time t = t0 + ros::Duration(static_cast<double>(i + 1) * dt);
      m.header.stamp = t;
      m.header.seq = static_cast<uint32_t>(i);
      m.episode = d.episode[static_cast<size_t>(i)];
      m.step = d.step[static_cast<size_t>(i)];
      m.observation.assign(d.obs.col(i).data(), d.obs.col(i).data() + d.obs.rows());
      m.action.assign(d.act.col(i).data(), d.act.col(i).data() + d.act.rows());
      m.reward = d.rew(0, i);
      m.next_observation.assign(d.next_obs.col(i).data(), d.next_obs.col(i).data() + d.next_obs.rows());
      m.terminal = d.terminal[static_cast<size_t>(i)];
      m.timeout = d.timeout[static_cast<size_t>(i)];
      bag.write(kTransitionTopic, t, m);
    }
    if (records) {
      // in stamp order (a stable sort keeps each transition's records in the caller's order):
      // rosbag reads a topic in time order, and records written out of it make every read
      // decompress another chunk (minutes for the sensor protocol's two interleaved sequences)
      std::vector<const rcfd::CorruptionEntry*> order;
      order.reserve(records->size());
      for (const auto& e : *records) order.push_back(&e);
      std::stable_sort(order.begin(), order.end(), [](const rcfd::CorruptionEntry* a, const rcfd::CorruptionEntry* b) {
        return a->index < b->index;
      });
      rcfd_msgs::CorruptionRecord r;
      for (const rcfd::CorruptionEntry* ep : order) {
        const rcfd::CorruptionEntry& e = *ep;
        if (e.index >= static_cast<uint32_t>(d.size()))
          throw std::invalid_argument("corruption record for transition " + std::to_string(e.index) + " of " +
                                      std::to_string(d.size()));
        r.header.stamp = t0 + ros::Duration(static_cast<double>(e.index + 1) * dt);
        r.index = e.index;
        r.field = e.field;
        r.mode = e.mode;
        r.dims = e.dims;
        r.clean_values = e.clean;
        r.corrupted_values = e.corrupted;
        bag.write(kCorruptionTopic, r.header.stamp, r);
      }
    }
    bag.close();
  } catch (const std::exception& e) {
    std::remove(tmp.c_str());
    throw std::runtime_error("cannot write bag " + path + ": " + e.what());
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw std::runtime_error("cannot rename " + tmp + " to " + path);
  }
}

namespace {

// the bag's one rcfd_msgs/DatasetInfo
rcfd::DatasetInfo read_dataset_info(rosbag::Bag& bag, const std::string& path) {
  rosbag::View info_view(bag, rosbag::TopicQuery(std::vector<std::string>{kDatasetInfoTopic}));
  for (const rosbag::MessageInstance& mi : info_view) {
    auto info = mi.instantiate<rcfd_msgs::DatasetInfo>();
    if (!info)
      fail(path, std::string("topic ") + kDatasetInfoTopic + ": message 0 is not rcfd_msgs/DatasetInfo (type " +
                     mi.getDataType() + ")");
    rcfd::DatasetInfo out;
    out.env = info->env;
    out.observation_names = info->observation_names;
    out.action_names = info->action_names;
    out.action_low = info->action_low;
    out.action_high = info->action_high;
    out.producer = info->producer;
    return out;
  }
  fail(path, std::string("missing topic ") + kDatasetInfoTopic + " (expected one rcfd_msgs/DatasetInfo)");
}

// the corruption records of a dataset of `size` transitions
std::vector<rcfd::CorruptionEntry> read_corruption_records(rosbag::Bag& bag, const std::string& path,
                                                           Eigen::Index size) {
  std::vector<rcfd::CorruptionEntry> records;
  rosbag::View rv(bag, rosbag::TopicQuery(std::vector<std::string>{kCorruptionTopic}));
  size_t ri = 0;
  for (const rosbag::MessageInstance& mi : rv) {
    auto r = mi.instantiate<rcfd_msgs::CorruptionRecord>();
    const std::string w = std::string("topic ") + kCorruptionTopic + ", message " + std::to_string(ri++);
    if (!r) fail(path, w + ": not rcfd_msgs/CorruptionRecord (type " + mi.getDataType() + ")");
    if (r->index >= static_cast<uint32_t>(size) || r->dims.size() != r->clean_values.size() ||
        r->dims.size() != r->corrupted_values.size())
      fail(path, w + ": index " + std::to_string(r->index) + " or dims/values sizes inconsistent");
    records.push_back({r->index, r->field, r->mode, r->dims, r->clean_values, r->corrupted_values});
  }
  return records;
}

}  // namespace

namespace {
rcfd::Dataset transition_bag_body(const std::string& path, BagReport* report,
                                  std::vector<rcfd::CorruptionEntry>* records) {
  BagReport local;
  BagReport& rep = report ? *report : local;
  rep = BagReport{};
  check_bag_structure(path);
  rosbag::Bag bag;
  try {
    bag.open(path, rosbag::bagmode::Read);
  } catch (const std::exception& e) {
    fail(path, std::string("cannot open: ") + e.what());
  }
  rcfd::Dataset d;
  d.info = read_dataset_info(bag, path);
  const size_t od = d.info.observation_names.size(), ad = d.info.action_names.size();
  if (od == 0 || ad == 0)
    fail(path, std::string("topic ") + kDatasetInfoTopic + ": empty observation_names or action_names");
  rosbag::View view(bag, rosbag::TopicQuery(std::vector<std::string>{kTransitionTopic}));
  const size_t n = view.size();
  if (n == 0) fail(path, std::string("missing topic ") + kTransitionTopic + " (no rcfd_msgs/Transition messages)");
  d.reset(static_cast<int>(od), static_cast<int>(ad), static_cast<Eigen::Index>(n));
  size_t idx = 0;
  ros::Time last_t, first_t;
  int64_t last_ep = -1, last_step = -1;
  bool last_ended = true;
  size_t nan_count = 0, time_back = 0, gaps = 0, unended = 0;
  Eigen::VectorXf o(od), a(ad), o2(od);
  const std::string where = std::string("topic ") + kTransitionTopic + ", message ";
  for (const rosbag::MessageInstance& mi : view) {
    auto m = mi.instantiate<rcfd_msgs::Transition>();
    if (!m) fail(path, where + std::to_string(idx) + ": not rcfd_msgs/Transition (type " + mi.getDataType() + ")");
    if (m->observation.size() != od || m->next_observation.size() != od || m->action.size() != ad)
      fail(path, where + std::to_string(idx) + ": observation/next_observation/action sizes " +
                     std::to_string(m->observation.size()) + "/" + std::to_string(m->next_observation.size()) + "/" +
                     std::to_string(m->action.size()) + ", expected " + std::to_string(od) + "/" + std::to_string(od) +
                     "/" + std::to_string(ad) + " from DatasetInfo");
    if (!all_finite(m->observation) || !all_finite(m->next_observation) || !all_finite(m->action) ||
        !std::isfinite(m->reward)) {
      if (nan_count++ < 5) rep.findings.push_back({"error", where + std::to_string(idx) + ": NaN or Inf value"});
    }
    // the view is ordered by record time; the header stamps must not go backwards either
    if (idx > 0 && m->header.stamp < last_t && time_back++ < 5)
      rep.findings.push_back({"warning", where + std::to_string(idx) + ": header stamp goes backwards"});
    const int64_t ep = m->episode, st = m->step;
    if (ep != last_ep) {
      if (!last_ended && last_ep >= 0) ++unended;
      if (st != 0 && gaps++ < 5)
        rep.findings.push_back({"warning", where + std::to_string(idx) + ": episode " + std::to_string(ep) +
                                               " starts at step " + std::to_string(st)});
    } else if (st != last_step + 1 && gaps++ < 5) {
      rep.findings.push_back({"warning", where + std::to_string(idx) + ": step " + std::to_string(st) +
                                             " follows step " + std::to_string(last_step)});
    } else if (last_ended && gaps++ < 5) {
      rep.findings.push_back(
          {"warning", where + std::to_string(idx) + ": episode " + std::to_string(ep) + " continues after its end"});
    }
    for (size_t i = 0; i < od; ++i) {
      o(static_cast<Eigen::Index>(i)) = m->observation[i];
      o2(static_cast<Eigen::Index>(i)) = m->next_observation[i];
    }
    for (size_t i = 0; i < ad; ++i) a(static_cast<Eigen::Index>(i)) = m->action[i];
    d.push(o, a, m->reward, o2, m->terminal, m->timeout, m->episode, m->step);
    last_ep = ep;
    last_step = st;
    last_ended = m->terminal || m->timeout;
    if (idx == 0) {
      rep.duration_s = 0;
      first_t = m->header.stamp;
    }
    rep.duration_s = (mi.getTime() - view.getBeginTime()).toSec();
    last_t = m->header.stamp;
    ++idx;
  }
  if (!last_ended) ++unended;
  if (idx > 1) rep.dt = (last_t - first_t).toSec() / static_cast<double>(idx - 1);
  d.shrink();
  if (records) *records = read_corruption_records(bag, path, d.size());
  rep.messages = idx + 1;
  if (nan_count > 0) rep.findings.push_back({"error", std::to_string(nan_count) + " transitions hold NaN or Inf"});
  if (time_back > 0) rep.findings.push_back({"warning", std::to_string(time_back) + " messages go back in time"});
  if (unended > 0)
    rep.findings.push_back(
        {"warning", std::to_string(unended) + " episodes end without a terminal or timeout flag (cut logs)"});
  return d;
}

rcfd::Dataset raw_log_bag_body(const std::string& path, const std::string& env_name, const RawLogTopics& topics,
                               BagReport* report) {
  BagReport local;
  BagReport& rep = report ? *report : local;
  rep = BagReport{};
  TransitionAssembler as(env_name);
  check_bag_structure(path);
  rosbag::Bag bag;
  try {
    bag.open(path, rosbag::bagmode::Read);
  } catch (const std::exception& e) {
    fail(path, std::string("cannot open: ") + e.what());
  }
  std::vector<std::string> first_names;
  size_t drift = 0, n_js = 0, n_rew = 0;
  ros::Time first, last;
  rosbag::View view(bag, rosbag::TopicQuery(std::vector<std::string>{topics.joint_states, topics.reward}));
  for (const rosbag::MessageInstance& mi : view) {
    const std::string& topic = mi.getTopic();
    const size_t idx = topic == topics.joint_states ? n_js++ : n_rew++;
    const std::string where = "topic " + topic + ", message " + std::to_string(idx);
    ++rep.messages;
    if (rep.messages == 1) first = mi.getTime();
    last = mi.getTime();
    if (topic == topics.joint_states) {
      auto m = mi.instantiate<sensor_msgs::JointState>();
      if (!m) fail(path, where + ": expected sensor_msgs/JointState, got " + mi.getDataType());
      if (first_names.empty())
        first_names = m->name;
      else if (m->name != first_names && drift++ < 5)
        rep.findings.push_back({"warning", where + ": joint names or order changed (mapped by name)"});
      const std::string problem = as.add_state(*m);
      // a missing joint is a log for another robot (or a wrong remap): nothing can be aligned
      if (problem.find("missing") != std::string::npos)
        fail(path, where + ": " + problem + " (needed by " + env_name + ")");
    } else {
      auto m = mi.instantiate<rcfd_msgs::StepReward>();
      if (!m)
        fail(path, where + ": expected rcfd_msgs/StepReward (stamped like the JointState its step produced), got " +
                       mi.getDataType());
      as.add_reward(*m);
    }
  }
  if (n_js == 0) fail(path, "missing topic " + topics.joint_states + " (sensor_msgs/JointState)");
  if (n_rew == 0) fail(path, "missing topic " + topics.reward + " (rcfd_msgs/StepReward)");
  as.finish();
  const AssemblerStats& s = as.stats();
  if (s.skipped_steps)
    rep.findings.push_back({"warning", std::to_string(s.skipped_steps) +
                                           " steps could not be aligned and were skipped (last: " + s.last_problem +
                                           ")"});
  if (s.invalid_states)
    rep.findings.push_back({"warning", std::to_string(s.invalid_states) + " JointState messages were invalid"});
  if (s.out_of_order_states || s.out_of_order_rewards)
    rep.findings.push_back({"warning", std::to_string(s.out_of_order_states + s.out_of_order_rewards) +
                                           " messages had stamps that go backwards (ignored)"});
  if (drift)
    rep.findings.push_back({"warning", std::to_string(drift) + " JointState messages changed joint names or order"});
  if (s.transitions == 0) rep.findings.push_back({"error", "no transition could be assembled"});
  rep.duration_s = (last - first).toSec();
  rcfd::Dataset d = as.take();
  d.info.producer = "raw log " + path + " (" + std::to_string(s.transitions) + " transitions, " +
                    std::to_string(s.skipped_steps) + " steps skipped, " + std::to_string(s.duplicate_states) +
                    " republished states)";
  return d;
}

// What the rosbag library throws while reading (a broken chunk or index, a compressed stream that
// fails its check, a message that does not deserialise), and an allocation a corrupted length asks
// for, say nothing of the file: the message names it
template <class Body>
rcfd::Dataset naming_the_file(const std::string& path, Body&& body) {
  try {
    return body();
  } catch (const std::exception& e) {
    const std::string what = e.what(), ours = "bag " + path + ": ";
    if (what.compare(0, ours.size(), ours) == 0) throw;
    fail(path, "cannot read: " + what);
  }
}
}  // namespace

rcfd::Dataset read_transition_bag(const std::string& path, BagReport* report,
                                  std::vector<rcfd::CorruptionEntry>* records) {
  return naming_the_file(path, [&] { return transition_bag_body(path, report, records); });
}

rcfd::Dataset read_raw_log_bag(const std::string& path, const std::string& env_name, const RawLogTopics& topics,
                               BagReport* report) {
  return naming_the_file(path, [&] { return raw_log_bag_body(path, env_name, topics, report); });
}

}  // namespace rcfd_ros
