// rcfd_core: MuJoCo locomotion environments with the gym v2 semantics D4RL recorded
// (Hopper-v2, Walker2d-v2, HalfCheetah-v2; see docs/robots.md):
// frame skip, observation layout and velocity clipping, reward terms, health termination,
// uniform/Gaussian reset noise, action clipping to [-1, 1] (D4RL's NormalizedBoxEnv) and the
// 1000-step time limit. The MJCF models live in config/mjcf/ and are compiled into the library.
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "rcfd_core/autodiff/tensor.h"

struct mjModel_;
struct mjData_;

namespace rcfd {

using VecD = Vec<double>;

struct StepResult {
  double reward = 0;
  bool terminated = false;  // MDP end (the robot fell / is unhealthy)
  bool truncated = false;   // time limit reached (not an MDP end)
  double x_velocity = 0;    // m/s of the rootx slide joint
};

/// D4RL's reference returns for normalised scores: 100 (R - random) / (expert - random).
struct ReferenceScores {
  double random = 0, expert = 0;
};

/// Compiles MJCF text (named `file` in MuJoCo's messages); the caller owns the model
/// (mj_deleteModel). Throws std::runtime_error with MuJoCo's error or warning.
mjModel_* compile_mjcf(const std::string& file, const std::string& xml);

class MujocoEnv {
 public:
  /// "hopper", "walker2d" or "halfcheetah" (case-insensitive; "Hopper-v2" style names accepted).
  explicit MujocoEnv(const std::string& name);
  ~MujocoEnv();
  MujocoEnv(const MujocoEnv&) = delete;
  MujocoEnv& operator=(const MujocoEnv&) = delete;

  /// All environment names.
  static std::vector<std::string> names();
  /// gym v2's bound on the joint velocities of hopper and walker2d observations: clip(qvel, -10, 10)
  static constexpr double kVelocityClip = 10.0;
  /// whether the observation clips joint velocities to [-kVelocityClip, kVelocityClip] (hopper, walker2d)
  static bool clips_velocity(const std::string& env);

  /// Resets with reset noise drawn from a generator seeded with `seed`; returns the observation.
  VecD reset(uint64_t seed);
  /// Applies `action` (clipped to [-1, 1]; must have act_dim() finite entries) for frame_skip
  /// physics steps and writes the next observation into obs.
  StepResult step(const Eigen::Ref<const VecD>& action, Eigen::Ref<VecD> obs);
  VecD observation() const;

  const std::string& name() const { return name_; }
  /// the MJCF text the model was compiled from (config/mjcf/<name>.xml)
  const char* mjcf() const { return mjcf_; }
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
  int max_episode_steps() const { return 1000; }
  int elapsed_steps() const { return steps_; }
  ReferenceScores reference_scores() const { return ref_; }
  double normalized_score(double episode_return) const {
    return 100.0 * (episode_return - ref_.random) / (ref_.expert - ref_.random);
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
  enum class Kind { kHopper, kWalker2d, kHalfCheetah } kind_;
  bool healthy() const;
  std::string name_;
  const char* mjcf_ = nullptr;
  mjModel_* m_ = nullptr;
  mjData_* d_ = nullptr;
  int frame_skip_ = 4;
  std::vector<std::string> obs_names_, act_names_, joint_names_;
  ReferenceScores ref_;
  Rng rng_;
  int steps_ = 0;
  std::array<int, 8> warnings_seen_{};  // counts from before the last mj_resetData
};

}  // namespace rcfd
