// rcfd inspect: describe and validate a transition bag (.bag) or a model bundle (.rcfd).
#include <rcfd_core/data/bundle.h>
#include <rcfd_ros/bag_io.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <map>
#include <memory>

#include "common.h"

namespace rcfd_cli {
namespace {

struct InspectArgs {
  std::string path, raw_env;
  bool json = false;
};

void print_returns(const std::vector<double>& rets, json& j) {
  if (rets.empty()) return;
  double mean = 0, lo = rets[0], hi = rets[0];
  for (double r : rets) {
    mean += r;
    lo = std::min(lo, r);
    hi = std::max(hi, r);
  }
  mean /= rets.size();
  std::printf("  episode return: mean %.1f, min %.1f, max %.1f\n", mean, lo, hi);
  j["return_mean"] = mean;
  j["return_min"] = lo;
  j["return_max"] = hi;
}

void print_corruption_records(const std::vector<rcfd::CorruptionEntry>& records, json& j) {
  if (records.empty()) return;
  std::map<std::string, size_t> per_field;
  for (const auto& r : records) per_field[r.field + " (" + r.mode + ")"]++;
  std::printf("  corruption records: %zu\n", records.size());
  for (const auto& [f, c] : per_field) {
    std::printf("    %-34s %zu\n", f.c_str(), c);
    j["corruption"][f] = c;
  }
}

// mean, std, min and max of every observation and action channel and of the reward
void print_channels(const rcfd::Dataset& d, json& j) {
  std::printf("  %-28s %10s %10s %10s %10s\n", "channel", "mean", "std", "min", "max");
  auto stats = [&](const std::string& name, const Eigen::Ref<const Eigen::RowVectorXf>& row) {
    const double mean = row.cast<double>().mean();
    const double sd = std::sqrt(std::max(0.0, row.cast<double>().array().square().mean() - mean * mean));
    std::printf("  %-28s %10.4f %10.4f %10.4f %10.4f\n", name.c_str(), mean, sd, row.minCoeff(), row.maxCoeff());
    j["channels"][name] = {{"mean", mean}, {"std", sd}, {"min", row.minCoeff()}, {"max", row.maxCoeff()}};
  };
  for (int i = 0; i < d.obs_dim(); ++i) stats(d.info.observation_names[static_cast<size_t>(i)], d.obs.row(i));
  for (int i = 0; i < d.act_dim(); ++i) stats("action/" + d.info.action_names[static_cast<size_t>(i)], d.act.row(i));
  stats("reward", d.rew.row(0));
}

int inspect_bag(const InspectArgs& a) {
  rcfd_ros::BagReport rep;
  std::vector<rcfd::CorruptionEntry> records;
  const rcfd::Dataset d = a.raw_env.empty() ? rcfd_ros::read_transition_bag(a.path, &rep, &records)
                                            : rcfd_ros::read_raw_log_bag(a.path, a.raw_env, {}, &rep);
  const auto rets = d.episode_returns();
  json j;
  j["file"] = a.path;
  j["kind"] = "transition_bag";
  j["env"] = d.info.env;
  j["transitions"] = d.size();
  j["episodes"] = d.num_episodes();
  j["complete_episodes"] = rets.size();
  std::printf("transition bag %s\n  env %s, %lld transitions, %zu episodes (%zu complete), %.1f s of data\n",
              a.path.c_str(), d.info.env.c_str(), static_cast<long long>(d.size()), d.num_episodes(), rets.size(),
              rep.duration_s);
  std::printf("  producer: %s\n", d.info.producer.c_str());
  print_returns(rets, j);
  size_t terminals = 0, timeouts = 0;
  for (size_t i = 0; i < d.terminal.size(); ++i) {
    terminals += d.terminal[i];
    timeouts += d.timeout[i];
  }
  std::printf("  terminals %zu, timeouts %zu\n", terminals, timeouts);
  print_corruption_records(records, j);
  j["terminals"] = terminals;
  j["timeouts"] = timeouts;
  print_channels(d, j);
  std::printf("  validation: %s\n", rep.findings.empty() ? "no findings" : "");
  for (const auto& f : rep.findings) {
    std::printf("    %s: %s\n", f.severity.c_str(), f.message.c_str());
    j["findings"].push_back({{"severity", f.severity}, {"message", f.message}});
  }
  j["ok"] = rep.ok();
  if (a.json) std::cout << j.dump() << std::endl;
  return rep.ok() ? 0 : 3;
}

int inspect_bundle(const InspectArgs& a) {
  const std::string& path = a.path;
  const rcfd::Bundle b = rcfd::Bundle::load(path);
  json j;
  j["file"] = path;
  j["kind"] = "model_bundle";
  j["format_version"] = b.meta("rcfd.format_version");
  size_t n_values = 0;
  std::printf("model bundle %s (format version %s, checksum OK)\n", path.c_str(),
              b.meta("rcfd.format_version").c_str());
  std::printf("metadata:\n");
  for (const auto& [k, v] : b.metadata) {
    std::printf("  %-28s %s\n", k.c_str(), v.size() > 100 ? (v.substr(0, 97) + "...").c_str() : v.c_str());
    j["metadata"][k] = v;
  }
  std::printf("tensors:\n");
  for (const auto& [name, m] : b.tensors) {
    std::printf("  %-28s %ldx%ld\n", name.c_str(), static_cast<long>(m.rows()), static_cast<long>(m.cols()));
    j["tensors"][name] = {m.rows(), m.cols()};
    n_values += static_cast<size_t>(m.size());
    if (!m.allFinite()) throw UserError(path + ": tensor '" + name + "' holds NaN or Inf");
  }
  std::printf("%zu tensors, %zu parameters\n", b.tensors.size(), n_values);
  j["num_tensors"] = b.tensors.size();
  j["num_values"] = n_values;
  if (a.json) std::cout << j.dump() << std::endl;
  return 0;
}

int run_inspect(const InspectArgs& a) {
  if (!fs::exists(a.path)) throw UserError(a.path + ": no such file");
  const std::string ext = fs::path(a.path).extension().string();
  if (ext == ".bag") return inspect_bag(a);
  if (ext != ".rcfd" && ext != ".safetensors")
    throw UserError(a.path + ": unknown file type '" + ext +
                    "', expected a transition bag (.bag) or a model bundle (.rcfd)");
  return inspect_bundle(a);
}

}  // namespace

void add_inspect(CLI::App& app, Commands& commands) {
  auto a = std::make_shared<InspectArgs>();
  auto* cmd = app.add_subcommand("inspect", "describe and validate a transition bag (.bag) or a model bundle (.rcfd)");
  cmd->add_option("file", a->path, "file to inspect")->required();
  add_json_flag(cmd, a->json);
  cmd->add_option("--raw-env", a->raw_env,
                  "read a raw robot log (joint_states, rcfd/reward as rcfd_msgs/StepReward) for this robot");
  commands.push_back({cmd, [a](const std::string&) { return run_inspect(*a); }});
}

}  // namespace rcfd_cli
