// rcfd subsample: keep whole episodes of a transition bag, chosen at random, up to a size.
#include <rcfd_core/autodiff/tensor.h>
#include <rcfd_core/env/env.h>
#include <rcfd_ros/bag_io.h>

#include <algorithm>
#include <cstdio>
#include <iostream>
#include <memory>

#include "common.h"

namespace rcfd_cli {
namespace {

struct SubsampleArgs {
  std::string in, out, compression = "lz4";
  int64_t max_transitions = 100000;
  uint64_t seed = 0;
  bool json = false;
};

// the bag's episodes (ids in order of appearance) and their lengths
void episodes_of(const rcfd::Dataset& d, std::vector<uint32_t>& eps, std::vector<int64_t>& len) {
  for (size_t i = 0; i < d.episode.size(); ++i) {
    if (eps.empty() || d.episode[i] != eps.back()) {
      eps.push_back(d.episode[i]);
      len.push_back(0);
    }
    ++len.back();
  }
}

// whole episodes, chosen uniformly at random without replacement while they fit, kept in their
// original order
std::vector<uint32_t> choose_episodes(const std::vector<uint32_t>& eps, const std::vector<int64_t>& len,
                                      int64_t max_transitions, uint64_t seed) {
  std::vector<size_t> order(eps.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  rcfd::Rng rng(seed);
  for (size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[rng.index(i)]);
  std::vector<size_t> chosen;
  int64_t total = 0;
  for (size_t k : order) {
    if (total + len[k] > max_transitions) continue;
    chosen.push_back(k);
    total += len[k];
  }
  std::sort(chosen.begin(), chosen.end());
  std::vector<uint32_t> keep;
  for (size_t k : chosen) keep.push_back(eps[k]);
  return keep;
}

int run_subsample(const SubsampleArgs& a, const std::string& cmdline) {
  if (a.max_transitions <= 0) throw UserError("--max-transitions must be positive");
  if (!fs::exists(a.in)) throw UserError(a.in + ": no such file");
  double bag_dt = 0;
  const rcfd::Dataset d = read_valid_bag(a.in, nullptr, &bag_dt);
  std::vector<uint32_t> eps;
  std::vector<int64_t> len;
  episodes_of(d, eps, len);
  const std::vector<uint32_t> keep = choose_episodes(eps, len, a.max_transitions, a.seed);
  rcfd::Dataset sub = d.select_episodes(keep);
  sub.info.producer = d.info.producer + " | " + cmdline;
  rcfd_ros::write_transition_bag(a.out, sub, control_period(d, bag_dt, a.in), a.compression);
  std::printf("kept %zu of %zu episodes, %lld of %lld transitions -> %s\n", keep.size(), eps.size(),
              static_cast<long long>(sub.size()), static_cast<long long>(d.size()), a.out.c_str());
  if (a.json)
    std::cout << json({{"in", a.in},
                       {"out", a.out},
                       {"episodes", keep.size()},
                       {"transitions", sub.size()},
                       {"source_episodes", eps.size()},
                       {"source_transitions", d.size()}})
                     .dump()
              << std::endl;
  return 0;
}

}  // namespace

void add_subsample(CLI::App& app, Commands& commands) {
  auto a = std::make_shared<SubsampleArgs>();
  auto* cmd =
      app.add_subcommand("subsample", "keep whole episodes of a transition bag, chosen at random, up to a size");
  cmd->add_option("bag", a->in, "input transition bag")->required();
  cmd->add_option("--out", a->out, "output bag")->required();
  cmd->add_option("--max-transitions", a->max_transitions, "at most this many transitions")->capture_default_str();
  cmd->add_option("--seed", a->seed, "seed of the episode choice")->capture_default_str();
  cmd->add_option("--compression", a->compression, "none, lz4 or bz2")->capture_default_str();
  add_json_flag(cmd, a->json);
  commands.push_back({cmd, [a](const std::string& cmdline) { return run_subsample(*a, cmdline); }});
}

}  // namespace rcfd_cli
