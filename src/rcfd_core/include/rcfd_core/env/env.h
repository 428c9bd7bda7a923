// rcfd_core: a MuJoCo robot as an environment, made from its robot spec (robot_spec.h,
// docs/robot_spec.md): frame skip, observation layout and velocity clipping, reward terms, health
// termination, uniform/Gaussian reset noise, action clipping to [-1, 1] (D4RL's NormalizedBoxEnv)
// and the time limit. The built-in specs give gym's Hopper-v2, Walker2d-v2 and HalfCheetah-v2 with
// the semantics D4RL recorded (docs/robots.md); their models live in config/mjcf/ and are compiled
// into the library.
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "rcfd_core/autodiff/tensor.h"
#include "rcfd_core/data/policy_bundle.h"
#include "rcfd_core/env/robot_spec.h"

struct mjModel_;
struct mjData_;

namespace rcfd {

using VecD = Vec<double>;

struct StepResult {
  double reward = 0;
  bool terminated = false;  // MDP end (the robot fell / is unhealthy)
  bool truncated = false;   // time limit reached (not an MDP end)
  double x_velocity = 0;    // the forward joint's velocity over the step (rootx: m/s)
};

/// D4RL's reference returns for normalised scores: 100 (R - random) / (expert - random).
struct ReferenceScores {
  double random = 0, expert = 0;
};

/// Compiles MJCF text (named `file` in MuJoCo's messages); the caller owns the model
/// (mj_deleteModel). Throws std::runtime_error with MuJoCo's error or warning.
mjModel_* compile_mjcf(const std::string& file, const std::string& xml);

/// Compiles a spec's model: an embedded one from its text, a file from the file (so that the
/// files it includes resolve), with the spec's actuators added when the model has none (a URDF).
/// Returns the model and, in mjcf_out, the MJCF text it compiles from (for a URDF or an added
/// actuator: MuJoCo's own MJCF of the result). Throws std::invalid_argument naming the spec.
mjModel_* compile_robot_model(const RobotSpec& spec, std::string* mjcf_out = nullptr);

/// A bundle written before the robot contract (rcfd.robot.*) was stored: when it names a built-in
/// robot with its actions, fills meta's gear and velocity clip from it. Returns whether meta now
/// has a contract (a server of JointState messages needs one; acting on observations does not).
bool complete_robot_contract(PolicyMeta& meta);

class MujocoEnv {
 public:
  /// A built-in robot ("hopper", "walker2d" or "halfcheetah", case-insensitive; "Hopper-v2" style
  /// names accepted) or a robot spec file (load_robot_spec).
  explicit MujocoEnv(const std::string& name_or_spec);
  /// The robot of a spec; throws std::invalid_argument when the spec and its model disagree (a
  /// joint the model lacks, a joint JointState cannot carry, an actuator that is not a motor on a
  /// joint with control range [-1, 1]) or when the spec has no model.
  explicit MujocoEnv(RobotSpec spec);
  ~MujocoEnv();
  MujocoEnv(const MujocoEnv&) = delete;
  MujocoEnv& operator=(const MujocoEnv&) = delete;

  /// The built-in robots' names.
  static std::vector<std::string> names() { return builtin_robots(); }

  /// Resets with reset noise drawn from a generator seeded with `seed`; returns the observation.
  VecD reset(uint64_t seed);
  /// Applies `action` (clipped to [-1, 1]; must have act_dim() finite entries) for frame_skip
  /// physics steps and writes the next observation into obs.
  StepResult step(const Eigen::Ref<const VecD>& action, Eigen::Ref<VecD> obs);
  VecD observation() const;

  const std::string& name() const { return spec_.name; }
  const RobotSpec& spec() const { return spec_; }
  /// the MJCF text the model was compiled from (config/mjcf/<name>.xml for a built-in robot)
  const std::string& mjcf() const { return mjcf_; }
  /// > 0: the observation clips joint velocities to [-velocity_clip, velocity_clip] (hopper, walker2d: 10)
  double velocity_clip() const { return spec_.velocity_clip; }
  /// the floating base's body (the spec's root_body, else the first body below the world)
  int root_body() const { return root_body_; }
  int obs_dim() const { return static_cast<int>(obs_names_.size()); }
  int act_dim() const { return static_cast<int>(act_names_.size()); }
  /// "<joint>/position" and "<joint>/velocity", in observation order
  const std::vector<std::string>& obs_names() const { return obs_names_; }
  /// actuated joint names, in action order
  const std::vector<std::string>& act_names() const { return act_names_; }
  /// every joint of the MJCF in qpos order (for sensor_msgs/JointState)
  const std::vector<std::string>& joint_names() const { return joint_names_; }
  double dt() const;  // control period, s
  /// joint torque per unit of action for actuator a (motor gear), N m
  double gear(int a) const;
  /// every actuator's gear, in action order
  std::vector<double> gears() const;
  int max_episode_steps() const { return spec_.max_episode_steps; }
  int elapsed_steps() const { return steps_; }
  /// the spec's reference scores; without them random 0 and expert 100: the normalised score is the return
  ReferenceScores reference_scores() const { return {spec_.reference_random, spec_.reference_expert}; }
  double normalized_score(double episode_return) const {
    return 100.0 * (episode_return - spec_.reference_random) / (spec_.reference_expert - spec_.reference_random);
  }
  /// MuJoCo warnings raised since construction (mjData.warning counters summed).
  int warning_count() const;
  std::string warning_summary() const;

  const mjModel_* model() const { return m_; }
  mjData_* data() { return d_; }
  /// full state (qpos, qvel)
  VecD qpos() const;
  VecD qvel() const;

 private:
  bool healthy() const;
  int joint_of(const std::string& joint, const std::string& field) const;
  RobotSpec spec_;
  std::string mjcf_;
  mjModel_* m_ = nullptr;
  mjData_* d_ = nullptr;
  int root_body_ = 1;
  int forward_qpos_ = -1;                                 // qpos address of the forward joint (-1: none)
  std::vector<int> obs_qpos_;                             // qpos address per observed position
  std::vector<std::pair<int, RobotSpec::Range>> ranges_;  // qpos address, healthy range
  std::vector<int> limited_qpos_;                         // positions under the state limit
  std::vector<std::pair<int, double>> pose_;              // qpos address, target (the pose cost)
  std::vector<std::string> obs_names_, act_names_, joint_names_;
  Rng rng_;
  int steps_ = 0;
  std::array<int, 8> warnings_seen_{};  // counts from before the last mj_resetData
};

}  // namespace rcfd
