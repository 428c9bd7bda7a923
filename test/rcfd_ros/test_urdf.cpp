// The URDFs of `rcfd urdf` against the MuJoCo models they come from: the committed files are what
// the generator writes now, urdfdom parses them, the links, joints, limits and inertials are the
// model's, and forward kinematics through the URDF puts every link frame, centre of mass and capsule
// where MuJoCo puts its body, joint anchor and geom, for random joint positions.
#include <gtest/gtest.h>
#include <mujoco/mujoco.h>
#include <rcfd_core/env/env.h>
#include <rcfd_core/env/urdf.h>
#include <urdf/model.h>

#include <Eigen/Geometry>
#include <fstream>
#include <map>
#include <random>
#include <sstream>
#include <string>

#include "rcfd_ros/diagnosis_markers.h"

namespace {

using Iso = Eigen::Isometry3d;

std::string read(const std::string& path) {
  std::ifstream f(path);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

Iso pose(const urdf::Pose& p) {
  Iso t = Iso::Identity();
  t.translation() = Eigen::Vector3d(p.position.x, p.position.y, p.position.z);
  t.linear() = Eigen::Quaterniond(p.rotation.w, p.rotation.x, p.rotation.y, p.rotation.z).toRotationMatrix();
  return t;
}

Eigen::Vector3d v3(const mjtNum* p) { return {p[0], p[1], p[2]}; }
Eigen::Matrix3d mat(const mjtNum* p) { return Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(p); }

class Urdf : public ::testing::TestWithParam<std::string> {};

TEST_P(Urdf, CommittedFileIsTheGeneratorsOutput) {
  const rcfd::MujocoEnv env(GetParam());
  const std::string path = std::string(RCFD_CONFIG_DIR) + "/urdf/" + GetParam() + ".urdf";
  EXPECT_EQ(read(path), rcfd::robot_urdf(env))
      << path << " differs from the model: regenerate it with `rcfd urdf --robot " << GetParam() << " --out " << path
      << "`";
}

TEST_P(Urdf, AgreesWithTheMujocoModel) {
  rcfd::MujocoEnv env(GetParam());
  const mjModel* m = env.model();
  mjData* d = env.data();
  urdf::Model u;
  ASSERT_TRUE(u.initString(rcfd::robot_urdf(env)));
  ASSERT_EQ(u.getName(), env.name());
  ASSERT_EQ(u.getRoot()->name, "torso");
  // one link per body, one joint per hinge below the root, with the model's axis, range and effort
  ASSERT_EQ(u.links_.size(), static_cast<size_t>(m->nbody - 1));
  int hinges = 0;
  for (int b = 1; b < m->nbody; ++b) {
    const auto link = u.getLink(mj_id2name(m, mjOBJ_BODY, b));
    ASSERT_TRUE(link) << mj_id2name(m, mjOBJ_BODY, b);
    ASSERT_TRUE(link->inertial);
    EXPECT_NEAR(link->inertial->mass, m->body_mass[b], 1e-9);
    EXPECT_NEAR(link->inertial->ixx, m->body_inertia[3 * b], 1e-9);
    EXPECT_NEAR(link->inertial->izz, m->body_inertia[3 * b + 2], 1e-9);
    if (m->body_parentid[b] == 0) continue;
    ++hinges;
    const int j = m->body_jntadr[b];
    const auto joint = u.getJoint(mj_id2name(m, mjOBJ_JOINT, j));
    ASSERT_TRUE(joint) << mj_id2name(m, mjOBJ_JOINT, j);
    EXPECT_EQ(joint->type, urdf::Joint::REVOLUTE);
    EXPECT_EQ(joint->child_link_name, link->name);
    EXPECT_EQ(joint->parent_link_name, mj_id2name(m, mjOBJ_BODY, m->body_parentid[b]));
    EXPECT_EQ(Eigen::Vector3d(joint->axis.x, joint->axis.y, joint->axis.z), v3(m->jnt_axis + 3 * j));
    EXPECT_NEAR(joint->limits->lower, m->jnt_range[2 * j], 1e-9);
    EXPECT_NEAR(joint->limits->upper, m->jnt_range[2 * j + 1], 1e-9);
    int u_act = -1;
    for (int a = 0; a < m->nu; ++a)
      if (m->actuator_trnid[2 * a] == j) u_act = a;
    ASSERT_GE(u_act, 0);
    EXPECT_NEAR(joint->limits->effort, env.gear(u_act), 1e-9);
  }
  EXPECT_EQ(u.joints_.size(), static_cast<size_t>(hinges));
  // forward kinematics, random states
  std::mt19937 rng(7);
  for (int trial = 0; trial < 25; ++trial) {
    std::map<std::string, double> q;
    for (int j = 0; j < m->njnt; ++j) {
      const double lo = m->jnt_limited[j] ? m->jnt_range[2 * j] : -1.5,
                   hi = m->jnt_limited[j] ? m->jnt_range[2 * j + 1] : 1.5;
      const double v = std::uniform_real_distribution<double>(lo, hi)(rng);
      d->qpos[m->jnt_qposadr[j]] = v;
      q[mj_id2name(m, mjOBJ_JOINT, j)] = v;
    }
    mj_kinematics(m, d);
    std::map<std::string, Iso> world;  // link frames
    Iso root = Iso::Identity();
    root.translation() = v3(d->xpos + 3);
    root.linear() = mat(d->xmat + 9);
    world["torso"] = root;
    for (int b = 2; b < m->nbody; ++b) {  // bodies come parents first
      const auto link = u.getLink(mj_id2name(m, mjOBJ_BODY, b));
      const auto& joint = link->parent_joint;
      const Eigen::Vector3d axis(joint->axis.x, joint->axis.y, joint->axis.z);
      const Iso t = world.at(joint->parent_link_name) * pose(joint->parent_to_joint_origin_transform) *
                    Eigen::AngleAxisd(q.at(joint->name), axis);
      world[link->name] = t;
      const int j = m->body_jntadr[b];
      EXPECT_LT((t.translation() - v3(d->xanchor + 3 * j)).norm(), 1e-9) << link->name << " frame vs joint anchor";
      EXPECT_LT((t.linear() - mat(d->xmat + 9 * b)).norm(), 1e-9) << link->name << " orientation";
    }
    for (int b = 1; b < m->nbody; ++b) {
      const auto link = u.getLink(mj_id2name(m, mjOBJ_BODY, b));
      const Iso& t = world.at(link->name);
      EXPECT_LT((t * pose(link->inertial->origin).translation() - v3(d->xipos + 3 * b)).norm(), 1e-9)
          << link->name << " centre of mass";
      // each capsule: a cylinder at the geom's centre along its axis, spheres at its ends
      std::vector<Eigen::Vector3d> cylinders, spheres;
      for (const auto& vis : link->visual_array) {
        const Iso v = t * pose(vis->origin);
        if (vis->geometry->type == urdf::Geometry::CYLINDER) cylinders.push_back(v.translation());
        if (vis->geometry->type == urdf::Geometry::SPHERE) spheres.push_back(v.translation());
      }
      ASSERT_EQ(cylinders.size(), static_cast<size_t>(m->body_geomnum[b])) << link->name;
      ASSERT_EQ(spheres.size(), 2 * cylinders.size());
      for (int k = 0; k < m->body_geomnum[b]; ++k) {
        const int g = m->body_geomadr[b] + k;
        ASSERT_EQ(m->geom_type[g], mjGEOM_CAPSULE);
        const Eigen::Vector3d c = v3(d->geom_xpos + 3 * g);
        const Eigen::Vector3d half = mat(d->geom_xmat + 9 * g).col(2) * m->geom_size[3 * g + 1];
        EXPECT_LT((cylinders[static_cast<size_t>(k)] - c).norm(), 1e-9) << link->name;
        EXPECT_LT((spheres[static_cast<size_t>(2 * k)] - (c - half)).norm(), 1e-9) << link->name;
        EXPECT_LT((spheres[static_cast<size_t>(2 * k + 1)] - (c + half)).norm(), 1e-9) << link->name;
      }
    }
  }
}

TEST_P(Urdf, PrefixRenamesEveryLinkAndNoJoint) {
  const rcfd::MujocoEnv env(GetParam());
  urdf::Model plain, ghost;
  ASSERT_TRUE(plain.initString(rcfd::robot_urdf(env)));
  ASSERT_TRUE(ghost.initString(rcfd::robot_urdf(env, "repaired/")));
  ASSERT_EQ(plain.links_.size(), ghost.links_.size());
  for (const auto& [name, link] : plain.links_) EXPECT_TRUE(ghost.getLink("repaired/" + name)) << name;
  for (const auto& [name, joint] : plain.joints_) EXPECT_TRUE(ghost.getJoint(name)) << name;
}

TEST_P(Urdf, MarkerLayoutPutsEveryObservedJointOnALink) {
  const rcfd::MujocoEnv env(GetParam());
  const auto layout = rcfd_ros::MarkerLayout::make(rcfd::robot_urdf(env), env.joint_names());
  EXPECT_EQ(layout.root_link, "torso");
  EXPECT_EQ(layout.link_of_joint.at("rootz"), "torso");
  EXPECT_EQ(layout.link_of_joint.at("rooty"), "torso");
  EXPECT_EQ(layout.links.front(), "torso");
  EXPECT_EQ(layout.links.size(), static_cast<size_t>(env.model()->nbody - 1));  // every body carries a joint
  // a diagnosis flagging one channel turns exactly its link red
  rcfd_msgs::Diagnosis d;
  for (const auto& n : env.obs_names()) {
    rcfd_msgs::ChannelDiagnosis c;
    c.name = n;
    c.corrupted = n == env.act_names()[1] + "/velocity";
    d.channels.push_back(c);
  }
  rcfd_msgs::ChannelDiagnosis bad;
  bad.name = "no_such_joint/position";
  bad.corrupted = true;
  d.channels.push_back(bad);
  std::vector<std::string> unknown;
  const auto markers = rcfd_ros::diagnosis_markers(d, layout, &unknown);
  EXPECT_EQ(unknown, std::vector<std::string>{"no_such_joint/position"});
  ASSERT_EQ(markers.markers.size(), layout.links.size() + 1);
  for (size_t i = 0; i < layout.links.size(); ++i) {
    const bool red = layout.links[i] == layout.link_of_joint.at(env.act_names()[1]);
    EXPECT_EQ(markers.markers[i].header.frame_id, layout.links[i]);
    EXPECT_EQ(markers.markers[i].color.r > 0.5f, red) << layout.links[i];
  }
  EXPECT_NE(markers.markers.back().text.find(env.act_names()[1] + "/velocity"), std::string::npos);
}

INSTANTIATE_TEST_SUITE_P(Robots, Urdf, ::testing::Values("hopper", "walker2d", "halfcheetah"));

}  // namespace
