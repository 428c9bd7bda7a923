// rcfd sweep: specs, plans and ids, the results file, locks (see rcfd_ros/sweep.h).
#include "rcfd_ros/sweep.h"

#include <fcntl.h>
#include <rcfd_core/data/corrupt.h>
#include <rcfd_core/env/robot_spec.h>
#include <rcfd_core/pipeline/registry.h>
#include <rcfd_core/pipeline/train.h>
#include <sys/file.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <random>
#include <set>
#include <sstream>

#ifndef RCFD_VERSION
#define RCFD_VERSION "unknown"
#endif

namespace fs = std::filesystem;

namespace rcfd_sweep {

namespace {

[[noreturn]] void fail(const std::string& where, const std::string& what) { throw SweepError(where + ": " + what); }

// YAML -> JSON: scalars become numbers or booleans where they read as one.
json to_json(const YAML::Node& n) {
  switch (n.Type()) {
    case YAML::NodeType::Map: {
      json j = json::object();
      for (auto it = n.begin(); it != n.end(); ++it) j[it->first.as<std::string>()] = to_json(it->second);
      return j;
    }
    case YAML::NodeType::Sequence: {
      json j = json::array();
      for (const auto& e : n) j.push_back(to_json(e));
      return j;
    }
    case YAML::NodeType::Scalar: {
      const std::string s = n.Scalar();
      if (n.Tag() == "!") return s;  // quoted
      if (s == "true" || s == "false") return s == "true";
      char* end = nullptr;
      errno = 0;
      const long long i = std::strtoll(s.c_str(), &end, 10);
      if (!s.empty() && *end == '\0' && errno == 0) return i;
      const double d = std::strtod(s.c_str(), &end);
      if (!s.empty() && *end == '\0') return d;
      return s;
    }
    default:
      return nullptr;
  }
}

YAML::Node to_yaml(const json& j) {
  if (j.is_object()) {
    YAML::Node n(YAML::NodeType::Map);
    for (auto it = j.begin(); it != j.end(); ++it) n[it.key()] = to_yaml(it.value());
    return n;
  }
  if (j.is_array()) {
    YAML::Node n(YAML::NodeType::Sequence);
    for (const auto& e : j) n.push_back(to_yaml(e));
    return n;
  }
  if (j.is_string()) return YAML::Node(j.get<std::string>());
  if (j.is_boolean()) return YAML::Node(j.get<bool>());
  if (j.is_number_integer()) return YAML::Node(j.get<long long>());
  if (j.is_number()) return YAML::Node(j.get<double>());
  return YAML::Node();
}

// the overrides merged into the robot's file, section by section and key by key
void deep_merge(YAML::Node base, const json& over) {
  for (auto it = over.begin(); it != over.end(); ++it) {
    YAML::Node cur = base[it.key()];
    if (it.value().is_object() && cur && cur.IsMap())
      deep_merge(cur, it.value());
    else
      base[it.key()] = to_yaml(it.value());
  }
}

const std::set<std::string> kTopKeys = {"name",        "results",      "work", "shared", "log_path",
                                        "config_path", "code_version", "run",  "slurm",  "report",
                                        "variants",    "axes",         "grids"};
const std::set<std::string> kRunKeys = {"eval_every", "eval_episodes", "analyze", "attacker_steps"};

json axis_defaults() {
  return {{"log", {"medium-replay"}}, {"element", {"none"}}, {"mode", {"random"}},
          {"protocol", {"riql"}},     {"rate", {0.3}},       {"scale", {1.0}},
          {"corruption_seed", {0}},   {"seed", {0}},         {"matmul", {"fp32"}}};
}

std::string num(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

std::string text_of(const json& v) { return v.is_string() ? v.get<std::string>() : num(v.get<double>()); }

// one point checked and normalised: a clean log drops the corruption axes
json check_point(json p, const std::string& where) {
  const std::string at = where + " (run " + p.dump() + ")";
  for (const char* k : {"robot", "algo", "steps"})
    if (!p.contains(k)) fail(where, std::string("axes: `") + k + "` is required");
  if (!p["robot"].is_string()) fail(at, "robot must be a name");
  if (!p["log"].is_string()) fail(at, "log must be a name");
  if (!p["algo"].is_string()) fail(at, "algo must be a name");
  try {
    rcfd::find_algorithm(p["algo"].get<std::string>());
  } catch (const std::exception& e) {
    fail(at, std::string("algo: ") + e.what());
  }
  if (!p["steps"].is_number_integer() || p["steps"].get<long long>() <= 0) fail(at, "steps must be a positive integer");
  if (!p["seed"].is_number_integer() || p["seed"].get<long long>() < 0) fail(at, "seed must be a non-negative integer");
  if (!p["element"].is_string()) fail(at, "element must be none or a list such as obs or obs,rew");
  // products: float32 (the default, left out of the run's inputs, so that its id is the one it had
  // before the axis existed) or bf16
  if (p["matmul"] != "fp32" && p["matmul"] != "bf16") fail(at, "matmul must be fp32 or bf16");
  if (p["matmul"] == "fp32") p.erase("matmul");
  if (p["element"] == "none") {
    for (const char* k : {"mode", "protocol", "rate", "scale", "corruption_seed"}) p.erase(k);
    return p;
  }
  try {
    rcfd::parse_elements(p["element"].get<std::string>());
    rcfd::parse_protocol(p["protocol"].get<std::string>());
  } catch (const std::exception& e) {
    fail(at, e.what());
  }
  if (p["mode"] != "random" && p["mode"] != "adversarial") fail(at, "mode must be random or adversarial");
  if (!p["rate"].is_number() || p["rate"].get<double>() <= 0 || p["rate"].get<double>() > 1)
    fail(at, "rate must be in (0, 1]");
  if (!p["scale"].is_number() || p["scale"].get<double>() <= 0) fail(at, "scale must be positive");
  if (!p["corruption_seed"].is_number_integer()) fail(at, "corruption_seed must be an integer");
  return p;
}

// the product of the axes, in axis order (the last axis varies fastest)
void product(const json& axes, size_t k, json point, std::vector<json>& out) {
  const auto& names = axis_names();
  if (k == names.size()) {
    out.push_back(point);
    return;
  }
  const std::string& a = names[k];
  if (!axes.contains(a)) {
    product(axes, k + 1, point, out);
    return;
  }
  for (const auto& v : axes[a]) {
    point[a] = v;
    product(axes, k + 1, point, out);
  }
}

json as_list(const json& v) { return v.is_array() ? v : json::array({v}); }

std::string substitute(std::string t, const json& point, const std::string& where) {
  size_t pos;
  while ((pos = t.find('{')) != std::string::npos) {
    const size_t end = t.find('}', pos);
    if (end == std::string::npos) fail(where, "unclosed { in " + t);
    const std::string key = t.substr(pos + 1, end - pos - 1);
    if (!point.contains(key)) fail(where, "{" + key + "} is not an axis of this run");
    t.replace(pos, end - pos + 1, text_of(point[key]));
  }
  return t;
}

std::string slug(std::string s) {
  for (char& c : s)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '.' && c != '-' && c != '_') c = '+';
  return s;
}

}  // namespace

const std::vector<std::string>& axis_names() {
  static const std::vector<std::string> names = {"robot", "log",   "element",         "mode", "protocol",
                                                 "rate",  "scale", "corruption_seed", "algo", "variant",
                                                 "seed",  "steps", "matmul"};
  return names;
}

Spec load_spec(const std::string& path) {
  if (!fs::exists(path)) fail(path, "no such file");
  json root;
  try {
    root = to_json(YAML::LoadFile(path));
  } catch (const YAML::Exception& e) {
    fail(path, e.what());
  }
  if (!root.is_object()) fail(path, "a sweep spec is a map (name, axes, ...)");
  for (auto it = root.begin(); it != root.end(); ++it)
    if (!kTopKeys.count(it.key())) fail(path, "unknown key `" + it.key() + "`");
  Spec s;
  s.path = path;
  if (!root.contains("name") || !root["name"].is_string()) fail(path, "`name` (a string) is required");
  s.name = root["name"];
  if (s.name.empty() || slug(s.name) != s.name) fail(path, "name: letters, digits, '.', '-' and '_' only");
  auto str = [&](const char* k, const std::string& def) {
    if (!root.contains(k)) return def;
    if (!root[k].is_string()) fail(path, std::string("`") + k + "` must be a string");
    return root[k].get<std::string>();
  };
  s.work = str("work", "runs/sweeps/" + s.name);
  s.results = str("results", s.work + "/results.jsonl");
  s.shared = str("shared", "runs/sweeps/shared");
  s.log_path = str("log_path", s.log_path);
  s.config_path = str("config_path", s.config_path);
  s.code_version = root.contains("code_version") ? text_of(root["code_version"]) : "";
  s.run = root.value("run", json::object());
  if (!s.run.is_object()) fail(path, "`run` must be a map");
  for (auto it = s.run.begin(); it != s.run.end(); ++it)
    if (!kRunKeys.count(it.key())) fail(path, "run: unknown key `" + it.key() + "`");
  s.slurm = root.value("slurm", json::object());
  s.report = root.value("report", json::object());
  if (root.contains("variants")) {
    if (!root["variants"].is_object()) fail(path, "variants: a map of name -> config overrides");
    for (auto it = root["variants"].begin(); it != root["variants"].end(); ++it) {
      json v = it.value().is_null() ? json::object() : it.value();
      if (!v.is_object()) fail(path, "variants." + it.key() + ": config overrides (a map of sections)");
      if (slug(it.key()) != it.key()) fail(path, "variants." + it.key() + ": letters, digits, '.', '-' and '_' only");
      s.variants[it.key()] = v;
    }
  }
  if (!root.contains("axes") || !root["axes"].is_object()) fail(path, "`axes` (a map of axis -> values) is required");
  json base = axis_defaults();
  json variant_names = json::array();
  for (const auto& [k, v] : s.variants) variant_names.push_back(k);
  if (variant_names.empty()) variant_names.push_back("default");
  base["variant"] = variant_names;
  auto apply = [&](json& axes, const json& over, const std::string& where) {
    for (auto it = over.begin(); it != over.end(); ++it) {
      if (std::find(axis_names().begin(), axis_names().end(), it.key()) == axis_names().end())
        fail(path, where + ": unknown axis `" + it.key() + "`");
      axes[it.key()] = as_list(it.value());
      if (axes[it.key()].empty()) fail(path, where + "." + it.key() + ": no values");
    }
  };
  apply(base, root["axes"], "axes");
  std::vector<json> grids;
  if (root.contains("grids")) {
    if (!root["grids"].is_array()) fail(path, "grids: a list of axis maps");
    for (size_t g = 0; g < root["grids"].size(); ++g) {
      json axes = base;
      apply(axes, root["grids"][g], "grids[" + std::to_string(g) + "]");
      grids.push_back(axes);
    }
  } else {
    grids.push_back(base);
  }
  std::set<std::string> seen;
  for (const json& axes : grids) {
    std::vector<json> pts;
    product(axes, 0, json::object(), pts);
    for (json& p : pts) {
      p = check_point(p, path);
      const std::string v = p["variant"];
      if (v != "default" && !s.variants.count(v)) fail(path, "variant `" + v + "` is not in `variants`");
      if (seen.insert(p.dump()).second) s.points.push_back(p);
    }
  }
  return s;
}

std::string hash_hex(const std::string& bytes) {
  // FNV-1a, 128 bits (offset basis and prime from the FNV reference)
  unsigned __int128 h = (static_cast<unsigned __int128>(0x6c62272e07bb0142ULL) << 64) | 0x62b821756295c58dULL;
  const unsigned __int128 prime = (static_cast<unsigned __int128>(0x0000000001000000ULL) << 64) | 0x000000000000013BULL;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= prime;
  }
  char buf[33];
  std::snprintf(buf, sizeof buf, "%016llx%016llx", static_cast<unsigned long long>(h >> 64),
                static_cast<unsigned long long>(h));
  return buf;
}

std::string file_hash(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) fail(path, "cannot be read");
  std::ostringstream ss;
  ss << f.rdbuf();
  return hash_hex(ss.str());
}

void write_atomic(const std::string& path, const std::string& text) {
  static std::atomic<int> counter{0};
  const fs::path p(path);
  if (p.has_parent_path()) fs::create_directories(p.parent_path());
  const std::string tmp = path + ".tmp." + std::to_string(::getpid()) + "." + std::to_string(counter++);
  {
    std::ofstream f(tmp, std::ios::binary);
    f << text;
    f.flush();
    if (!f) fail(tmp, "cannot be written");
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp);
    fail(path, "cannot be renamed into place: " + ec.message());
  }
}

void append_line(const std::string& path, const std::string& line) {
  const fs::path p(path);
  if (p.has_parent_path()) fs::create_directories(p.parent_path());
  const int fd = ::open(path.c_str(), O_WRONLY | O_APPEND | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) fail(path, std::string("cannot be opened for appending: ") + std::strerror(errno));
  if (::flock(fd, LOCK_EX) != 0) {
    ::close(fd);
    fail(path, std::string("cannot be locked: ") + std::strerror(errno));
  }
  const std::string data = line + "\n";
  size_t done = 0;
  while (done < data.size()) {
    const ssize_t n = ::write(fd, data.data() + done, data.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      ::close(fd);
      fail(path, std::string("write failed: ") + std::strerror(errno));
    }
    done += static_cast<size_t>(n);
  }
  ::fsync(fd);
  ::close(fd);  // releases the lock
}

std::vector<json> read_results(const std::string& path, int* bad, std::string* first_bad) {
  std::vector<json> out;
  if (bad) *bad = 0;
  std::ifstream f(path);
  if (!f) return out;
  std::string line;
  int n = 0;
  while (std::getline(f, line)) {
    ++n;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    try {
      json j = json::parse(line);
      if (!j.is_object()) throw std::runtime_error("not an object");
      out.push_back(std::move(j));
    } catch (const std::exception&) {
      if (bad && (*bad)++ == 0 && first_bad) *first_bad = path + ":" + std::to_string(n);
    }
  }
  return out;
}

FileLock::~FileLock() { unlock(); }

bool FileLock::try_lock(const std::string& path) {
  unlock();
  const fs::path p(path);
  if (p.has_parent_path()) fs::create_directories(p.parent_path());
  fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) fail(path, std::string("cannot be opened as a lock: ") + std::strerror(errno));
  if (::flock(fd_, LOCK_EX | LOCK_NB) == 0) return true;
  ::close(fd_);
  fd_ = -1;
  return false;
}

void FileLock::lock(const std::string& path) {
  unlock();
  const fs::path p(path);
  if (p.has_parent_path()) fs::create_directories(p.parent_path());
  fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) fail(path, std::string("cannot be opened as a lock: ") + std::strerror(errno));
  while (::flock(fd_, LOCK_EX) != 0)
    if (errno != EINTR) fail(path, std::string("cannot be locked: ") + std::strerror(errno));
}

void FileLock::unlock() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

bool FileLock::held(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDWR | O_CLOEXEC);
  if (fd < 0) return false;
  const bool busy = ::flock(fd, LOCK_EX | LOCK_NB) != 0;
  ::close(fd);
  return busy;
}

size_t results_with_other_defaults(const std::vector<Run>& runs, const std::vector<json>& results) {
  // the hash a result records of its defaults: of the sections the run reads where it has one
  // ("" when the config named no defaults file), else of the whole file; nullptr if neither
  auto recorded = [](const json& r) -> const char* {
    for (const char* k : {"defaults_sections_hash", "defaults_hash"})
      if (r.contains(k) && r[k].is_string()) return k;
    return nullptr;
  };
  std::map<std::string, const json*> latest;  // id -> its latest result that records one
  for (const json& r : results)
    if (r.contains("id") && r["id"].is_string() && recorded(r)) latest[r["id"].get<std::string>()] = &r;
  size_t n = 0;
  for (const Run& r : runs) {
    const auto it = latest.find(r.id);
    if (it == latest.end()) continue;
    const char* k = recorded(*it->second);
    const std::string& now = std::strcmp(k, "defaults_sections_hash") == 0 ? r.defaults_sections_hash : r.defaults_hash;
    if ((*it->second)[k].get<std::string>() != now) ++n;
  }
  return n;
}

std::vector<Run> select_runs(const std::vector<Run>& runs, const std::vector<std::string>& filters) {
  auto text = [](const json& v) { return v.is_string() ? v.get<std::string>() : v.dump(); };
  auto joined = [](const auto& items, const char* sep) {
    std::string out;
    for (const std::string& x : items) out += (out.empty() ? "" : sep) + x;
    return out;
  };
  std::set<std::string> axes;  // every axis some run has
  for (const Run& r : runs)
    for (const auto& [k, v] : r.inputs.items()) axes.insert(k);
  std::vector<Run> out = runs;
  for (const std::string& f : filters) {
    const size_t eq = f.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == f.size())
      throw SweepError("--only " + f + ": expected axis=value[,value...], e.g. algo=iql,riql");
    const std::string axis = f.substr(0, eq);
    if (!axes.count(axis))
      throw SweepError("--only " + f + ": no run has the axis '" + axis + "' (the runs' axes: " + joined(axes, ", ") +
                       ")");
    std::set<std::string> values;
    std::stringstream list(f.substr(eq + 1));
    for (std::string v; std::getline(list, v, ',');)
      if (!v.empty()) values.insert(v);
    std::vector<Run> kept;
    for (const Run& r : out)
      if (r.inputs.contains(axis) && values.count(text(r.inputs[axis]))) kept.push_back(r);
    out = std::move(kept);
  }
  if (out.empty() && !filters.empty())
    throw SweepError("--only " + joined(filters, " ") + ": no run of the spec matches");
  return out;
}

namespace {

// The sections of a configuration that a run of algo reads (rcfd train's options_of: env, train
// and the algorithm's own; the name of the defaults file where asked), canonically emitted
std::string read_sections(const YAML::Node& root, const std::string& algo, bool with_defaults_name = false) {
  YAML::Node used(YAML::NodeType::Map);
  if (with_defaults_name && root["defaults"]) used["defaults"] = root["defaults"];
  for (const char* k : {"env", "train"})
    if (root[k]) used[k] = root[k];
  if (root[algo]) used[algo] = root[algo];
  YAML::Emitter canonical;
  canonical << used;
  return canonical.c_str();
}

}  // namespace

std::vector<Run> plan(const Spec& spec) {
  std::map<std::string, std::string> checksums;
  // key -> the resolved config file and its hashes: the run's sections, its defaults file, the
  // defaults' sections the run reads
  struct Resolved {
    std::string file, config_hash, defaults_hash, defaults_sections_hash;
  };
  std::map<std::string, Resolved> configs;
  std::vector<Run> runs;
  std::set<std::string> ids;
  for (const json& p : spec.points) {
    Run r;
    r.inputs = p;
    const std::string robot = p["robot"], algo = p["algo"], variant = p["variant"];
    r.source_log = substitute(spec.log_path, p, spec.path + ": log_path");
    if (!fs::exists(r.source_log))
      fail(spec.path,
           "log " + r.source_log + " (robot " + robot + ", log " + p["log"].get<std::string>() + "): no such file");
    auto cs = checksums.find(r.source_log);
    if (cs == checksums.end()) cs = checksums.emplace(r.source_log, file_hash(r.source_log)).first;
    r.log_checksum = cs->second;
    r.log = r.source_log;
    if (p["element"] != "none") {
      r.corruption = slug(p["element"].get<std::string>()) + "-" + p["mode"].get<std::string>() + "-" +
                     p["protocol"].get<std::string>() + "-r" + num(p["rate"]) + "-e" + num(p["scale"]) + "-c" +
                     num(p["corruption_seed"]);
      json what = {{"source", r.log_checksum}, {"corruption", r.corruption}, {"rcfd", RCFD_VERSION}};
      if (p["mode"] == "adversarial") {
        what["attacker_steps"] = spec.run.value("attacker_steps", 20000);
        what["attacker"] = "edac-10x3x256";  // rcfd corrupt's attacker (RIQL's EDAC.py)
      }
      r.log = (fs::path(spec.shared) / (robot + "-" + p["log"].get<std::string>() + "-" + r.corruption + "-" +
                                        hash_hex(what.dump()).substr(0, 8) + ".bag"))
                  .string();
    }
    // the robot's configuration with the variant's overrides, its defaults file made absolute
    const std::string cfg_src = substitute(spec.config_path, p, spec.path + ": config_path");
    const std::string key = cfg_src + "\n" + variant + "\n" + algo;
    auto c = configs.find(key);
    if (c == configs.end()) {
      if (!fs::exists(cfg_src)) fail(spec.path, "config " + cfg_src + " (robot " + robot + "): no such file");
      YAML::Node root;
      try {
        root = YAML::LoadFile(cfg_src);
      } catch (const YAML::Exception& e) {
        fail(cfg_src, e.what());
      }
      if (spec.variants.count(variant)) deep_merge(root, spec.variants.at(variant));
      // the id covers what the run reads of the robot's file with the variant merged in (parsed:
      // comments and layout do not count): the name of the defaults file it names, env, train and
      // the algorithm's own section; not the defaults file's content (the defaults are part of
      // the code, like the code covered by code_version, so adding a key with the value the code
      // had before leaves every id as it was), nor the sections of other algorithms
      const std::string config_hash = hash_hex(read_sections(root, algo, true));
      std::string defaults_hash, defaults_sections_hash;
      if (root["defaults"]) {
        const std::string defaults = fs::absolute(fs::path(cfg_src).parent_path() / root["defaults"].as<std::string>())
                                         .lexically_normal()
                                         .string();
        root["defaults"] = defaults;
        YAML::Node d;
        try {
          d = YAML::LoadFile(defaults);
        } catch (const YAML::Exception& e) {
          fail(defaults, e.what());
        }
        YAML::Emitter dem;
        dem << d;
        defaults_hash = hash_hex(dem.c_str());
        defaults_sections_hash = hash_hex(read_sections(d, algo));
      }
      // a robot spec file named relative to the robot's config, likewise
      if (root["env"] && root["env"].IsScalar() && !rcfd::is_builtin_robot(root["env"].as<std::string>()) &&
          fs::path(root["env"].as<std::string>()).is_relative())
        root["env"] =
            fs::absolute(fs::path(cfg_src).parent_path() / root["env"].as<std::string>()).lexically_normal().string();
      YAML::Emitter em;
      em << root;
      const std::string text =
          std::string("# ") + cfg_src + " with variant " + variant + " of " + spec.path + "\n" + em.c_str() + "\n";
      const std::string file = (fs::path(spec.work) / "configs" / (hash_hex(text).substr(0, 16) + ".yaml")).string();
      if (!fs::exists(file)) write_atomic(file, text);
      try {
        rcfd::load_train_options(file, algo);  // refused here, before anything runs, as rcfd train would
      } catch (const std::exception& e) {
        fail(spec.path, "variant " + variant + " on " + cfg_src + " for " + algo + ": " + e.what());
      }
      c = configs.emplace(key, Resolved{file, config_hash, defaults_hash, defaults_sections_hash}).first;
    }
    r.robot_config = cfg_src;
    r.config = c->second.file;
    r.config_hash = c->second.config_hash;
    r.defaults_hash = c->second.defaults_hash;
    r.defaults_sections_hash = c->second.defaults_sections_hash;
    json what = {
        {"inputs", p},
        {"log", r.log_checksum},
        {"config", r.config_hash},
        {"rcfd", RCFD_VERSION},
        {"code_version", spec.code_version},
        {"eval_every", spec.run.value("eval_every", json())},
        {"eval_episodes", spec.run.value("eval_episodes", json())},
        {"analyze", algo == "rcfd" ? spec.run.value("analyze", json()) : json()},
        {"attacker_steps", p.value("mode", "") == "adversarial" ? spec.run.value("attacker_steps", 20000) : 0}};
    r.id = algo + "-" + robot + "-" + slug(p["log"].get<std::string>()) + "-" +
           (r.clean() ? std::string("clean") : r.corruption) + "-" + variant + "-s" + num(p["seed"]) + "-n" +
           num(p["steps"]) + "-" + hash_hex(what.dump()).substr(0, 12);
    r.run_dir = (fs::path(spec.work) / "runs" / r.id).string();
    if (ids.insert(r.id).second) runs.push_back(std::move(r));
  }
  return runs;
}

namespace {
// a non-negative integer written out in full ("3"), else nullopt
std::optional<size_t> count_of(const std::string& s) {
  char* end = nullptr;
  const long v = std::strtol(s.c_str(), &end, 10);
  if (s.empty() || *end != '\0' || v < 0) return std::nullopt;
  return static_cast<size_t>(v);
}
}  // namespace

std::optional<double> metric(const json& result, const std::string& path) {
  const json* cur = &result;
  size_t start = 0;
  while (true) {
    const size_t dot = path.find('.', start);
    const std::string key = path.substr(start, dot == std::string::npos ? std::string::npos : dot - start);
    if (cur->is_array() && key == "tail") {  // a curve's last K points: "eval_curve.tail.3"
      const auto k = count_of(dot == std::string::npos ? std::string() : path.substr(dot + 1));
      if (!k || *k < 1 || *k > cur->size()) return std::nullopt;
      double sum = 0;
      for (size_t i = cur->size() - *k; i < cur->size(); ++i) {
        const json& pt = (*cur)[i];
        if (!pt.is_array() || pt.size() != 2 || !pt[1].is_number()) return std::nullopt;
        sum += pt[1].get<double>();
      }
      return sum / static_cast<double>(*k);
    }
    if (cur->is_array()) {  // an index: "ci95.0"
      const auto i = count_of(key);
      if (!i || *i >= cur->size()) return std::nullopt;
      cur = &(*cur)[*i];
    } else {
      if (!cur->is_object() || !cur->contains(key)) return std::nullopt;
      cur = &(*cur)[key];
    }
    if (dot == std::string::npos) break;
    start = dot + 1;
  }
  if (!cur->is_number()) return std::nullopt;
  return cur->get<double>();
}

namespace {

// an input's value as the table prints it; results of other sweeps' axes read "-"
std::string input_text(const json& r, const std::string& axis) {
  if (axis == "matmul" && r.contains("inputs") && !r["inputs"].contains(axis)) return "fp32";  // its default
  if (!r.contains("inputs") || !r["inputs"].contains(axis)) return "-";
  return text_of(r["inputs"][axis]);
}

bool matches(const json& r, const json& filter) {
  if (!filter.is_object()) return true;
  for (auto it = filter.begin(); it != filter.end(); ++it) {
    const std::string have = input_text(r, it.key());
    bool ok = false;
    for (const auto& v : as_list(it.value())) ok = ok || have == text_of(v);
    if (!ok) return false;
  }
  return true;
}

// values in the order the table asks (order: {axis: [...]}), else numbers numerically, then names
void sort_values(std::vector<std::string>& vals, const json& order) {
  auto rank = [&](const std::string& v) {
    if (order.is_array())
      for (size_t i = 0; i < order.size(); ++i)
        if (text_of(order[i]) == v) return static_cast<long>(i);
    return static_cast<long>(order.is_array() ? order.size() : 0);
  };
  std::stable_sort(vals.begin(), vals.end(), [&](const std::string& a, const std::string& b) {
    if (rank(a) != rank(b)) return rank(a) < rank(b);
    char *ea, *eb;
    const double x = std::strtod(a.c_str(), &ea), y = std::strtod(b.c_str(), &eb);
    const bool na = *ea == '\0' && !a.empty(), nb = *eb == '\0' && !b.empty();
    if (na && nb) return x < y;
    if (na != nb) return na;
    return a < b;
  });
}

struct Stat {
  double mean = 0, sd = 0;
  size_t n = 0;
};

Stat stat(const std::vector<double>& v) {
  Stat s;
  s.n = v.size();
  if (v.empty()) return s;
  for (double x : v) s.mean += x;
  s.mean /= static_cast<double>(v.size());
  if (v.size() > 1) {
    double ss = 0;
    for (double x : v) ss += (x - s.mean) * (x - s.mean);
    s.sd = std::sqrt(ss / static_cast<double>(v.size() - 1));
  }
  return s;
}

std::vector<std::string> string_list(const json& t, const char* key, const std::string& where) {
  std::vector<std::string> out;
  if (!t.contains(key)) return out;
  for (const auto& v : as_list(t[key])) {
    if (!v.is_string()) fail(where, std::string(key) + ": axis names");
    out.push_back(v);
  }
  return out;
}

}  // namespace

std::string markdown_table(const std::vector<json>& results, const json& table, const std::string& where) {
  if (!table.contains("metric") || !table["metric"].is_string()) fail(where, "`metric` (a dotted path) is required");
  const std::string m = table["metric"];
  const std::vector<std::string> rows = string_list(table, "rows", where);
  const std::string col = table.value("columns", "");
  const int digits = table.value("digits", 1);
  const double scale = table.value("scale", 1.0);
  const json filter = table.value("filter", json::object());
  const json order = table.value("order", json::object());
  // cell key (row values joined, column value) -> values
  std::map<std::pair<std::string, std::string>, std::vector<double>> cells;
  std::map<std::string, std::vector<std::string>> row_parts;
  std::vector<std::string> row_keys, col_vals;
  for (const json& r : results) {
    if (!matches(r, filter)) continue;
    const auto v = metric(r, m);
    if (!v) continue;
    std::vector<std::string> parts;
    std::string key;
    for (const auto& a : rows) {
      parts.push_back(input_text(r, a));
      key += parts.back() + "\x1f";
    }
    const std::string c = col.empty() ? std::string() : input_text(r, col);
    if (!row_parts.count(key)) {
      row_parts[key] = parts;
      row_keys.push_back(key);
    }
    if (std::find(col_vals.begin(), col_vals.end(), c) == col_vals.end()) col_vals.push_back(c);
    cells[{key, c}].push_back(*v * scale);
  }
  if (!col.empty()) sort_values(col_vals, order.value(col, json()));
  // rows sorted axis by axis (the first axis outermost)
  std::stable_sort(row_keys.begin(), row_keys.end(), [&](const std::string& a, const std::string& b) {
    for (size_t i = 0; i < rows.size(); ++i) {
      const std::string &x = row_parts[a][i], &y = row_parts[b][i];
      if (x == y) continue;
      std::vector<std::string> two = {x, y};
      sort_values(two, order.value(rows[i], json()));
      return two[0] == x;
    }
    return false;
  });
  std::map<size_t, int> ns;
  for (const auto& [k, v] : cells) ns[v.size()]++;
  size_t common = 0;
  int best = -1;
  for (const auto& [n, count] : ns)
    if (count > best) best = count, common = n;
  std::ostringstream o;
  if (table.contains("title")) o << "**" << table["title"].get<std::string>() << "**";
  o << (table.contains("title") ? " — " : "") << m << " (" << (scale != 1.0 ? "x" + num(scale) + ", " : "")
    << (common == 0   ? std::string("no runs")
        : common == 1 ? std::string("one seed")
                      : "mean ± std over " + std::to_string(common) + " seeds")
    << (ns.size() > 1 ? "; (n) where a cell has another count" : "") << ")\n\n|";
  for (const auto& a : rows) o << " " << a << " |";
  if (col.empty()) {
    o << " " << m << " |";
  } else if (col_vals.empty()) {
    o << " " << col << " |";  // no results yet: one column, as the separator below has
  } else {
    for (const auto& c : col_vals) o << " " << col << " " << c << " |";
  }
  o << "\n|";
  for (size_t i = 0; i < rows.size() + std::max<size_t>(1, col_vals.size()); ++i) o << "---|";
  o << "\n";
  char buf[96];
  for (const auto& k : row_keys) {
    o << "|";
    for (const auto& p : row_parts[k]) o << " " << p << " |";
    for (const auto& c : col_vals) {
      auto it = cells.find({k, c});
      if (it == cells.end()) {
        o << " – |";
        continue;
      }
      const Stat s = stat(it->second);
      if (s.n > 1)
        std::snprintf(buf, sizeof buf, "%.*f ± %.*f", digits, s.mean, digits, s.sd);
      else
        std::snprintf(buf, sizeof buf, "%.*f", digits, s.mean);
      o << " " << buf;
      if (s.n != common) o << " (" << s.n << ")";
      o << " |";
    }
    o << "\n";
  }
  if (row_keys.empty()) o << "| (no results yet) |\n";
  return o.str();
}

std::string markdown_comparison(const std::vector<json>& results, const json& cmp, const std::string& where) {
  if (!cmp.contains("method") || !cmp["method"].is_string())
    fail(where, "`method` (a value of the `by` axis) is required");
  const std::string method = cmp["method"], by = cmp.value("by", std::string("algo"));
  const std::vector<std::string> others = string_list(cmp, "against", where),
                                 cell_axes = string_list(cmp, "cells", where);
  if (others.empty()) fail(where, "`against` (the values to compare with) is required");
  if (cell_axes.empty()) fail(where, "`cells` (the axes that make a cell, e.g. [robot, element]) is required");
  const std::string m = cmp.value("metric", std::string("final_normalized"));
  const json filter = cmp.value("filter", json::object());
  const int resamples = cmp.value("bootstrap", 10000);
  if (resamples < 100) fail(where, "`bootstrap` must be at least 100");
  std::vector<std::string> names = {method};
  names.insert(names.end(), others.begin(), others.end());
  // cell -> method -> values over seeds
  std::map<std::string, std::map<std::string, std::vector<double>>> cells;
  std::map<std::string, std::string> seen;  // cell, method and seed -> the run's id
  for (const json& r : results) {
    if (!matches(r, filter)) continue;
    const std::string who = input_text(r, by);
    if (std::find(names.begin(), names.end(), who) == names.end()) continue;
    const auto v = metric(r, m);
    if (!v) continue;
    std::string key;
    for (const auto& a : cell_axes) key += (key.empty() ? "" : ", ") + input_text(r, a);
    // two runs of one method, cell and seed differ in an axis the comparison does not name: their
    // values would be pooled as if they were seeds
    const std::string id = r.value("id", std::string()), slot = key + "|" + who + "|" + input_text(r, "seed");
    const auto [at, fresh] = seen.emplace(slot, id);
    if (!fresh)
      fail(where, "cell (" + key + "), " + by + " " + who + ", seed " + input_text(r, "seed") + " has two runs (" +
                      at->second + " and " + id +
                      "): they differ in an axis that is neither in `cells` nor in `filter`; name it in one of them");
    cells[key][who].push_back(*v);
  }
  std::vector<std::string> keys;  // cells every method has
  size_t seeds_min = std::numeric_limits<size_t>::max(), seeds_max = 0;
  for (const auto& [k, per] : cells) {
    bool all = true;
    for (const auto& n : names) all = all && per.count(n);
    if (!all) continue;
    keys.push_back(k);
    for (const auto& n : names) {
      seeds_min = std::min(seeds_min, per.at(n).size());
      seeds_max = std::max(seeds_max, per.at(n).size());
    }
  }
  std::ostringstream o;
  if (cmp.contains("title")) o << "**" << cmp["title"].get<std::string>() << "** — ";
  o << m << ", " << by << " " << method << " against " << by << " ";
  for (size_t i = 0; i < others.size(); ++i) o << (i ? ", " : "") << others[i];
  if (keys.empty()) {
    o << "\n\n(no cell has results of every method yet)\n";
    return o.str();
  }
  o << " over the " << keys.size() << " cells (";
  for (size_t i = 0; i < cell_axes.size(); ++i) o << (i ? " x " : "") << cell_axes[i];
  o << ") where every one has results, "
    << (seeds_min == seeds_max ? std::to_string(seeds_min)
                               : std::to_string(seeds_min) + " to " + std::to_string(seeds_max))
    << " seed(s) per cell; 95 % intervals from " << resamples << " bootstrap resamples (cells, then seeds)\n\n";
  // the mean over cells of each method's mean over seeds
  auto mean_of = [&](const std::string& n) {
    double s = 0;
    for (const auto& k : keys) s += stat(cells[k][n]).mean;
    return s / static_cast<double>(keys.size());
  };
  std::map<std::string, double> mean;
  for (const auto& n : names) mean[n] = mean_of(n);
  std::string best = others[0];
  for (const auto& n : others)
    if (mean[n] > mean[best]) best = n;
  // bootstrap: each resample draws cells with replacement, then each method's seeds in each cell
  std::mt19937_64 rng(cmp.value("seed", 0));
  std::map<std::string, std::vector<double>> diffs;
  std::vector<double> best_diff;
  std::uniform_int_distribution<size_t> pick_cell(0, keys.size() - 1);
  for (int b = 0; b < resamples; ++b) {
    std::map<std::string, double> sum;
    for (size_t c = 0; c < keys.size(); ++c) {
      const auto& per = cells[keys[pick_cell(rng)]];
      for (const auto& n : names) {
        const auto& v = per.at(n);
        std::uniform_int_distribution<size_t> pick(0, v.size() - 1);
        double s = 0;
        for (size_t i = 0; i < v.size(); ++i) s += v[pick(rng)];
        sum[n] += s / static_cast<double>(v.size());
      }
    }
    for (const auto& n : others) diffs[n].push_back((sum[method] - sum[n]) / static_cast<double>(keys.size()));
    best_diff.push_back(diffs[best].back());
  }
  auto interval = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    auto at = [&](double q) { return v[static_cast<size_t>(std::floor(q * static_cast<double>(v.size() - 1)))]; };
    double above = 0;
    for (double x : v) above += x > 0;
    return std::array<double, 3>{at(0.025), at(0.975), above / static_cast<double>(v.size())};
  };
  const int digits = cmp.value("digits", 1);
  char buf[160];
  o << "| " << by << " | mean over cells | " << method << " minus it | 95 % interval | share of resamples above 0 |\n"
    << "|---|---|---|---|---|\n";
  std::snprintf(buf, sizeof buf, "| %s | %.*f | | | |\n", method.c_str(), digits, mean[method]);
  o << buf;
  for (const auto& n : others) {
    const auto iv = interval(diffs[n]);
    std::snprintf(buf, sizeof buf, "| %s%s | %.*f | %+.*f | [%+.*f, %+.*f] | %.3f |\n", n.c_str(),
                  n == best ? " (best)" : "", digits, mean[n], digits, mean[method] - mean[n], digits, iv[0], digits,
                  iv[1], iv[2]);
    o << buf;
  }
  const auto iv = interval(best_diff);
  o << "\n" << method << " minus the best of the others (" << best << "): ";
  std::snprintf(buf, sizeof buf, "%+.*f, 95 %% interval [%+.*f, %+.*f]", digits, mean[method] - mean[best], digits,
                iv[0], digits, iv[1]);
  o << buf
    << (iv[0] > 0   ? ": ahead"
        : iv[1] < 0 ? ": behind"
                    : ": the interval covers 0, no difference shown")
    << ".\n";
  return o.str();
}

json curve_data(const std::vector<json>& results, const json& plot) {
  const std::string where = "plot " + plot.value("file", std::string("?"));
  const std::vector<std::string> panels = string_list(plot, "panels", where);
  const std::string series = plot.value("series", "");
  // x: an axis (e.g. rate): the metric (default final_normalized) against that axis' values;
  // else the learning curve `metric` (default eval_curve) against the gradient steps.
  // x_values {panel: {value of x: number}}: the x of a named axis value (e.g. a variant that sets
  // one loss weight), one panel per key; a result counts in every panel that names its value.
  // kind bar: x is categorical, one bar per value (in `order`, an array of values), at 0, 1, ...
  // with its label
  const std::string x = plot.value("x", "");
  const std::string kind = plot.value("kind", "line");
  if (kind != "line" && kind != "bar") throw std::invalid_argument(where + ": kind must be line or bar, not " + kind);
  if (kind == "bar" && x.empty()) throw std::invalid_argument(where + ": kind bar needs x (the axis of the bars)");
  const json x_values = plot.value("x_values", json());
  if (!x_values.is_null()) {
    if (x.empty() || !x_values.is_object() || x_values.empty())
      throw std::invalid_argument(where + ": x_values must be {panel: {value of x: number}} beside x");
    for (const auto& [pname, m] : x_values.items()) {
      if (!m.is_object())
        throw std::invalid_argument(where + ": x_values." + pname + " must map values of x to numbers");
      for (const auto& [v, num] : m.items())
        if (!num.is_number())
          throw std::invalid_argument(where + ": x_values." + pname + "." + v + " must be a number");
    }
  }
  const std::string m = plot.value("metric", x.empty() ? "eval_curve" : "final_normalized");
  const json filter = plot.value("filter", json::object());
  // bars: the categories in their order
  std::vector<std::string> categories;
  if (kind == "bar") {
    for (const json& r : results)
      if (matches(r, filter) && metric(r, m)) {
        const std::string v = input_text(r, x);
        if (std::find(categories.begin(), categories.end(), v) == categories.end()) categories.push_back(v);
      }
    sort_values(categories, plot.value("order", json()));  // the bars in `order`, then the others
  }
  // panel -> series -> step (or x) -> values
  std::map<std::string, std::map<std::string, std::map<double, std::vector<double>>>> g;
  std::vector<std::string> panel_order;
  std::map<std::string, std::vector<std::string>> panel_values;  // panel -> its value of each axis of `panels`
  for (const json& r : results) {
    if (!matches(r, filter)) continue;
    std::string pk;
    std::vector<std::string> pv;
    for (const auto& a : panels) {
      pk += (pk.empty() ? "" : ", ") + a + " " + input_text(r, a);
      pv.push_back(input_text(r, a));
    }
    panel_values.emplace(pk, pv);
    const std::string sk = series.empty() ? m : input_text(r, series);
    auto add = [&](const std::string& panel, double xv, double yv) {
      if (!g.count(panel)) panel_order.push_back(panel);
      g[panel][sk][xv].push_back(yv);
    };
    if (!x.empty()) {
      const std::optional<double> yv = metric(r, m);
      if (!yv) continue;
      if (kind == "bar") {
        const auto it = std::find(categories.begin(), categories.end(), input_text(r, x));
        add(pk, static_cast<double>(it - categories.begin()), *yv);
      } else if (!x_values.is_null()) {
        for (const auto& [pname, mp] : x_values.items())
          if (mp.contains(input_text(r, x))) add(pk.empty() ? pname : pname + ", " + pk, mp[input_text(r, x)], *yv);
      } else if (const std::optional<double> xv = metric(r, "inputs." + x)) {
        add(pk, *xv, *yv);
      }
      continue;
    }
    if (!r.contains(m) || !r[m].is_array()) continue;
    for (const auto& pt : r[m])
      if (pt.is_array() && pt.size() == 2 && pt[0].is_number() && pt[1].is_number())
        add(pk, pt[0].get<double>(), pt[1].get<double>());
  }
  sort_values(panel_order, json());  // with x_values the panels are named by its keys: in their order
  // panel_order {axis: [values]}: the panels in that order of each axis of `panels`, the first
  // axis first (values it does not list after those it does)
  const json porder = plot.value("panel_order", json::object());
  if (!porder.is_object()) throw std::invalid_argument(where + ": panel_order must be {axis of panels: [values]}");
  for (const auto& [axis, vals] : porder.items()) {
    if (std::find(panels.begin(), panels.end(), axis) == panels.end() || !vals.is_array())
      throw std::invalid_argument(where + ": panel_order." + axis + " must be a list of values of an axis in panels");
    for (const json& v : vals)
      if (!v.is_string() && !v.is_number())
        throw std::invalid_argument(where + ": panel_order." + axis + " must list values (names or numbers)");
  }
  if (!porder.empty() && !x_values.is_null())
    throw std::invalid_argument(where + ": panel_order does not apply beside x_values (its keys name the panels)");
  if (!porder.empty()) {
    // each axis' values in their order: the listed ones first, then the others as numbers, then names
    std::vector<std::vector<std::string>> axis_order(panels.size());
    for (size_t k = 0; k < panels.size(); ++k) {
      for (const auto& [pk, pv] : panel_values)
        if (std::find(axis_order[k].begin(), axis_order[k].end(), pv[k]) == axis_order[k].end())
          axis_order[k].push_back(pv[k]);
      sort_values(axis_order[k], porder.value(panels[k], json()));
    }
    auto rank = [&](const std::string& pk, size_t k) {
      const auto& order = axis_order[k];
      return std::find(order.begin(), order.end(), panel_values.at(pk)[k]) - order.begin();
    };
    std::stable_sort(panel_order.begin(), panel_order.end(), [&](const std::string& a, const std::string& b) {
      for (size_t k = 0; k < panels.size(); ++k)
        if (rank(a, k) != rank(b, k)) return rank(a, k) < rank(b, k);
      return false;
    });
  }
  json out = {{"title", plot.value("title", std::string())},
              {"kind", kind},
              {"xlabel", plot.value("xlabel", x.empty() ? std::string("gradient steps") : x)},
              {"ylabel", plot.value("ylabel", std::string("normalised score"))},
              {"panels", json::array()}};
  if (kind == "bar") {  // labels {value: text}: a bar's label other than its value
    const json labels = plot.value("labels", json::object());
    out["xticklabels"] = json::array();
    for (const auto& c : categories) out["xticklabels"].push_back(labels.contains(c) ? text_of(labels[c]) : c);
  }
  for (const auto& pk : panel_order) {
    json panel = {{"title", pk}, {"series", json::array()}};
    std::vector<std::string> names;
    for (const auto& [sk, steps] : g[pk]) names.push_back(sk);
    sort_values(names, plot.value("order", json()));
    for (const auto& sk : names) {
      json s = {{"name", series.empty() ? sk : series + " " + sk},
                {"step", json::array()},
                {"mean", json::array()},
                {"std", json::array()},
                {"n", json::array()}};
      for (const auto& [step, vals] : g[pk][sk]) {
        const Stat st = stat(vals);
        s["step"].push_back(step);
        s["mean"].push_back(st.mean);
        s["std"].push_back(st.sd);
        s["n"].push_back(st.n);
      }
      panel["series"].push_back(s);
    }
    out["panels"].push_back(panel);
  }
  return out;
}

}  // namespace rcfd_sweep
