// rcfd: the command-line tool. One binary, one subcommand per job (`rcfd <command> --help`).
// Every command validates its inputs before work starts, exits non-zero with a message naming
// the file/field and what was expected, and with --json prints a one-line JSON summary last.
#include <iostream>

#include "common.h"
#include "rcfd_build_commit.h"

int main(int argc, char** argv) {
  using namespace rcfd_cli;
  install_stop_handlers();
  drop_roslaunch_args(argc, argv);
  CLI::App app{"rcfd: robust offline policy learning and serving (RCFD, Electronics 2025, 14, 4064)", "rcfd"};
  app.set_version_flag("--version", std::string("rcfd ") + RCFD_VERSION + ", built from commit " + RCFD_BUILD_COMMIT);
  app.require_subcommand(1);
  Commands commands;
  for (auto add : {add_bench, add_subsample, add_corrupt, add_train, add_analyze, add_inspect, add_import, add_eval,
                   add_collect, add_export, add_urdf, add_render, add_sweep})
    add(app, commands);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    for (const Command& c : commands)
      if (c.app->parsed()) return c.run(command_line(argc, argv));
  } catch (const std::exception& e) {
    std::cerr << "rcfd: error: " << e.what() << std::endl;
    return 2;
  }
  return 1;
}
