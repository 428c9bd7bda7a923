// rcfd_core: a MuJoCo robot as an environment, made from its robot spec.
#include "rcfd_core/env/env.h"

#include <mujoco/mujoco.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <sstream>

namespace rcfd {

namespace {
// MuJoCo prints warnings through this hook; we count them per mjData instead (env.warning_count)
std::once_flag g_warning_hook;
void quiet_warning(const char*) {}

// what mj_loadXML returned, or MuJoCo's error or warning about `what` as an exception
mjModel* loaded(mjModel* m, const char* err, const std::string& what) {
  if (!m) throw std::runtime_error("MuJoCo could not compile " + what + ": " + err);
  if (err[0]) {
    mj_deleteModel(m);
    throw std::runtime_error("MuJoCo warning while compiling " + what + ": " + err);
  }
  return m;
}

mjModel* load_embedded(const std::string& file, const char* xml) {
  auto vfs = std::make_unique<mjVFS>();
  mj_defaultVFS(vfs.get());
  const int size = static_cast<int>(std::strlen(xml));
  if (mj_makeEmptyFileVFS(vfs.get(), file.c_str(), size) != 0)
    throw std::runtime_error("MuJoCo: cannot create virtual file " + file);
  std::memcpy(vfs->filedata[vfs->nfile - 1], xml, static_cast<size_t>(size));
  char err[1000] = "";
  mjModel* m = mj_loadXML(file.c_str(), vfs.get(), err, sizeof err);
  mj_deleteVFS(vfs.get());
  return loaded(m, err, file);
}

// MuJoCo's MJCF of the model it compiled last (mj_saveLastXML writes a file)
std::string last_model_mjcf(const mjModel* m, const std::string& what) {
  char tmpl[] = "/tmp/rcfd_model_XXXXXX";
  const int fd = mkstemp(tmpl);
  if (fd < 0) throw std::runtime_error(what + ": cannot create a temporary file");
  close(fd);
  char err[1000] = "";
  const int ok = mj_saveLastXML(tmpl, m, err, sizeof err);
  std::ifstream in(tmpl);
  std::ostringstream ss;
  ss << in.rdbuf();
  std::remove(tmpl);
  if (!ok) throw std::runtime_error(what + ": MuJoCo could not write the model as MJCF: " + err);
  return ss.str();
}

std::string joint_list(const mjModel* m) {
  std::string s;
  for (int j = 0; j < m->njnt; ++j) {
    const char* n = mj_id2name(m, mjOBJ_JOINT, j);
    s += std::string(s.empty() ? "" : ", ") + (n ? n : "(unnamed)");
  }
  return s.empty() ? "none" : s;
}
}  // namespace

mjModel* compile_mjcf(const std::string& file, const std::string& xml) { return load_embedded(file, xml.c_str()); }

mjModel* compile_robot_model(const RobotSpec& spec, std::string* mjcf_out) {
  std::call_once(g_warning_hook, [] { mju_user_warning = quiet_warning; });
  const std::string what = "robot spec " + spec.source + ": model " + spec.model_file;
  if (!spec.has_model())
    throw std::invalid_argument("robot spec " + spec.source +
                                ": has no model to simulate (field 'model'); a spec without one describes a logged "
                                "robot only: train from its log with evaluation off (--eval-episodes 0)");
  mjModel* m = nullptr;
  try {
    if (spec.embedded) {
      m = load_embedded(std::filesystem::path(spec.model_file).filename().string(), spec.model_text.c_str());
    } else {
      char err[1000] = "";
      m = loaded(mj_loadXML(spec.model_file.c_str(), nullptr, err, sizeof err), err, "it");
    }
  } catch (const std::runtime_error& e) {
    throw std::invalid_argument(what + ": " + e.what());
  }
  // a URDF's root element is <robot> (it may hold a <mujoco> extension element after it)
  const auto robot_tag = spec.model_text.find("<robot"), mujoco_tag = spec.model_text.find("<mujoco");
  const bool urdf = robot_tag != std::string::npos && (mujoco_tag == std::string::npos || robot_tag < mujoco_tag);
  if (spec.actuators.empty()) {
    if (mjcf_out) *mjcf_out = urdf ? last_model_mjcf(m, what) : spec.model_text;
    return m;
  }
  // the spec's motors, added to a model that has none (a URDF cannot describe them)
  if (m->nu > 0) {
    const int nu = m->nu;
    mj_deleteModel(m);
    throw std::invalid_argument("robot spec " + spec.source + ": field 'actuators': the model already has " +
                                std::to_string(nu) + " actuators; list actuators only for a model without any");
  }
  std::string xml;
  try {
    xml = last_model_mjcf(m, what);
  } catch (...) {
    mj_deleteModel(m);
    throw;
  }
  std::string motors = "  <actuator>\n";
  for (const auto& a : spec.actuators) {
    if (mj_name2id(m, mjOBJ_JOINT, a.joint.c_str()) < 0) {
      const std::string known = joint_list(m);
      mj_deleteModel(m);
      throw std::invalid_argument("robot spec " + spec.source + ": field 'actuators': joint '" + a.joint +
                                  "' is not in the model " + spec.model_file + " (its joints: " + known + ")");
    }
    char gear[64];
    std::snprintf(gear, sizeof gear, "%.17g", a.gear);
    motors += "    <motor name=\"" + a.joint + "\" joint=\"" + a.joint + "\" gear=\"" + gear +
              "\" ctrllimited=\"true\" ctrlrange=\"-1 1\"/>\n";
  }
  motors += "  </actuator>\n";
  mj_deleteModel(m);
  const auto end = xml.rfind("</mujoco>");
  if (end == std::string::npos) throw std::invalid_argument(what + ": MuJoCo's MJCF of it has no </mujoco>");
  xml.insert(end, motors);
  try {
    m = load_embedded(spec.name + ".xml", xml.c_str());
  } catch (const std::runtime_error& e) {
    throw std::invalid_argument(what + " with the spec's actuators: " + e.what());
  }
  if (mjcf_out) *mjcf_out = xml;
  return m;
}

bool complete_robot_contract(PolicyMeta& meta) {
  if (meta.has_robot_contract()) return true;
  if (!is_builtin_robot(meta.env)) return false;
  const MujocoEnv env(meta.env);
  if (env.act_names() != meta.act_names || env.obs_names() != meta.obs_names) return false;
  meta.gear = env.gears();
  meta.velocity_clip = env.velocity_clip();
  meta.robot_spec_hash = env.spec().hash_hex();
  meta.robot_spec = env.spec().text;
  return true;
}

int MujocoEnv::joint_of(const std::string& joint, const std::string& field) const {
  const int j = mj_name2id(m_, mjOBJ_JOINT, joint.c_str());
  if (j < 0)
    throw std::invalid_argument("robot spec " + spec_.source + ": field '" + field + "': joint '" + joint +
                                "' is not in the model " + spec_.model_file + " (its joints: " + joint_list(m_) + ")");
  return j;
}

MujocoEnv::MujocoEnv(const std::string& name_or_spec) : MujocoEnv(load_robot_spec(name_or_spec)) {}

MujocoEnv::MujocoEnv(RobotSpec spec) : spec_(std::move(spec)) {
  std::call_once(g_warning_hook, [] { mju_user_warning = quiet_warning; });
  m_ = compile_robot_model(spec_, &mjcf_);
  try {
    const std::string where = "robot spec " + spec_.source + ": model " + spec_.model_file;
    // a JointState carries one position and one velocity per joint: hinges and slides only
    for (int j = 0; j < m_->njnt; ++j) {
      const char* n = mj_id2name(m_, mjOBJ_JOINT, j);
      if (!n || !*n)
        throw std::invalid_argument(where + ": joint " + std::to_string(j) +
                                    " has no name (JointState names every joint)");
      if (m_->jnt_type[j] != mjJNT_HINGE && m_->jnt_type[j] != mjJNT_SLIDE)
        throw std::invalid_argument(where + ": joint '" + n + "' is a " +
                                    (m_->jnt_type[j] == mjJNT_FREE ? "free" : "ball") +
                                    " joint; a JointState carries one position and one velocity per joint: "
                                    "model it with slide and hinge joints");
      joint_names_.emplace_back(n);
    }
    if (m_->nu < 1) throw std::invalid_argument(where + ": has no actuators (list them under 'actuators')");
    for (int a = 0; a < m_->nu; ++a) {
      const char* an = mj_id2name(m_, mjOBJ_ACTUATOR, a);
      const std::string label = an ? std::string("'") + an + "'" : std::to_string(a);
      if (m_->actuator_trntype[a] != mjTRN_JOINT)
        throw std::invalid_argument(where + ": actuator " + label + " does not drive a joint");
      if (!m_->actuator_ctrllimited[a] || m_->actuator_ctrlrange[2 * a] != -1.0 ||
          m_->actuator_ctrlrange[2 * a + 1] != 1.0)
        throw std::invalid_argument(where + ": actuator " + label +
                                    " must have ctrllimited=\"true\" ctrlrange=\"-1 1\" (rcfd policies act in "
                                    "[-1, 1]; scale the torque with gear)");
      if (m_->actuator_gaintype[a] != mjGAIN_FIXED || m_->actuator_biastype[a] != mjBIAS_NONE ||
          m_->actuator_dyntype[a] != mjDYN_NONE || !(m_->actuator_gear[6 * a] > 0))
        throw std::invalid_argument(where + ": actuator " + label +
                                    " must be a motor with a gear > 0 (torque = gear x action)");
      act_names_.emplace_back(joint_names_[static_cast<size_t>(m_->actuator_trnid[2 * a])]);
    }
    std::vector<bool> omit(static_cast<size_t>(m_->njnt), false);
    for (const auto& j : spec_.omit_positions)
      omit[static_cast<size_t>(joint_of(j, "observation.omit_positions"))] = true;
    for (int j = 0; j < m_->njnt; ++j)
      if (!omit[static_cast<size_t>(j)]) {
        obs_names_.push_back(joint_names_[static_cast<size_t>(j)] + "/position");
        obs_qpos_.push_back(m_->jnt_qposadr[j]);
      }
    for (int j = 0; j < m_->njnt; ++j) obs_names_.push_back(joint_names_[static_cast<size_t>(j)] + "/velocity");
    if (!spec_.forward_joint.empty())
      forward_qpos_ = m_->jnt_qposadr[joint_of(spec_.forward_joint, "reward.forward_velocity.joint")];
    for (const auto& [j, target] : spec_.pose_target)
      pose_.emplace_back(m_->jnt_qposadr[joint_of(j, "reward.pose_cost.target." + j)], target);
    for (const auto& r : spec_.healthy_ranges)
      ranges_.emplace_back(m_->jnt_qposadr[joint_of(r.joint, "termination.healthy_range." + r.joint)], r);
    if (spec_.state_limit > 0) {
      std::vector<bool> skip(static_cast<size_t>(m_->njnt), false);
      for (const auto& j : spec_.state_limit_skip)
        skip[static_cast<size_t>(joint_of(j, "termination.state_limit.skip_positions"))] = true;
      for (int j = 0; j < m_->njnt; ++j)
        if (!skip[static_cast<size_t>(j)]) limited_qpos_.push_back(m_->jnt_qposadr[j]);
    }
    if (!spec_.root_body.empty()) {
      root_body_ = mj_name2id(m_, mjOBJ_BODY, spec_.root_body.c_str());
      if (root_body_ < 1)
        throw std::invalid_argument("robot spec " + spec_.source + ": field 'root_body': body '" + spec_.root_body +
                                    "' is not a body of the model " + spec_.model_file);
    } else {
      root_body_ = 1;
      while (root_body_ < m_->nbody && m_->body_parentid[root_body_] != 0) ++root_body_;
      if (root_body_ >= m_->nbody) throw std::invalid_argument(where + ": has no body below the world");
    }
  } catch (...) {
    mj_deleteModel(m_);
    throw;
  }
  d_ = mj_makeData(m_);
  reset(0);
}

MujocoEnv::~MujocoEnv() {
  if (d_) mj_deleteData(d_);
  if (m_) mj_deleteModel(m_);
}

double MujocoEnv::dt() const { return m_->opt.timestep * spec_.frame_skip; }

std::vector<double> MujocoEnv::gears() const {
  std::vector<double> g;
  for (int a = 0; a < m_->nu; ++a) g.push_back(m_->actuator_gear[6 * a]);
  return g;
}

double MujocoEnv::gear(int a) const {
  if (a < 0 || a >= m_->nu) throw std::out_of_range("actuator index " + std::to_string(a));
  return m_->actuator_gear[6 * a];
}

VecD MujocoEnv::qpos() const { return Eigen::Map<const VecD>(d_->qpos, m_->nq); }
VecD MujocoEnv::qvel() const { return Eigen::Map<const VecD>(d_->qvel, m_->nv); }

VecD MujocoEnv::reset(uint64_t seed) {
  rng_.seed(seed);
  // mj_resetData clears mjData.warning: keep the counts
  for (int i = 0; i < mjNWARNING; ++i) warnings_seen_[static_cast<size_t>(i)] += d_->warning[i].number;
  mj_resetData(m_, d_);
  // hopper, walker: qpos0 + U(-5e-3, 5e-3), qvel U(-5e-3, 5e-3); cheetah: qpos0 + U(-0.1, 0.1), qvel 0.1 N(0, 1)
  const RobotSpec::Noise &np = spec_.qpos_noise, &nv = spec_.qvel_noise;
  for (int i = 0; i < m_->nq; ++i)
    d_->qpos[i] =
        m_->qpos0[i] + (np.distribution == "normal" ? np.scale * rng_.normal() : rng_.uniform(-np.scale, np.scale));
  for (int i = 0; i < m_->nv; ++i)
    d_->qvel[i] = nv.distribution == "normal" ? nv.scale * rng_.normal() : rng_.uniform(-nv.scale, nv.scale);
  mj_forward(m_, d_);
  steps_ = 0;
  return observation();
}

VecD MujocoEnv::observation() const {
  VecD o(obs_dim());
  const int np = static_cast<int>(obs_qpos_.size());
  for (int i = 0; i < np; ++i) o(i) = d_->qpos[obs_qpos_[static_cast<size_t>(i)]];
  const double clip = spec_.velocity_clip;  // hopper, walker: clip(qvel, -10, 10)
  for (int i = 0; i < m_->nv; ++i) o(np + i) = clip > 0 ? std::clamp(d_->qvel[i], -clip, clip) : d_->qvel[i];
  return o;
}

bool MujocoEnv::healthy() const {
  // hopper: state_vector()[2:] = (qpos[2:], qvel) finite and inside (-100, 100); z > 0.7; |angle| < 0.2
  if (spec_.state_limit > 0) {
    const double bound = spec_.state_limit;
    for (int a : limited_qpos_)
      if (!std::isfinite(d_->qpos[a]) || std::abs(d_->qpos[a]) >= bound) return false;
    for (int i = 0; i < m_->nv; ++i)
      if (!std::isfinite(d_->qvel[i]) || std::abs(d_->qvel[i]) >= bound) return false;
  }
  for (const auto& [a, r] : ranges_) {
    const double x = d_->qpos[a];
    if (!(x > r.low && x < r.high)) return false;
  }
  return true;
}

StepResult MujocoEnv::step(const Eigen::Ref<const VecD>& action, Eigen::Ref<VecD> obs) {
  if (action.size() != act_dim())
    throw std::invalid_argument(name() + " step: expected an action of " + std::to_string(act_dim()) + " values, got " +
                                std::to_string(action.size()));
  if (!action.allFinite()) throw std::invalid_argument(name() + " step: action holds NaN or Inf");
  if (obs.size() != obs_dim())
    throw std::invalid_argument(name() + " step: observation buffer must hold " + std::to_string(obs_dim()) +
                                " values");
  // D4RL's wrapper clips the action to [-1, 1] before the env sees it (and before the ctrl cost)
  double ctrl_sq = 0;
  for (int a = 0; a < m_->nu; ++a) {
    const double u = std::clamp(action(a), -1.0, 1.0);
    d_->ctrl[a] = u;
    ctrl_sq += u * u;
  }
  const double x_before = forward_qpos_ >= 0 ? d_->qpos[forward_qpos_] : 0.0;
  for (int k = 0; k < spec_.frame_skip; ++k) mj_step(m_, d_);
  StepResult r;
  if (forward_qpos_ >= 0) r.x_velocity = (d_->qpos[forward_qpos_] - x_before) / dt();
  // hopper, walker: x_vel + 1 (alive bonus, paid on the terminating step too) - 1e-3 |a|^2;
  // cheetah: x_vel - 0.1 |a|^2, never terminates
  r.reward = spec_.forward_weight * r.x_velocity + spec_.alive_bonus - spec_.control_cost * ctrl_sq;
  if (!pose_.empty()) {
    double pose_sq = 0;
    for (const auto& [a, target] : pose_) pose_sq += (d_->qpos[a] - target) * (d_->qpos[a] - target);
    r.reward -= spec_.pose_weight * pose_sq;
  }
  r.terminated = spec_.terminates() && !healthy();
  ++steps_;
  r.truncated = !r.terminated && steps_ >= max_episode_steps();
  obs = observation();
  return r;
}

int MujocoEnv::warning_count() const {
  int n = 0;
  for (int i = 0; i < mjNWARNING; ++i) n += warnings_seen_[static_cast<size_t>(i)] + d_->warning[i].number;
  return n;
}

std::string MujocoEnv::warning_summary() const {
  static const char* kNames[mjNWARNING] = {"inertia",           "contact list full", "constraint list full",
                                           "visual geoms full", "bad qpos",          "bad qvel",
                                           "bad qacc",          "bad ctrl"};
  std::string s;
  for (int i = 0; i < mjNWARNING; ++i)
    if (const int n = warnings_seen_[static_cast<size_t>(i)] + d_->warning[i].number; n > 0)
      s += std::string(s.empty() ? "" : ", ") + kNames[i] + " x" + std::to_string(n) + " (last info " +
           std::to_string(d_->warning[i].lastinfo) + ")";
  return s.empty() ? "none" : s;
}

}  // namespace rcfd
