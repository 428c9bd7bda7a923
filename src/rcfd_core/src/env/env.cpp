// rcfd_core: MuJoCo locomotion environments (gym v2 semantics).
#include "rcfd_core/env/env.h"

#include "rcfd_mjcf_models.h"  // generated from config/mjcf/*.xml

#include <mujoco/mujoco.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <mutex>

namespace rcfd {

namespace {
std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

// MuJoCo prints warnings through this hook; we count them per mjData instead (env.warning_count)
std::once_flag g_warning_hook;
void quiet_warning(const char*) {}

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
  if (!m) throw std::runtime_error("MuJoCo could not compile " + file + ": " + err);
  if (err[0]) {
    mj_deleteModel(m);
    throw std::runtime_error("MuJoCo warning while compiling " + file + ": " + err);
  }
  return m;
}
}  // namespace

mjModel* compile_mjcf(const std::string& file, const std::string& xml) { return load_embedded(file, xml.c_str()); }

std::vector<std::string> MujocoEnv::names() { return {"hopper", "walker2d", "halfcheetah"}; }

bool MujocoEnv::clips_velocity(const std::string& env) { return lower(env) != "halfcheetah"; }

MujocoEnv::MujocoEnv(const std::string& requested) {
  std::call_once(g_warning_hook, [] { mju_user_warning = quiet_warning; });
  std::string n = lower(requested);
  if (auto dash = n.find('-'); dash != std::string::npos) n = n.substr(0, dash);  // "hopper-v2"
  if (n == "half_cheetah" || n == "cheetah") n = "halfcheetah";
  const char* xml = nullptr;
  if (n == "hopper") {
    kind_ = Kind::kHopper;
    xml = kHopperXml;
    frame_skip_ = 4;
    ref_ = {-20.272305, 3234.3};
  } else if (n == "walker2d" || n == "walker") {
    n = "walker2d";
    kind_ = Kind::kWalker2d;
    xml = kWalker2dXml;
    frame_skip_ = 4;
    ref_ = {1.629008, 4592.3};
  } else if (n == "halfcheetah") {
    kind_ = Kind::kHalfCheetah;
    xml = kHalfCheetahXml;
    frame_skip_ = 5;
    ref_ = {-280.178953, 12135.0};
  } else {
    throw std::invalid_argument("unknown environment '" + requested + "': expected hopper, walker2d or halfcheetah");
  }
  name_ = n;
  mjcf_ = xml;
  m_ = load_embedded(n + ".xml", xml);
  d_ = mj_makeData(m_);
  // observation: qpos[1:] then qvel[0:], named by joint
  for (int j = 0; j < m_->njnt; ++j) joint_names_.emplace_back(mj_id2name(m_, mjOBJ_JOINT, j));
  for (int j = 1; j < m_->njnt; ++j) obs_names_.push_back(joint_names_[j] + "/position");
  for (int j = 0; j < m_->njnt; ++j) obs_names_.push_back(joint_names_[j] + "/velocity");
  for (int a = 0; a < m_->nu; ++a) act_names_.emplace_back(mj_id2name(m_, mjOBJ_JOINT, m_->actuator_trnid[2 * a]));
  reset(0);
}

MujocoEnv::~MujocoEnv() {
  if (d_) mj_deleteData(d_);
  if (m_) mj_deleteModel(m_);
}

double MujocoEnv::dt() const { return m_->opt.timestep * frame_skip_; }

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
  if (kind_ == Kind::kHalfCheetah) {
    for (int i = 0; i < m_->nq; ++i) d_->qpos[i] = m_->qpos0[i] + rng_.uniform(-0.1, 0.1);
    for (int i = 0; i < m_->nv; ++i) d_->qvel[i] = 0.1 * rng_.normal();
  } else {
    for (int i = 0; i < m_->nq; ++i) d_->qpos[i] = m_->qpos0[i] + rng_.uniform(-5e-3, 5e-3);
    for (int i = 0; i < m_->nv; ++i) d_->qvel[i] = rng_.uniform(-5e-3, 5e-3);
  }
  mj_forward(m_, d_);
  steps_ = 0;
  return observation();
}

VecD MujocoEnv::observation() const {
  VecD o(obs_dim());
  const int np = m_->nq - 1;
  for (int i = 0; i < np; ++i) o(i) = d_->qpos[i + 1];
  const bool clip = clips_velocity(name_);  // hopper, walker: clip(qvel, -10, 10)
  for (int i = 0; i < m_->nv; ++i)
    o(np + i) = clip ? std::clamp(d_->qvel[i], -kVelocityClip, kVelocityClip) : d_->qvel[i];
  return o;
}

bool MujocoEnv::healthy() const {
  const double z = d_->qpos[1], angle = d_->qpos[2];
  switch (kind_) {
    case Kind::kHopper: {
      // state_vector()[2:] = (qpos[2:], qvel) finite and inside (-100, 100); z > 0.7; |angle| < 0.2
      for (int i = 2; i < m_->nq; ++i)
        if (!std::isfinite(d_->qpos[i]) || std::abs(d_->qpos[i]) >= 100) return false;
      for (int i = 0; i < m_->nv; ++i)
        if (!std::isfinite(d_->qvel[i]) || std::abs(d_->qvel[i]) >= 100) return false;
      return z > 0.7 && angle > -0.2 && angle < 0.2;
    }
    case Kind::kWalker2d:
      return z > 0.8 && z < 2.0 && angle > -1.0 && angle < 1.0;
    case Kind::kHalfCheetah:
      return true;
  }
  return true;
}

StepResult MujocoEnv::step(const Eigen::Ref<const VecD>& action, Eigen::Ref<VecD> obs) {
  if (action.size() != act_dim())
    throw std::invalid_argument(name_ + " step: expected an action of " + std::to_string(act_dim()) + " values, got " +
                                std::to_string(action.size()));
  if (!action.allFinite()) throw std::invalid_argument(name_ + " step: action holds NaN or Inf");
  if (obs.size() != obs_dim())
    throw std::invalid_argument(name_ + " step: observation buffer must hold " + std::to_string(obs_dim()) + " values");
  // D4RL's wrapper clips the action to [-1, 1] before the env sees it (and before the ctrl cost)
  double ctrl_sq = 0;
  for (int a = 0; a < m_->nu; ++a) {
    const double u = std::clamp(action(a), -1.0, 1.0);
    d_->ctrl[a] = u;
    ctrl_sq += u * u;
  }
  const double x_before = d_->qpos[0];
  for (int k = 0; k < frame_skip_; ++k) mj_step(m_, d_);
  StepResult r;
  r.x_velocity = (d_->qpos[0] - x_before) / dt();
  if (kind_ == Kind::kHalfCheetah) {
    // r = x_vel - 0.1 |a|^2, never terminates
    r.reward = r.x_velocity - 0.1 * ctrl_sq;
  } else {
    // r = x_vel + 1 (healthy reward, paid on the terminating step too) - 1e-3 |a|^2
    r.reward = r.x_velocity + 1.0 - 1e-3 * ctrl_sq;
    r.terminated = !healthy();
  }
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
