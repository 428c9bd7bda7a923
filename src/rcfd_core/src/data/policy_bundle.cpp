// rcfd_core: the policy part of a model bundle.
#include "rcfd_core/data/policy_bundle.h"

#include <cmath>
#include <nlohmann/json.hpp>

namespace rcfd {

using nlohmann::json;

Bundle make_policy_bundle(const PolicyMeta& m, const ParamList& actor_params,
                          const std::map<std::string, std::string>& extra, const std::function<void(Bundle&)>& add) {
  Bundle b;
  b.put(actor_params);
  b.tensors["obs_mean"] = m.obs_mean;
  b.tensors["obs_std"] = m.obs_std;
  b.metadata = extra;
  b.metadata["rcfd.algo"] = m.algo;
  b.metadata["rcfd.env"] = m.env;
  b.metadata["rcfd.policy"] = m.kind;
  b.metadata["rcfd.obs_names"] = json(m.obs_names).dump();
  b.metadata["rcfd.act_names"] = json(m.act_names).dump();
  b.metadata["rcfd.hidden"] = json(m.hidden).dump();
  b.metadata["rcfd.producer"] = m.producer;
  if (m.has_robot_contract()) {
    b.metadata["rcfd.robot.gear"] = json(m.gear).dump();
    b.metadata["rcfd.robot.velocity_clip"] = json(m.velocity_clip).dump();
    b.metadata["rcfd.robot.spec_hash"] = m.robot_spec_hash;
    b.metadata["rcfd.robot.spec"] = m.robot_spec;
  }
  if (add) add(b);
  return b;
}

void save_policy_bundle(const std::string& path, const PolicyMeta& m, const ParamList& actor_params,
                        const std::map<std::string, std::string>& extra, const std::function<void(Bundle&)>& add) {
  make_policy_bundle(m, actor_params, extra, add).save(path);
}

PolicyMeta read_policy_meta(const Bundle& bundle_, const std::string& path, const std::vector<std::string>& expected) {
  PolicyMeta meta_;
  auto parse = [&](const std::string& key) {
    try {
      return json::parse(bundle_.meta(key));
    } catch (const std::exception& e) {
      throw std::runtime_error("model bundle " + path + ": metadata '" + key + "': " + e.what());
    }
  };
  meta_.kind = bundle_.meta("rcfd.policy");
  if (meta_.kind != "deterministic_tanh" && meta_.kind != "tanh_gaussian" && meta_.kind != "rcfd" &&
      meta_.kind != "decision_transformer")
    throw std::runtime_error("model bundle " + path + ": policy kind '" + meta_.kind +
                             "', expected deterministic_tanh, tanh_gaussian, rcfd or decision_transformer");
  meta_.algo = bundle_.meta("rcfd.algo");
  meta_.env = bundle_.meta("rcfd.env");
  meta_.obs_names = parse("rcfd.obs_names").get<std::vector<std::string>>();
  meta_.act_names = parse("rcfd.act_names").get<std::vector<std::string>>();
  meta_.hidden = parse("rcfd.hidden").get<std::vector<int>>();
  meta_.producer = bundle_.has_meta("rcfd.producer") ? bundle_.meta("rcfd.producer") : "";
  if (bundle_.has_meta("rcfd.robot.gear")) {
    const json gear = parse("rcfd.robot.gear"), clip = parse("rcfd.robot.velocity_clip");
    if (!gear.is_array() || !clip.is_number())
      throw std::runtime_error(
          "model bundle " + path +
          ": metadata rcfd.robot.gear must be a list of numbers and rcfd.robot.velocity_clip a number");
    meta_.gear = gear.get<std::vector<double>>();
    meta_.velocity_clip = clip.get<double>();
    if (meta_.gear.size() != meta_.act_names.size())
      throw std::runtime_error("model bundle " + path + ": rcfd.robot.gear has " + std::to_string(meta_.gear.size()) +
                               " values for " + std::to_string(meta_.act_names.size()) + " actions");
    for (double g : meta_.gear)
      if (!(g > 0) || !std::isfinite(g))
        throw std::runtime_error("model bundle " + path + ": rcfd.robot.gear values must be finite and > 0");
    if (!(meta_.velocity_clip >= 0) || !std::isfinite(meta_.velocity_clip))
      throw std::runtime_error("model bundle " + path + ": rcfd.robot.velocity_clip must be finite and >= 0");
    meta_.robot_spec_hash = bundle_.has_meta("rcfd.robot.spec_hash") ? bundle_.meta("rcfd.robot.spec_hash") : "";
    meta_.robot_spec = bundle_.has_meta("rcfd.robot.spec") ? bundle_.meta("rcfd.robot.spec") : "";
  }
  if (!expected.empty() && expected != meta_.obs_names) {
    std::string diff;
    for (size_t i = 0; i < std::max(expected.size(), meta_.obs_names.size()); ++i) {
      const std::string a = i < expected.size() ? expected[i] : "(none)",
                        b = i < meta_.obs_names.size() ? meta_.obs_names[i] : "(none)";
      if (a != b) diff += "\n  channel " + std::to_string(i) + ": robot has '" + a + "', model expects '" + b + "'";
    }
    throw std::runtime_error("model bundle " + path + " does not match the robot's observation channels:" + diff);
  }
  const int od = static_cast<int>(meta_.obs_names.size());
  for (const char* name : {"obs_mean", "obs_std"}) {
    const MatF& t = bundle_.tensor(name);
    if (t.cols() != 1 || t.rows() != od)
      throw std::runtime_error("model bundle " + path + ": " + name + " has shape " + shape_str(t.rows(), t.cols()) +
                               ", expected " + shape_str(od, 1) + " (one value per observation channel)");
  }
  meta_.obs_mean = bundle_.tensor("obs_mean").col(0);
  meta_.obs_std = bundle_.tensor("obs_std").col(0);
  if (meta_.obs_mean.size() != od || meta_.obs_std.size() != od)
    throw std::runtime_error("model bundle " + path + ": obs_mean/obs_std have " +
                             std::to_string(meta_.obs_mean.size()) + " values, expected " + std::to_string(od));
  if (!(meta_.obs_std.array() > 0).all() || !meta_.obs_std.allFinite())
    throw std::runtime_error("model bundle " + path + ": obs_std must be positive and finite");
  if (!meta_.obs_mean.allFinite()) throw std::runtime_error("model bundle " + path + ": obs_mean must be finite");
  return meta_;
}

}  // namespace rcfd
