// rcfd_core: reading robot specs (docs/robot_spec.md).
#include "rcfd_core/env/robot_spec.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>

#include "rcfd_embedded_config.h"  // generated from config/robots/*.yaml and config/mjcf/*.xml

namespace rcfd {

namespace fs = std::filesystem;

namespace {

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

const char* embedded(const std::string& path) {
  for (const auto& f : kEmbeddedConfig)
    if (path == f.path) return f.text;
  return nullptr;
}

uint64_t fnv1a(uint64_t h, const std::string& s) {
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

// one map of the spec: reads the keys asked for and refuses the others, naming the file and field
class Section {
 public:
  Section(const YAML::Node& node, const std::string& source, std::string path)
      : node_(node), present_(node.IsDefined() && !node.IsNull()), source_(source), path_(std::move(path)) {
    if (present_ && !node_.IsMap()) fail(path_, "expected a map of fields");
  }
  [[noreturn]] void fail(const std::string& field, const std::string& what) const {
    throw std::invalid_argument("robot spec " + source_ + ": " + (field.empty() ? "" : "field '" + field + "': ") +
                                what);
  }
  std::string field(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }
  bool has(const std::string& key) {
    seen_.insert(key);
    return present_ && node_[key] && !node_[key].IsNull();
  }
  YAML::Node node(const std::string& key) {
    seen_.insert(key);
    return present_ ? node_[key] : YAML::Node();  // a null node: absent
  }
  template <typename T>
  T get(const std::string& key, const T& fallback, const char* expected) {
    if (!has(key)) return fallback;
    try {
      return node_[key].as<T>();
    } catch (const std::exception&) {
      fail(field(key), std::string("expected ") + expected);
    }
  }
  double number(const std::string& key, double fallback, bool positive = false) {
    const double v = get<double>(key, fallback, "a number");
    if (std::isnan(v) || (positive && !(v > 0)))
      fail(field(key), positive ? "expected a number > 0" : "expected a number");
    return v;
  }
  std::vector<std::string> names(const std::string& key) {
    auto v = get<std::vector<std::string>>(key, {}, "a list of joint names");
    std::set<std::string> seen;
    for (const auto& s : v)
      if (!seen.insert(s).second) fail(field(key), "joint '" + s + "' is listed twice");
    return v;
  }
  void refuse_unknown() const {
    if (!present_) return;
    for (auto it = node_.begin(); it != node_.end(); ++it) {
      const auto k = it->first.as<std::string>();
      if (seen_.count(k)) continue;
      std::string known;
      for (const auto& s : seen_) known += (known.empty() ? "" : ", ") + s;
      fail("", "unknown field '" + field(k) + "' (known here: " + known + ")");
    }
  }
  const std::string& source() const { return source_; }

 private:
  YAML::Node node_;
  bool present_;
  const std::string& source_;
  std::string path_;
  std::set<std::string> seen_;
};

RobotSpec::Noise read_noise(Section& parent, const std::string& key) {
  RobotSpec::Noise n;
  Section s(parent.node(key), parent.source(), parent.field(key));
  n.distribution = s.get<std::string>("distribution", n.distribution, "uniform or normal");
  if (n.distribution != "uniform" && n.distribution != "normal")
    s.fail(s.field("distribution"), "expected uniform or normal, got '" + n.distribution + "'");
  n.scale = s.number("scale", 0);
  if (n.scale < 0) s.fail(s.field("scale"), "expected a scale >= 0");
  s.refuse_unknown();
  return n;
}

}  // namespace

std::string RobotSpec::hash_hex() const {
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(hash));
  return buf;
}

std::vector<std::string> builtin_robots() { return {"hopper", "walker2d", "halfcheetah"}; }

bool is_builtin_robot(const std::string& requested, std::string* canonical) {
  std::string n = lower(requested);
  if (auto dash = n.find('-'); dash != std::string::npos) n = n.substr(0, dash);  // "hopper-v2"
  if (n == "half_cheetah" || n == "cheetah") n = "halfcheetah";
  if (n == "walker") n = "walker2d";
  for (const auto& b : builtin_robots())
    if (n == b) {
      if (canonical) *canonical = b;
      return true;
    }
  return false;
}

RobotSpec parse_robot_spec(const std::string& text, const std::string& source, const std::string& dir) {
  RobotSpec r;
  r.source = source;
  r.text = text;
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw std::invalid_argument("robot spec " + source + ": not valid YAML: " + e.what());
  }
  if (!root.IsMap()) throw std::invalid_argument("robot spec " + source + ": expected a map of fields at the top");
  Section top(root, r.source, "");
  r.name = top.get<std::string>("name", "", "a name");
  if (r.name.empty()) top.fail("name", "the robot needs a name (it names the logs and models made from it)");
  for (unsigned char c : r.name)
    if (!(std::isalnum(c) || c == '_' || c == '-'))
      top.fail("name", "'" + r.name + "': use letters, digits, '_' and '-' only (it becomes part of file names)");
  const std::string model = top.get<std::string>("model", "", "a file path");
  r.root_body = top.get<std::string>("root_body", "", "a body name");
  r.frame_skip = top.get<int>("frame_skip", 1, "a whole number of physics steps");
  if (r.frame_skip < 1) top.fail("frame_skip", "expected at least 1 physics step per control step");
  r.max_episode_steps = top.get<int>("max_episode_steps", 1000, "a whole number of control steps");
  if (r.max_episode_steps < 1) top.fail("max_episode_steps", "expected at least 1");
  {
    Section s(top.node("observation"), r.source, "observation");
    r.omit_positions = s.names("omit_positions");
    r.velocity_clip = s.number("velocity_clip", 0);
    if (r.velocity_clip < 0) s.fail(s.field("velocity_clip"), "expected a bound > 0 (or leave it out: no clip)");
    s.refuse_unknown();
  }
  if (top.has("actuators")) {
    const YAML::Node list = top.node("actuators");
    if (!list.IsSequence() || list.size() == 0) top.fail("actuators", "expected a list of {joint, gear}");
    for (size_t i = 0; i < list.size(); ++i) {
      Section s(list[i], r.source, "actuators[" + std::to_string(i) + "]");
      RobotSpec::Actuator a;
      a.joint = s.get<std::string>("joint", "", "a joint name");
      if (a.joint.empty()) s.fail(s.field("joint"), "each actuator names the joint it drives");
      a.gear = s.number("gear", 1, true);
      s.refuse_unknown();
      r.actuators.push_back(a);
    }
  }
  {
    Section s(top.node("reward"), r.source, "reward");
    r.reward_source = s.get<std::string>("source", "terms", "terms or topic");
    if (r.reward_source != "terms" && r.reward_source != "topic")
      s.fail(s.field("source"), "expected terms (computed from the state) or topic (recorded from the robot), got '" +
                                    r.reward_source + "'");
    if (s.has("forward_velocity")) {
      Section f(s.node("forward_velocity"), r.source, s.field("forward_velocity"));
      r.forward_joint = f.get<std::string>("joint", "", "a joint name");
      if (r.forward_joint.empty()) f.fail(f.field("joint"), "name the joint whose velocity is rewarded");
      r.forward_weight = f.number("weight", 1.0);
      f.refuse_unknown();
    }
    if (s.has("pose_cost")) {
      Section c(s.node("pose_cost"), r.source, s.field("pose_cost"));
      r.pose_weight = c.number("weight", 1.0, true);
      const YAML::Node t = c.node("target");
      if (!t || !t.IsMap() || t.size() == 0) c.fail(c.field("target"), "expected a map joint: target position");
      for (auto it = t.begin(); it != t.end(); ++it) {
        const std::string j = it->first.as<std::string>();
        double v = 0;
        try {
          v = it->second.as<double>();
        } catch (const std::exception&) {
          c.fail(c.field("target") + "." + j, "expected a number (the joint's target position)");
        }
        if (!std::isfinite(v)) c.fail(c.field("target") + "." + j, "expected a finite number");
        r.pose_target.emplace_back(j, v);
      }
      c.refuse_unknown();
    }
    r.alive_bonus = s.number("alive_bonus", 0);
    r.control_cost = s.number("control_cost", 0);
    if (r.control_cost < 0) s.fail(s.field("control_cost"), "expected a weight >= 0 (a cost is subtracted)");
    if (r.reward_source == "topic" &&
        (!r.forward_joint.empty() || r.alive_bonus != 0 || r.control_cost != 0 || !r.pose_target.empty()))
      s.fail(s.field("source"), "a reward recorded from the robot (topic) has no reward terms: remove them");
    s.refuse_unknown();
  }
  {
    Section s(top.node("termination"), r.source, "termination");
    if (s.has("healthy_range")) {
      const YAML::Node ranges = s.node("healthy_range");
      if (!ranges.IsMap()) s.fail(s.field("healthy_range"), "expected a map joint: [low, high]");
      for (auto it = ranges.begin(); it != ranges.end(); ++it) {
        RobotSpec::Range g;
        g.joint = it->first.as<std::string>();
        const std::string f = s.field("healthy_range") + "." + g.joint;
        std::vector<double> lh;
        try {
          lh = it->second.as<std::vector<double>>();
        } catch (const std::exception&) {
          s.fail(f, "expected [low, high] (.inf and -.inf for no bound)");
        }
        if (lh.size() != 2 || std::isnan(lh[0]) || std::isnan(lh[1]) || !(lh[0] < lh[1]))
          s.fail(f, "expected [low, high] with low < high");
        g.low = lh[0];
        g.high = lh[1];
        r.healthy_ranges.push_back(g);
      }
    }
    if (s.has("state_limit")) {
      Section l(s.node("state_limit"), r.source, s.field("state_limit"));
      r.state_limit = l.number("bound", 0, true);
      r.state_limit_skip = l.names("skip_positions");
      l.refuse_unknown();
    }
    s.refuse_unknown();
  }
  {
    Section s(top.node("reset_noise"), r.source, "reset_noise");
    r.qpos_noise = read_noise(s, "qpos");
    r.qvel_noise = read_noise(s, "qvel");
    s.refuse_unknown();
  }
  if (top.has("reference_scores")) {
    Section s(top.node("reference_scores"), r.source, "reference_scores");
    r.has_reference = true;
    r.reference_random = s.number("random", 0);
    r.reference_expert = s.number("expert", 100);
    if (!(r.reference_expert > r.reference_random))
      s.fail("reference_scores", "expected expert > random (a normalised score divides by their difference)");
    s.refuse_unknown();
  }
  top.refuse_unknown();

  // the model: an embedded copy for a built-in spec, a file otherwise
  if (!model.empty()) {
    if (dir.rfind("embedded:", 0) == 0) {
      const std::string path = fs::path(dir.substr(9) + "/" + model).lexically_normal().generic_string();
      const char* t = embedded(path);
      if (!t) top.fail("model", "no embedded model " + path);
      r.model_file = model;
      r.model_text = t;
      r.embedded = true;
    } else {
      r.model_file = (fs::path(dir) / model).lexically_normal().string();
      std::error_code ec;
      if (!fs::is_regular_file(r.model_file, ec)) top.fail("model", r.model_file + " is not a file");
      if (fs::file_size(r.model_file, ec) > (64u << 20)) top.fail("model", r.model_file + " is larger than 64 MB");
      std::ifstream in(r.model_file, std::ios::binary);
      if (!in) top.fail("model", "cannot read the model file " + r.model_file);
      std::ostringstream ss;
      ss << in.rdbuf();
      r.model_text = ss.str();
      if (r.model_text.empty()) top.fail("model", "the model file " + r.model_file + " is empty");
    }
  } else if (r.reward_source == "terms" && (!r.forward_joint.empty() || r.alive_bonus != 0 || !r.pose_target.empty())) {
    top.fail("model",
             "reward terms are computed from a simulated model: name the model, or record the reward "
             "from the robot (reward.source: topic)");
  }
  r.hash = fnv1a(fnv1a(14695981039346656037ull, r.text) ^ 0x9e3779b97f4a7c15ull, r.model_text);
  return r;
}

RobotSpec load_robot_spec(const std::string& requested) {
  std::string name;
  const bool file_like = requested.find('/') != std::string::npos ||
                         (requested.size() > 5 && (requested.compare(requested.size() - 5, 5, ".yaml") == 0 ||
                                                   requested.compare(requested.size() - 4, 4, ".yml") == 0));
  if (!file_like && is_builtin_robot(requested, &name)) {
    const char* text = embedded("robots/" + name + ".yaml");
    if (!text) throw std::logic_error("built-in robot " + name + " has no embedded spec");
    return parse_robot_spec(text, "built-in " + name, "embedded:robots");
  }
  if (!file_like) {
    std::string known;
    for (const auto& b : builtin_robots()) known += (known.empty() ? "" : ", ") + b;
    throw std::invalid_argument("unknown robot '" + requested + "': expected a built-in robot (" + known +
                                ") or a robot spec file (.yaml, docs/robot_spec.md)");
  }
  std::ifstream in(requested, std::ios::binary);
  if (!in) throw std::invalid_argument("robot spec " + requested + ": cannot read the file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_robot_spec(ss.str(), requested, fs::path(requested).parent_path().string());
}

}  // namespace rcfd
