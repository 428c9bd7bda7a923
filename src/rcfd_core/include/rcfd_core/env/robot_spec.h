// rcfd_core: the robot spec, one YAML file that describes a robot to rcfd (docs/robot_spec.md):
// its model (an MJCF or URDF file that MuJoCo compiles), the observation channels, the actuated
// joints and their gears, the control period, the reward and termination terms, the reset noise
// and the reference scores. The three gym robots are built-in specs (config/robots/*.yaml,
// compiled into the library); any other robot is a spec file.
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace rcfd {

struct RobotSpec {
  struct Noise {
    std::string distribution = "uniform";  // "uniform": U(-scale, scale); "normal": scale * N(0, 1)
    double scale = 0;
  };
  struct Range {  // a joint position that must stay inside the open interval (low, high)
    std::string joint;
    double low = -std::numeric_limits<double>::infinity(), high = std::numeric_limits<double>::infinity();
  };
  struct Actuator {  // a motor the spec adds to a model that has none (a URDF): torque = gear x action
    std::string joint;
    double gear = 1;
  };

  std::string name;    // the robot's name (DatasetInfo.env, the bundle's rcfd.env)
  std::string source;  // where the spec came from: its file, or "built-in <name>"
  std::string text;    // the spec's YAML text
  // the model: its file (resolved against the spec's folder; empty when the spec has none, as for
  // a real robot that is only logged) and its text; a built-in spec's model is embedded
  std::string model_file, model_text;
  bool embedded = false;
  std::string root_body;  // the floating base's body (tf odom -> root_body, the camera's target)
  int frame_skip = 1;     // physics steps per control step
  int max_episode_steps = 1000;
  std::vector<std::string> omit_positions;  // joints whose position the observation leaves out
  double velocity_clip = 0;                 // > 0: observed velocities are clipped to +-velocity_clip
  std::vector<Actuator> actuators;          // only for a model without actuators
  // reward: "terms" (computed from the simulated state) or "topic" (recorded from the robot,
  // rcfd/reward; no reward terms then)
  std::string reward_source = "terms";
  std::string forward_joint;  // forward velocity: finite difference of this joint's position per step
  double forward_weight = 1, alive_bonus = 0, control_cost = 0;
  // pose cost: pose_weight x the sum over pose_target of (joint position - target)^2, subtracted
  std::vector<std::pair<std::string, double>> pose_target;
  double pose_weight = 0;
  // termination: every range must hold, and (state_limit > 0) every position except
  // state_limit_skip and every velocity must be finite and below state_limit in magnitude
  std::vector<Range> healthy_ranges;
  double state_limit = 0;
  std::vector<std::string> state_limit_skip;
  Noise qpos_noise, qvel_noise;
  bool has_reference = false;
  double reference_random = 0, reference_expert = 100;
  uint64_t hash = 0;  // FNV-1a of the spec's text and its model's text

  bool has_model() const { return !model_text.empty(); }
  bool terminates() const { return !healthy_ranges.empty() || state_limit > 0; }
  /// 16 hex digits of hash
  std::string hash_hex() const;
};

/// The built-in robots' names: hopper, walker2d, halfcheetah.
std::vector<std::string> builtin_robots();

/// Whether `name_or_path` names a built-in robot ("hopper", "Hopper-v2", "walker", "cheetah", ...);
/// on true, `canonical` holds its name.
bool is_builtin_robot(const std::string& name_or_path, std::string* canonical = nullptr);

/// A built-in robot by name, or a spec file (a path ending in .yaml or .yml). Throws
/// std::invalid_argument naming the file and the field for anything the spec gets wrong, and for
/// a name that is neither built in nor a file.
RobotSpec load_robot_spec(const std::string& name_or_path);

/// Parses spec text; `source` names it in errors, `dir` resolves its model path.
RobotSpec parse_robot_spec(const std::string& text, const std::string& source, const std::string& dir);

}  // namespace rcfd
