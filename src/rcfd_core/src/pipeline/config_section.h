// rcfd_core (private): reading one section of a YAML configuration, refusing unknown keys.
#pragma once

#include <yaml-cpp/yaml.h>

#include <set>
#include <stdexcept>
#include <string>

namespace rcfd {

[[noreturn]] inline void config_error(const std::string& path, const std::string& what) {
  throw std::invalid_argument("config " + path + ": " + what);
}

class ConfigSection {
 public:
  ConfigSection(const YAML::Node& node, std::string path, std::string name)
      : node_(node), path_(std::move(path)), name_(std::move(name)) {}
  /// reads `key` into out when present; every key asked for is known
  template <typename T>
  void key(const std::string& key, T& out) {
    seen_.insert(key);
    if (!node_[key]) return;
    try {
      out = node_[key].as<T>();
    } catch (const std::exception& e) {
      config_error(path_, name_ + "." + key + ": " + e.what());
    }
  }
  /// reads the name in `key` into an enumeration through its name and parse functions; a name the
  /// parser refuses is an error naming the key and the choices
  template <typename E>
  void named(const std::string& key, E& out, const char* (*name)(E), E (*parse)(const std::string&)) {
    std::string s = name(out);
    this->key(key, s);
    try {
      out = parse(s);
    } catch (const std::invalid_argument& e) {
      config_error(path_, name_ + "." + key + ": " + e.what());
    }
  }
  /// the node of `key` (undefined when absent), marking the key known
  YAML::Node child(const std::string& key) {
    seen_.insert(key);
    return node_[key];
  }
  /// refuses a key nobody asked for, naming the file, the key and the known ones
  void refuse_unknown() const {
    for (auto it = node_.begin(); it != node_.end(); ++it) {
      const auto k = it->first.as<std::string>();
      if (seen_.count(k)) continue;
      std::string known;
      for (const auto& s : seen_) known += (known.empty() ? "" : ", ") + s;
      config_error(path_, "unknown key " + name_ + "." + k + " (known: " + known + ")");
    }
  }
  [[noreturn]] void error(const std::string& what) const { config_error(path_, what); }
  const std::string& path() const { return path_; }
  const std::string& name() const { return name_; }

 private:
  YAML::Node node_;
  std::string path_, name_;
  std::set<std::string> seen_;
};

}  // namespace rcfd
