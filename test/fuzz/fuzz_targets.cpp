// rcfd fuzz targets (see fuzz_targets.h). Paths of the shipped files come from the build:
// RCFD_CONFIG_DIR (config/, for the defaults file a robot file names) and RCFD_SHIPPED_BUNDLE
// (bags/hopper-rcfd.rcfd, the policy the joint-state target serves).
#include "fuzz_targets.h"

#include <rcfd_core/data/bundle.h>
#include <rcfd_core/env/env.h>
#include <rcfd_core/pipeline/registry.h>
#include <rcfd_core/pipeline/train.h>
#include <rcfd_core/serving/policy.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>

#include "rcfd_ros/bag_io.h"
#include "rcfd_ros/joint_state_map.h"

namespace rcfd_fuzz {
namespace {

namespace fs = std::filesystem;

[[noreturn]] void violation(const std::string& target, const std::string& what) {
  throw Violation(std::string("fuzz target ") + target + ": " + what);
}

// a directory of this process for the files the readers open (a reader takes a path, like a user's
// file); the robot files' defaults file is copied in, so `defaults: defaults.yaml` resolves
const fs::path& scratch_dir() {
  static const fs::path dir = [] {
    const char* tmp = std::getenv("TMPDIR");
    fs::path d = fs::path(tmp && *tmp ? tmp : "/tmp") / ("rcfd-fuzz-" + std::to_string(::getpid()));
    fs::create_directories(d);
    fs::copy_file(fs::path(RCFD_CONFIG_DIR) / "defaults.yaml", d / "defaults.yaml",
                  fs::copy_options::overwrite_existing);
    return d;
  }();
  return dir;
}

std::string scratch_file(const char* name, const uint8_t* data, size_t size) {
  const std::string path = (scratch_dir() / name).string();
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) throw std::runtime_error("fuzz: cannot write " + path);
  if (size && std::fwrite(data, 1, size, f) != size) {
    std::fclose(f);
    throw std::runtime_error("fuzz: cannot write " + path);
  }
  std::fclose(f);
  return path;
}

// a refusal must say which file (or topic) it is about
void check_refusal(const char* target, const std::exception& e, const std::string& names) {
  if (dynamic_cast<const Violation*>(&e)) throw;
  const std::string what = e.what();
  if (what.find(names) == std::string::npos) violation(target, "a refusal that does not name '" + names + "': " + what);
}

void check_dataset(const char* target, const rcfd::Dataset& d, bool clean) {
  const auto n = d.size();
  const auto od = static_cast<Eigen::Index>(d.info.observation_names.size());
  const auto ad = static_cast<Eigen::Index>(d.info.action_names.size());
  auto dims = [&](const char* what, const rcfd::MatF& m, Eigen::Index rows) {
    if (m.rows() != rows || m.cols() < n)
      violation(target, std::string(what) + " is " + std::to_string(m.rows()) + "x" + std::to_string(m.cols()) +
                            " for " + std::to_string(n) + " transitions of " + std::to_string(rows) + " values");
    if (clean && !m.leftCols(n).allFinite())
      violation(target, std::string(what) + " holds a non-finite value in a dataset read without error");
  };
  dims("obs", d.obs, od);
  dims("next_obs", d.next_obs, od);
  dims("act", d.act, ad);
  dims("rew", d.rew, 1);
  const auto un = static_cast<size_t>(n);
  if (d.terminal.size() < un || d.timeout.size() < un || d.episode.size() < un || d.step.size() < un)
    violation(target, "per-transition flags shorter than the " + std::to_string(n) + " transitions");
}

void transition_bag(const uint8_t* data, size_t size) {
  const std::string path = scratch_file("input.bag", data, size);
  try {
    rcfd_ros::BagReport report;
    std::vector<rcfd::CorruptionEntry> records;
    const rcfd::Dataset d = rcfd_ros::read_transition_bag(path, &report, &records);
    check_dataset("transition_bag", d, report.ok());
    for (const auto& r : records)
      if (r.index >= static_cast<size_t>(d.size()))
        violation("transition_bag",
                  "a corruption record for transition " + std::to_string(r.index) + " of " + std::to_string(d.size()));
  } catch (const std::exception& e) {
    check_refusal("transition_bag", e, path);
  }
}

void raw_log(const uint8_t* data, size_t size) {
  const std::string path = scratch_file("input-raw.bag", data, size);
  try {
    rcfd_ros::BagReport report;
    const rcfd::Dataset d = rcfd_ros::read_raw_log_bag(path, "hopper", {}, &report);
    check_dataset("raw_log", d, report.ok());
  } catch (const std::exception& e) {
    check_refusal("raw_log", e, path);
  }
}

// Every command is finite and in [-1, 1] (the rule policy_node and `rcfd eval` serve by).
void serve_and_check(const char* target, rcfd::Policy& policy, const rcfd::VecF& obs, int max_repaired) {
  rcfd::VecF act(static_cast<Eigen::Index>(policy.meta().act_names.size()));
  rcfd::serve_command(policy, obs, act, rcfd::CommandRules{max_repaired});
  if (!act.allFinite() || act.cwiseAbs().maxCoeff() > 1.0f)
    violation(target, "a served command outside [-1, 1] or not finite");
  if (const rcfd::RuntimeOutput* d = policy.diagnosis()) {
    if (d->flags.size() != static_cast<size_t>(obs.size()) || d->scores.size() != obs.size())
      violation(target, "a diagnosis whose size is not the observation's");
  }
}

// A bundle reaches the reader as a file. The checksum covers the data and the header, so a mutated
// input is refused there unless the checksum is recomputed; half the inputs get a correct checksum
// (as a file written by a tool that rewrote the header would) so the code behind it is fuzzed too.
std::string with_checksum(const uint8_t* data, size_t size) {
  std::string bytes(reinterpret_cast<const char*>(data), size);
  if (size < 9 || !(data[size - 1] & 1)) return bytes;
  uint64_t n = 0;
  std::memcpy(&n, data, 8);
  if (n < 2 || n > size - 8) return bytes;
  nlohmann::json header = nlohmann::json::parse(bytes.substr(8, n), nullptr, false);
  if (!header.is_object() || !header.contains("__metadata__") || !header["__metadata__"].is_object()) return bytes;
  header["__metadata__"].erase("rcfd.checksum");
  const std::string body = bytes.substr(8 + n);
  header["__metadata__"]["rcfd.checksum"] = rcfd::bundle_checksum(body, header.dump());
  std::string hs = header.dump();
  hs.append((8 - hs.size() % 8) % 8, ' ');
  const uint64_t hn = hs.size();
  std::string out(reinterpret_cast<const char*>(&hn), 8);
  return out + hs + body;
}

void bundle(const uint8_t* data, size_t size) {
  const std::string bytes = with_checksum(data, size);
  const std::string path = scratch_file("input.rcfd", reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
  std::unique_ptr<rcfd::LoadedPolicy> policy;
  try {
    policy = std::make_unique<rcfd::LoadedPolicy>(path);
  } catch (const std::exception& e) {
    check_refusal("bundle", e, path);
    return;
  }
  const auto od = static_cast<Eigen::Index>(policy->meta().obs_names.size());
  rcfd::VecF obs = rcfd::VecF::Zero(od);
  serve_and_check("bundle", *policy, obs, 3);
  for (Eigen::Index i = 0; i < od; ++i) obs(i) = static_cast<float>(data[static_cast<size_t>(i) % size]) / 16.0f - 8.0f;
  serve_and_check("bundle", *policy, obs, 3);
  obs(0) = std::numeric_limits<float>::quiet_NaN();  // a missing channel
  serve_and_check("bundle", *policy, obs, 3);
}

void config(const uint8_t* data, size_t size) {
  const std::string path = scratch_file("robot.yaml", data, size);
  for (const std::string& algo : rcfd::algorithm_names()) {
    try {
      rcfd::load_train_options(path, algo);
    } catch (const std::exception& e) {
      // a refusal names the robot file or the defaults file it names
      const std::string what = e.what();
      if (dynamic_cast<const Violation*>(&e)) throw;
      if (what.find(path) == std::string::npos && what.find("defaults.yaml") == std::string::npos)
        violation("config", "a refusal that names neither the file nor its defaults file: " + what);
    }
  }
  // the same bytes as a robot spec: parsed, or refused naming the file
  try {
    const rcfd::RobotSpec spec = rcfd::load_robot_spec(path);
    if (spec.name.empty()) violation("config", "a robot spec without a name was accepted");
  } catch (const std::invalid_argument& e) {
    if (std::string(e.what()).find("robot spec " + path) == std::string::npos)
      violation("config", std::string("a robot spec refusal that does not name the file: ") + e.what());
  }
}

// Bytes become values the way a fuzzer can steer: small numbers mostly, and NaN, infinities,
// huge values and raw bit patterns
struct Bytes {
  const uint8_t* p;
  size_t n;
  bool empty() const { return n == 0; }
  uint8_t u8() {
    if (!n) return 0;
    --n;
    return *p++;
  }
  double value() {
    const uint8_t k = u8();
    switch (k % 8) {
      case 0:
        return std::numeric_limits<double>::quiet_NaN();
      case 1:
        return (k & 8) ? std::numeric_limits<double>::infinity() : -std::numeric_limits<double>::infinity();
      case 2:
        return (k & 8) ? 1e300 : -1e30;
      case 3: {
        double v = 0;
        for (int i = 0; i < 8; ++i) reinterpret_cast<uint8_t*>(&v)[i] = u8();
        return v;
      }
      default: {
        const auto hi = static_cast<int16_t>((u8() << 8) | u8());
        return hi / 1000.0;
      }
    }
  }
};

// The path of a JointState through policy_node: observation by joint name (non-finite values pass
// to an RCFD policy, which repairs them), the last action from the efforts, the served command.
// The input is a sequence of messages over the hopper's joints (names from the model, unknown
// ones, repeated ones; arrays one value per name or not) with episode resets between them.
void joint_state(const uint8_t* data, size_t size) {
  struct Served {
    rcfd::LoadedPolicy policy{RCFD_SHIPPED_BUNDLE};
    std::vector<std::string> joints;
    std::unique_ptr<rcfd_ros::JointStateMap> map;
    Served() {
      const auto& m = policy.meta();
      joints = rcfd::MujocoEnv(m.env).joint_names();
      map =
          std::make_unique<rcfd_ros::JointStateMap>(m.obs_names, m.act_names, m.gear, m.velocity_clip, "joint_states");
    }
  };
  static Served s;
  const bool rcfd = s.policy.meta().kind == "rcfd";
  s.policy.reset();
  s.policy.set_repair(true);
  Bytes in{data, size};
  rcfd::VecF obs(s.map->obs_dim()), act(s.map->act_dim());
  for (int m = 0; m < 64 && !in.empty(); ++m) {
    const uint8_t op = in.u8();
    if (op % 32 == 0) {
      s.policy.reset();
      continue;
    }
    if (op % 32 == 1) {
      s.policy.set_repair(!(op & 32));
      s.policy.set_stuck_after(op >> 6);
      continue;
    }
    sensor_msgs::JointState js;
    const size_t names = in.u8() % (s.joints.size() + 3);
    for (size_t i = 0; i < names; ++i) {
      const uint8_t k = in.u8();
      if (k < 200)
        js.name.push_back(s.joints[k % s.joints.size()]);
      else if (k < 250)
        js.name.push_back(s.joints[(i + k) % s.joints.size()]);  // names in order, mostly
      else
        js.name.push_back(k == 255 ? "" : "unknown_" + std::to_string(k));
    }
    auto fill = [&](std::vector<double>& v) {
      const uint8_t shape = in.u8();
      size_t len = names;
      if (shape % 16 == 1) len = names + 1;
      if (shape % 16 == 2) len = names ? names - 1 : 0;
      if (shape % 16 == 3) len = 0;
      for (size_t i = 0; i < len; ++i) v.push_back(in.value());
    };
    fill(js.position);
    fill(js.velocity);
    fill(js.effort);
    const std::string problem = s.map->observation(js, obs, rcfd);
    if (!problem.empty()) continue;  // policy_node refuses it with the safe command
    if (rcfd && s.map->action_or_zero(js, act)) s.policy.set_last_action(act);
    serve_and_check("joint_state", s.policy, obs, 3);
  }
}

}  // namespace

const std::vector<Target>& targets() {
  static const std::vector<Target> t = {
      {"transition_bag", "rcfd_ros::read_transition_bag on a bag file", transition_bag},
      {"raw_log", "rcfd_ros::read_raw_log_bag (hopper) on a bag file", raw_log},
      {"bundle", "rcfd::LoadedPolicy on a model bundle file, then three served commands", bundle},
      {"config", "rcfd::load_train_options on a robot file, for every algorithm", config},
      {"joint_state", "JointState messages through policy_node's observation and command path", joint_state},
  };
  return t;
}

const Target& target(const std::string& name) {
  std::string names;
  for (const Target& t : targets()) {
    if (name == t.name) return t;
    names += std::string(names.empty() ? "" : ", ") + t.name;
  }
  throw std::invalid_argument("no fuzz target '" + name + "' (targets: " + names + ")");
}

}  // namespace rcfd_fuzz
