// rcfd_core: the policy part of a model bundle: channel names, normalisation, the actor's kind.
#pragma once

#include <functional>
#include <map>
#include <string>
#include <vector>

#include "rcfd_core/data/bundle.h"

namespace rcfd {

struct PolicyMeta {
  std::string algo, env;
  std::string kind = "deterministic_tanh";  // "tanh_gaussian" (SAC, EDAC: acts with tanh(mean)), or "rcfd"
  std::vector<std::string> obs_names, act_names;
  std::vector<int> hidden;
  VecF obs_mean, obs_std;  // the policy sees (obs - mean) / std
  std::string producer;
  // the robot's channel contract (rcfd.robot.*): what a server needs besides the channel names.
  // A bundle from before these keys holds none (gear empty, velocity_clip < 0): the built-in
  // robot named by env supplies them (complete_robot_contract, env.h).
  std::vector<double> gear;     // joint torque per unit of action, per action
  double velocity_clip = -1;    // > 0: observed velocities are clipped to +-velocity_clip; 0: none
  std::string robot_spec_hash;  // RobotSpec::hash_hex() of the robot the data came from
  std::string robot_spec;       // that spec's YAML text (for the record)
  bool has_robot_contract() const { return velocity_clip >= 0 && gear.size() == act_names.size(); }
};

/// The bundle of an actor with its normalisation and channel names (and extra metadata/tensors).
Bundle make_policy_bundle(const PolicyMeta& meta, const ParamList& actor_params,
                          const std::map<std::string, std::string>& extra = {},
                          const std::function<void(Bundle&)>& add = {});

/// Writes make_policy_bundle(...) to path (atomic).
void save_policy_bundle(const std::string& path, const PolicyMeta& meta, const ParamList& actor_params,
                        const std::map<std::string, std::string>& extra = {},
                        const std::function<void(Bundle&)>& add = {});

/// Reads and checks the policy metadata of a bundle (kind, env, channel names, normalisation);
/// refuses one whose observation channels differ from `expected_obs_names` (when given), listing
/// the mismatch.
PolicyMeta read_policy_meta(const Bundle& b, const std::string& path,
                            const std::vector<std::string>& expected_obs_names);

}  // namespace rcfd
