// rcfd_core: MuJoCo model -> URDF (see rcfd_core/env/urdf.h).
#include "rcfd_core/env/urdf.h"

#include <mujoco/mujoco.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "rcfd_core/env/env.h"

namespace rcfd {
namespace {

using V3 = Eigen::Vector3d;
using Q = Eigen::Quaterniond;

std::string num(double v) {
  if (std::abs(v) < 1e-15) v = 0;  // no "-0"
  char b[32];
  std::snprintf(b, sizeof b, "%.10g", v);
  return b;
}

std::string vec(const V3& v) { return num(v.x()) + " " + num(v.y()) + " " + num(v.z()); }

// URDF's rpy: fixed-axis roll about x, then pitch about y, then yaw about z (R = Rz Ry Rx)
std::string rpy(const Q& q) {
  const Eigen::Matrix3d r = q.normalized().toRotationMatrix();
  const double pitch = std::asin(std::clamp(-r(2, 0), -1.0, 1.0));
  double roll, yaw;
  if (std::abs(r(2, 0)) < 1 - 1e-12) {
    roll = std::atan2(r(2, 1), r(2, 2));
    yaw = std::atan2(r(1, 0), r(0, 0));
  } else {  // gimbal lock: put everything in yaw
    roll = 0;
    yaw = std::atan2(-r(0, 1), r(1, 1));
  }
  return num(roll) + " " + num(pitch) + " " + num(yaw);
}

std::string origin(const V3& xyz, const Q& q) { return "<origin xyz=\"" + vec(xyz) + "\" rpy=\"" + rpy(q) + "\"/>"; }

V3 v3(const mjtNum* p) { return {p[0], p[1], p[2]}; }
Q quat(const mjtNum* p) { return Q(p[0], p[1], p[2], p[3]); }  // MuJoCo: w x y z

std::string name_of(const mjModel* m, mjtObj type, int id) {
  const char* n = mj_id2name(m, type, id);
  if (n && *n) return n;
  const char* kind = type == mjOBJ_BODY ? "body" : type == mjOBJ_JOINT ? "joint" : "geom";
  return std::string(kind) + std::to_string(id);
}

std::string material(const float* rgba) {
  char b[96];
  std::snprintf(b, sizeof b, "rgba_%02x%02x%02x%02x", static_cast<int>(std::lround(rgba[0] * 255)),
                static_cast<int>(std::lround(rgba[1] * 255)), static_cast<int>(std::lround(rgba[2] * 255)),
                static_cast<int>(std::lround(rgba[3] * 255)));
  return b;
}

}  // namespace

std::string mujoco_to_urdf(const mjModel* m, const UrdfOptions& o) {
  if (m->nbody < 2) throw std::invalid_argument("MuJoCo model has no body below the world");
  int roots = 0;
  for (int b = 1; b < m->nbody; ++b) roots += m->body_parentid[b] == 0;
  if (roots != 1)
    throw std::invalid_argument(std::to_string(roots) + " bodies hang on the world: a URDF has one root link");
  // the anchor of each body's joint (its link frame's origin, in the body frame)
  std::vector<V3> anchor(static_cast<size_t>(m->nbody), V3::Zero());
  std::vector<int> joint_of(static_cast<size_t>(m->nbody), -1);
  for (int b = 1; b < m->nbody; ++b) {
    const std::string body = name_of(m, mjOBJ_BODY, b);
    if (m->body_parentid[b] == 0) continue;  // a root: its joints are the floating base
    if (m->body_jntnum[b] > 1)
      throw std::invalid_argument("body '" + body + "' has " + std::to_string(m->body_jntnum[b]) +
                                  " joints: a URDF link below the root has at most one");
    if (m->body_jntnum[b] == 0) continue;
    const int j = m->body_jntadr[b];
    if (m->jnt_type[j] != mjJNT_HINGE)
      throw std::invalid_argument("joint '" + name_of(m, mjOBJ_JOINT, j) + "' of body '" + body +
                                  "' is not a hinge: only hinge joints below the root are written");
    joint_of[static_cast<size_t>(b)] = j;
    anchor[static_cast<size_t>(b)] = v3(m->jnt_pos + 3 * j);
  }
  std::map<std::string, const float*> materials;
  std::ostringstream links, joints;
  for (int b = 1; b < m->nbody; ++b) {
    const std::string link = o.link_prefix + name_of(m, mjOBJ_BODY, b);
    const V3 a = anchor[static_cast<size_t>(b)];
    links << "  <link name=\"" << link << "\">\n";
    if (m->body_mass[b] > 0) {
      const mjtNum* in = m->body_inertia + 3 * b;
      links << "    <inertial>\n      " << origin(v3(m->body_ipos + 3 * b) - a, quat(m->body_iquat + 4 * b)) << "\n"
            << "      <mass value=\"" << num(m->body_mass[b]) << "\"/>\n"
            << "      <inertia ixx=\"" << num(in[0]) << "\" ixy=\"0\" ixz=\"0\" iyy=\"" << num(in[1])
            << "\" iyz=\"0\" izz=\"" << num(in[2]) << "\"/>\n    </inertial>\n";
    }
    for (int g = m->body_geomadr[b]; g >= 0 && g < m->body_geomadr[b] + m->body_geomnum[b]; ++g) {
      const V3 p = v3(m->geom_pos + 3 * g) - a;
      const Q q = quat(m->geom_quat + 4 * g);
      const mjtNum* s = m->geom_size + 3 * g;
      const float* rgba = m->geom_rgba + 4 * g;
      const std::string mat = material(rgba);
      materials[mat] = rgba;
      std::vector<std::pair<std::string, std::string>> shapes;  // (origin, geometry)
      switch (m->geom_type[g]) {
        case mjGEOM_CAPSULE:
          shapes.push_back({origin(p, q), "<cylinder radius=\"" + num(s[0]) + "\" length=\"" + num(2 * s[1]) + "\"/>"});
          for (double end : {-1.0, 1.0})
            shapes.push_back({origin(p + q * V3(0, 0, end * s[1]), q), "<sphere radius=\"" + num(s[0]) + "\"/>"});
          break;
        case mjGEOM_CYLINDER:
          shapes.push_back({origin(p, q), "<cylinder radius=\"" + num(s[0]) + "\" length=\"" + num(2 * s[1]) + "\"/>"});
          break;
        case mjGEOM_SPHERE:
          shapes.push_back({origin(p, q), "<sphere radius=\"" + num(s[0]) + "\"/>"});
          break;
        case mjGEOM_BOX:
          shapes.push_back({origin(p, q), "<box size=\"" + vec(2 * v3(s)) + "\"/>"});
          break;
        default:
          throw std::invalid_argument("geom '" + name_of(m, mjOBJ_GEOM, g) + "' of body '" + name_of(m, mjOBJ_BODY, b) +
                                      "': only capsules, cylinders, spheres and boxes are written to URDF");
      }
      for (const auto& [org, geometry] : shapes) {
        links << "    <visual>\n      " << org << "\n      <geometry>" << geometry
              << "</geometry>\n      <material name=\"" << mat << "\"/>\n    </visual>\n";
        links << "    <collision>\n      " << org << "\n      <geometry>" << geometry
              << "</geometry>\n    </collision>\n";
      }
    }
    links << "  </link>\n";
    const int parent = m->body_parentid[b];
    if (parent == 0) continue;
    // the child's link frame in the parent's link frame
    const V3 xyz = v3(m->body_pos + 3 * b) + quat(m->body_quat + 4 * b) * a - anchor[static_cast<size_t>(parent)];
    const Q rot = quat(m->body_quat + 4 * b);
    const int j = joint_of[static_cast<size_t>(b)];
    const std::string parent_link = o.link_prefix + name_of(m, mjOBJ_BODY, parent);
    if (j < 0) {
      joints << "  <joint name=\"" << link << "_fixed\" type=\"fixed\">\n    <parent link=\"" << parent_link
             << "\"/>\n    <child link=\"" << link << "\"/>\n    " << origin(xyz, rot) << "\n  </joint>\n";
      continue;
    }
    double effort = 0;
    for (int u = 0; u < m->nu; ++u)
      if (m->actuator_trntype[u] == mjTRN_JOINT && m->actuator_trnid[2 * u] == j) {
        const mjtNum* cr = m->actuator_ctrlrange + 2 * u;
        const double ctrl = m->actuator_ctrllimited[u] ? std::max(std::abs(cr[0]), std::abs(cr[1])) : 1.0;
        effort += std::abs(m->actuator_gear[6 * u]) * ctrl;
      }
    const bool limited = m->jnt_limited[j] != 0;
    joints << "  <joint name=\"" << name_of(m, mjOBJ_JOINT, j) << "\" type=\"" << (limited ? "revolute" : "continuous")
           << "\">\n    <parent link=\"" << parent_link << "\"/>\n    <child link=\"" << link << "\"/>\n    "
           << origin(xyz, rot) << "\n    <axis xyz=\"" << vec(v3(m->jnt_axis + 3 * j)) << "\"/>\n    <limit";
    if (limited)
      joints << " lower=\"" << num(m->jnt_range[2 * j]) << "\" upper=\"" << num(m->jnt_range[2 * j + 1]) << "\"";
    joints << " effort=\"" << num(effort) << "\" velocity=\"" << num(o.velocity_limit) << "\"/>\n";
    joints << "    <dynamics damping=\"" << num(m->dof_damping[m->jnt_dofadr[j]]) << "\"/>\n  </joint>\n";
  }
  std::ostringstream out;
  out << "<?xml version=\"1.0\"?>\n"
      << "<!-- generated from the MuJoCo model by `rcfd urdf`: do not edit (docs/ros.md#the-robot-in-rviz) -->\n"
      << "<robot name=\"" << (o.robot_name.empty() ? "robot" : o.robot_name) << "\">\n";
  for (const auto& [name, rgba] : materials) {
    auto c = [](float v) { return num(std::round(v * 1000.0) / 1000.0); };
    out << "  <material name=\"" << name << "\"><color rgba=\"" << c(rgba[0]) << " " << c(rgba[1]) << " " << c(rgba[2])
        << " " << c(rgba[3]) << "\"/></material>\n";
  }
  out << links.str() << joints.str() << "</robot>\n";
  return out.str();
}

std::string robot_urdf(const MujocoEnv& env, const std::string& link_prefix) {
  UrdfOptions o;
  o.robot_name = env.name();
  o.link_prefix = link_prefix;
  // the observation's velocity clip is the only velocity bound the gym robots have
  if (env.velocity_clip() > 0) o.velocity_limit = env.velocity_clip();
  return mujoco_to_urdf(env.model(), o);
}

}  // namespace rcfd
