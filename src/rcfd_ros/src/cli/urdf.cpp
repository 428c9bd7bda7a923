// rcfd urdf: the URDF of a robot's MuJoCo model, for robot_description (docs/ros.md#the-robot-in-rviz).
#include <rcfd_core/data/bundle.h>
#include <rcfd_core/env/env.h>
#include <rcfd_core/env/urdf.h>

#include <iostream>

#include "common.h"

namespace rcfd_cli {
namespace {

struct UrdfArgs {
  std::string robot, prefix, out;
};

int run_urdf(const UrdfArgs& a) {
  const rcfd::MujocoEnv env(a.robot);
  const std::string text = rcfd::robot_urdf(env, a.prefix);
  if (a.out.empty() || a.out == "-") {
    std::cout << text;
    return 0;
  }
  require_out_dir(a.out);
  rcfd::write_file_atomic(a.out, text);
  std::cerr << a.out << ": URDF of " << env.name() << "\n";
  return 0;
}

}  // namespace

void add_urdf(CLI::App& app, Commands& commands) {
  auto a = std::make_shared<UrdfArgs>();
  auto* cmd = app.add_subcommand("urdf", "write the URDF of a robot's MuJoCo model (robot_description)");
  cmd->add_option("--robot", a->robot,
                  "a built-in robot (hopper, walker2d, halfcheetah) or a robot spec file (docs/robot_spec.md)")
      ->required();
  cmd->add_option("--prefix", a->prefix, "prefix of every link name (a second copy of the robot, e.g. repaired/)");
  cmd->add_option("--out", a->out, "file to write (default: standard output)");
  commands.push_back({cmd, [a](const std::string&) { return run_urdf(*a); }});
}

}  // namespace rcfd_cli
