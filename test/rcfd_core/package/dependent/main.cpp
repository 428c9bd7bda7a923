// Serves the shipped RCFD bundle through rcfd_core's public headers, as a user's node would.
#include <rcfd_core/serving/policy.h>

#include <cstdio>
int main(int argc, char** argv) {
  rcfd::LoadedPolicy p(argv[1]);
  rcfd::VecF obs = rcfd::VecF::Zero(static_cast<Eigen::Index>(p.meta().obs_names.size()));
  obs(0) = 1.25f;
  rcfd::VecF cmd(static_cast<Eigen::Index>(p.meta().act_names.size()));
  for (int t = 0; t < 3; ++t) rcfd::serve_command(p, obs, cmd, rcfd::CommandRules{3});
  std::printf("command %f %f %f\n", cmd(0), cmd(1), cmd(2));
  return 0;
}
