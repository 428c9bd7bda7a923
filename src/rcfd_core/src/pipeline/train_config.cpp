// rcfd_core: reading `rcfd train`'s configuration: a per-robot file that may name a defaults file
// (`defaults: defaults.yaml`, relative to the robot file), the `train` section and the section
// named after the algorithm.
#include <filesystem>
#include <sstream>

#include "config_section.h"
#include "rcfd_core/env/robot_spec.h"
#include "rcfd_core/pipeline/registry.h"
#include "rcfd_core/pipeline/train.h"

namespace fs = std::filesystem;

namespace rcfd {

namespace {

YAML::Node load_yaml(const std::string& path, const std::string& referrer) {
  if (!referrer.empty() && !fs::is_regular_file(path))
    config_error(referrer, "defaults " + path + (fs::exists(path) ? ": not a file" : ": no such file"));
  try {
    return YAML::LoadFile(path);
  } catch (const std::exception& e) {
    config_error(path, e.what());
  }
}

// The robot file over its defaults: the robot's own top-level keys first (e.g. env), then the
// defaults' keys in their order; a section present in both is merged key by key, the robot's
// value winning. The result reads (and prints) like one file holding every key.
YAML::Node with_defaults(const YAML::Node& robot, const std::string& path) {
  if (!robot.IsMap() || !robot["defaults"]) return robot;
  const fs::path dpath = fs::path(path).parent_path() / robot["defaults"].as<std::string>();
  const YAML::Node defaults = load_yaml(dpath.string(), path);
  if (defaults["defaults"]) config_error(dpath.string(), "a defaults file cannot name defaults of its own");
  YAML::Node merged(YAML::NodeType::Map);
  for (auto it = robot.begin(); it != robot.end(); ++it) {
    const auto k = it->first.as<std::string>();
    if (k != "defaults" && !defaults[k]) merged[k] = it->second;
  }
  for (auto it = defaults.begin(); it != defaults.end(); ++it) {
    const auto k = it->first.as<std::string>();
    const YAML::Node over = robot[k];
    if (!over) {
      merged[k] = it->second;
    } else if (over.IsMap() && it->second.IsMap()) {
      YAML::Node sec = YAML::Clone(it->second);
      for (auto o = over.begin(); o != over.end(); ++o) sec[o->first.as<std::string>()] = o->second;
      merged[k] = sec;
    } else {
      merged[k] = over;
    }
  }
  return merged;
}

void read_train_section(const YAML::Node& t, const std::string& path, TrainOptions& o) {
  ConfigSection s(t, path, "train");
  s.key("batch_size", o.batch);
  s.key("eval_every", o.eval_every);
  s.key("eval_episodes", o.eval_episodes);
  s.key("eval_seed", o.eval_seed);
  s.key("checkpoint_every", o.checkpoint_every);
  s.key("log_every", o.log_every);
  s.refuse_unknown();
}

TrainOptions options_of(const std::string& path, const std::string& algo) {
  const AlgorithmEntry& entry = find_algorithm(algo);
  const YAML::Node file = load_yaml(path, "");
  if (!file.IsMap() && !file.IsNull())
    config_error(path, "expected a mapping of sections (env, train, <algorithm>...)");
  if (file.IsMap() && file["defaults"] && !file["defaults"].IsScalar())
    config_error(path, "defaults: expected the name of a defaults file");
  const YAML::Node root = with_defaults(file, path);
  TrainOptions o;
  o.algo = algo;
  entry.defaults(o);
  if (const YAML::Node e = root["env"]) {
    if (!e.IsScalar()) config_error(path, "env: expected a built-in robot's name or a robot spec file");
    o.robot = e.as<std::string>();
    // a spec file is named relative to the config file
    if (!is_builtin_robot(o.robot) && fs::path(o.robot).is_relative())
      o.robot = (fs::path(path).parent_path() / o.robot).lexically_normal().string();
  }
  if (const YAML::Node t = root["train"]) read_train_section(t, path, o);
  if (const YAML::Node a = root[algo]) {
    ConfigSection s(a, path, algo);
    s.key("normalize_obs", o.normalize_obs);
    entry.read_section(s, o);
    s.refuse_unknown();
  }
  if (o.batch <= 0) config_error(path, "train.batch_size must be positive");
  if (o.eval_episodes <= 0) config_error(path, "train.eval_episodes must be positive");
  if (o.iql.num_critics < 1) config_error(path, algo + ".num_critics must be >= 1");
  if (o.iql.quantile < 0 || o.iql.quantile > 1) config_error(path, algo + ".quantile must be in [0, 1]");
  std::ostringstream ss;
  ss << root;
  o.config_text = ss.str();
  return o;
}

}  // namespace

TrainOptions load_train_options(const std::string& path, const std::string& algo) {
  // what yaml-cpp throws for a node of the wrong kind (a section that is a list, a key that is a
  // map) says nothing of the file: the message names it
  try {
    return options_of(path, algo);
  } catch (const std::invalid_argument&) {
    throw;  // config_error's, naming the file; find_algorithm's, naming the algorithm
  } catch (const std::exception& e) {
    config_error(path, e.what());
  }
}

}  // namespace rcfd
