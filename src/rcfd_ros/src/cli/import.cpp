// rcfd import: turn a raw robot log (JointState + StepReward, aligned by stamps) into a transition bag.
#include <rcfd_core/env/env.h>
#include <rcfd_ros/bag_io.h>

#include <cstdio>
#include <iostream>
#include <memory>

#include "common.h"

namespace rcfd_cli {
namespace {

struct ImportArgs {
  std::string in, out, robot, compression = "bz2";
  rcfd_ros::RawLogTopics topics;
  bool json = false;
};

int run_import(const ImportArgs& a, const std::string& cmdline) {
  if (a.compression != "none" && a.compression != "lz4" && a.compression != "bz2")
    throw UserError("--compression must be none, lz4 or bz2, got '" + a.compression + "'");
  rcfd_ros::BagReport rep;
  rcfd::Dataset d = rcfd_ros::read_raw_log_bag(a.in, a.robot, a.topics, &rep);
  for (const auto& f : rep.findings)
    std::fprintf(stderr, "%s: %s: %s\n", a.in.c_str(), f.severity.c_str(), f.message.c_str());
  if (!rep.ok()) throw UserError(a.in + ": no usable transitions (see the errors above)");
  d.info.producer += " | " + cmdline;
  rcfd::MujocoEnv env(a.robot);
  rcfd_ros::write_transition_bag(a.out, d, env.dt(), a.compression);
  const auto rets = d.episode_returns();
  std::printf("%lld transitions in %zu episodes (%zu complete) -> %s\n", static_cast<long long>(d.size()),
              d.num_episodes(), rets.size(), a.out.c_str());
  if (a.json)
    std::cout << json({{"in", a.in},
                       {"out", a.out},
                       {"env", d.info.env},
                       {"transitions", d.size()},
                       {"episodes", d.num_episodes()},
                       {"complete_episodes", rets.size()},
                       {"findings", rep.findings.size()}})
                     .dump()
              << std::endl;
  return 0;
}

}  // namespace

void add_import(CLI::App& app, Commands& commands) {
  auto a = std::make_shared<ImportArgs>();
  auto* cmd = app.add_subcommand(
      "import", "turn a raw robot log (JointState + StepReward, aligned by stamps) into a transition bag");
  cmd->add_option("raw", a->in, "raw log bag (e.g. rosbag record joint_states rcfd/reward)")->required();
  cmd->add_option("out", a->out, "transition bag to write")->required();
  cmd->add_option("--robot", a->robot,
                  "a built-in robot (hopper, walker2d, halfcheetah) or a robot spec file (docs/robot_spec.md)")
      ->required();
  cmd->add_option("--joint-states", a->topics.joint_states, "JointState topic in the log")->capture_default_str();
  cmd->add_option("--reward", a->topics.reward, "StepReward topic in the log")->capture_default_str();
  cmd->add_option("--compression", a->compression, "bag compression: none, lz4, bz2")->capture_default_str();
  add_json_flag(cmd, a->json);
  commands.push_back({cmd, [a](const std::string& cmdline) { return run_import(*a, cmdline); }});
}

}  // namespace rcfd_cli
