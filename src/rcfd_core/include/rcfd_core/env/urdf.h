// rcfd_core: a URDF of a compiled MuJoCo model, for robot_description, robot_state_publisher and
// rviz (docs/ros.md#the-robot-in-rviz). It keeps MuJoCo's names: one link per body, one joint per
// hinge joint of a body (revolute when limited, continuous otherwise; a body without joints hangs
// on a fixed joint), the inertials (mass, diagonal inertia in the inertial frame) and the geoms as
// visuals (a capsule becomes a cylinder and two spheres). The joints of the body on the world (the
// planar root of the gym robots: slides and a hinge) have no URDF joint: that body is the root link,
// and its pose is the floating-base transform that sim_node publishes (odom -> root link).
//
// Frames: a link's frame is its body's frame moved to the anchor of the body's joint (URDF puts a
// joint's axis through the child link's origin; MuJoCo lets it sit anywhere in the body), so
// inertials and visuals are written relative to that anchor.
#pragma once

#include <string>

struct mjModel_;

namespace rcfd {

struct UrdfOptions {
  std::string robot_name;   // <robot name=...>
  std::string link_prefix;  // prepended to every link name (a second copy of the robot: "repaired/")
  /// <limit velocity=...> of every joint, rad/s (MuJoCo joints have none; 0 writes the model's lack of one)
  double velocity_limit = 0;
};

/// The URDF text of `m`. Throws std::invalid_argument naming the body or joint that URDF cannot
/// express: a ball or free joint below the root, a slide joint below the root, a body with more
/// than one joint below the root, a mesh/plane/height-field/ellipsoid geom on a body.
std::string mujoco_to_urdf(const mjModel_* m, const UrdfOptions& options);

class MujocoEnv;
/// The URDF of one of our robots, as config/urdf/<robot>.urdf holds it: named after the robot, the
/// observation's velocity clip as every joint's velocity limit where the robot has one.
std::string robot_urdf(const MujocoEnv& env, const std::string& link_prefix = "");

}  // namespace rcfd
