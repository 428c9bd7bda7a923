// Writes the seed corpus of the fuzz targets: small valid inputs the fuzzers mutate.
//   fuzz_corpus test/fuzz/corpus
// transition_bag/: a few hopper transitions (uncompressed, bz2, lz4; with corruption records);
// raw_log/: a short hopper rollout as joint_states + rcfd/reward; bundle/: small deterministic and
// RCFD policies; config/: the shipped robot files; joint_state/: hopper states encoded the way the
// joint_state target reads its bytes.
#include <rcfd_core/algorithms/dt.h>
#include <rcfd_core/env/env.h>
#include <rcfd_core/env/eval.h>
#include <rcfd_core/pipeline/train.h>
#include <rcfd_core/rcfd/runtime.h>
#include <rcfd_core/serving/policy.h>
#include <rcfd_msgs/StepReward.h>
#include <rosbag/bag.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "rcfd_ros/bag_io.h"
#include "rcfd_ros/joint_state_map.h"

namespace fs = std::filesystem;

namespace {

rcfd::Dataset rollout(rcfd::MujocoEnv& env, int n, uint64_t seed) {
  rcfd::Dataset d;
  d.info.env = env.name();
  d.info.observation_names = env.obs_names();
  d.info.action_names = env.act_names();
  d.info.action_low.assign(static_cast<size_t>(env.act_dim()), -1.0f);
  d.info.action_high.assign(static_cast<size_t>(env.act_dim()), 1.0f);
  d.info.producer = "fuzz_corpus";
  auto pi = rcfd::random_policy(env.act_dim(), seed);
  rcfd::VecD o = env.reset(seed), o2(env.obs_dim()), a;
  uint32_t ep = 0, st = 0;
  for (int i = 0; i < n; ++i) {
    pi(o, a);
    const auto s = env.step(a, o2);
    const bool last = i == n - 1;
    d.push(o.cast<float>(), a.cast<float>(), static_cast<float>(s.reward), o2.cast<float>(), s.terminated,
           s.truncated || last, ep, st++);
    o = o2;
    if (s.terminated || s.truncated) {
      o = env.reset(seed + ++ep);
      st = 0;
    }
  }
  d.shrink();
  return d;
}

void write_bytes(const fs::path& p, const std::string& bytes) { std::ofstream(p, std::ios::binary) << bytes; }

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz_corpus OUT_DIR (test/fuzz/corpus)\n");
    return 2;
  }
  const fs::path out = argv[1];
  for (const char* t : {"transition_bag", "raw_log", "bundle", "config", "joint_state"})
    fs::create_directories(out / t);
  rcfd::MujocoEnv env("hopper");

  // transition bags
  const rcfd::Dataset d = rollout(env, 6, 3);
  rcfd_ros::write_transition_bag((out / "transition_bag" / "hopper-6-none.bag").string(), d, env.dt(), "none");
  rcfd_ros::write_transition_bag((out / "transition_bag" / "hopper-6-lz4.bag").string(), d, env.dt(), "lz4");
  std::vector<rcfd::CorruptionEntry> rec(1);
  rec[0].index = 2;
  rec[0].field = "observation";
  rec[0].mode = "random";
  rec[0].dims = {1, 4};
  rec[0].clean = {d.obs(1, 2), d.obs(4, 2)};
  rec[0].corrupted = {d.obs(1, 2) + 1.0f, d.obs(4, 2) - 1.0f};
  rcfd::Dataset c = d;
  c.obs(1, 2) = rec[0].corrupted[0];
  c.obs(4, 2) = rec[0].corrupted[1];
  rcfd_ros::write_transition_bag((out / "transition_bag" / "hopper-6-records-bz2.bag").string(), c, env.dt(), "bz2",
                                 &rec);

  // a raw robot log: joint_states and rcfd/reward, stamped by the step they belong to
  {
    const rcfd_ros::JointStateMap map(env);
    rosbag::Bag bag((out / "raw_log" / "hopper-8.bag").string(), rosbag::bagmode::Write);
    auto pi = rcfd::random_policy(env.act_dim(), 4);
    rcfd::VecD o = env.reset(4), o2(env.obs_dim()), a = rcfd::VecD::Zero(env.act_dim());
    ros::Time stamp(1.0);
    auto js = map.state(env, a);
    js.header.stamp = stamp;
    bag.write("joint_states", stamp, js);
    for (uint32_t k = 0; k < 8; ++k) {
      pi(o, a);
      const auto s = env.step(a, o2);
      o = o2;
      stamp += ros::Duration(env.dt());
      js = map.state(env, a);
      js.header.stamp = stamp;
      bag.write("joint_states", stamp, js);
      rcfd_msgs::StepReward r;
      r.header.stamp = stamp;
      r.episode = 0;
      r.step = k;
      r.reward = s.reward;
      r.terminal = s.terminated;
      r.timeout = k == 7;
      bag.write("rcfd/reward", stamp, r);
    }
  }

  // bundles: a deterministic tanh policy and an RCFD model (untrained policy, GCAN trained briefly)
  {
    rcfd::Rng rng(1);
    rcfd::DeterministicTanhPolicy pi("actor", env.obs_dim(), env.act_dim(), {4});
    pi.init(rng);
    rcfd::ParamList p;
    pi.collect(p);
    rcfd::PolicyMeta m;
    m.algo = "bc";
    m.env = env.name();
    m.obs_names = env.obs_names();
    m.act_names = env.act_names();
    m.hidden = {4};
    m.obs_mean = rcfd::VecF::Zero(env.obs_dim());
    m.obs_std = rcfd::VecF::Ones(env.obs_dim());
    m.producer = "fuzz_corpus";
    rcfd::save_policy_bundle((out / "bundle" / "hopper-bc-4.rcfd").string(), m, p);

    const rcfd::Dataset g = rollout(env, 400, 5);
    rcfd::VecF mean, sd;
    rcfd::obs_stats(g, mean, sd);
    rcfd::GcanConfig gc;
    gc.steps = 20;
    gc.batch = 16;
    gc.hidden = 4;
    gc.embed = 4;
    const rcfd::Gcan gcan = rcfd::train_gcan(g, gc, 1);
    rcfd::RcfdConfig cfg;
    cfg.iql.obs_dim = env.obs_dim();
    cfg.iql.act_dim = env.act_dim();
    cfg.iql.hidden = {4};
    cfg.latent = 2;
    cfg.encoder_hidden = {4};
    cfg.decoder_hidden = {4};
    cfg.actor_hidden = {4};
    rcfd::RcfdAlgorithm algo(cfg, 2);
    m.algo = "rcfd";
    m.obs_mean = mean;
    m.obs_std = sd;
    rcfd::save_rcfd_bundle((out / "bundle" / "hopper-rcfd-4.rcfd").string(), m, algo, &gcan);

    // a Decision Transformer: 4 wide, one block, a context of 2 steps, 10 timesteps
    rcfd::DtConfig dc;
    dc.net.obs_dim = env.obs_dim();
    dc.net.act_dim = env.act_dim();
    dc.net.embed = 4;
    dc.net.layers = 1;
    dc.net.context = 2;
    dc.net.max_steps = 10;
    dc.target_return = 100;
    rcfd::DecisionTransformerNet net("dt", dc.net);
    net.init(rng);
    rcfd::ParamList dp;
    net.collect(dp);
    m.algo = "dt";
    m.hidden = {};
    rcfd::make_dt_bundle(m, dc, dp).save((out / "bundle" / "hopper-dt-4.rcfd").string());
  }

  // robot files, as shipped
  for (const char* f : {"hopper.yaml", "walker2d.yaml", "halfcheetah.yaml", "hopper-twins.yaml"})
    fs::copy_file(fs::path(RCFD_CONFIG_DIR) / f, out / "config" / f, fs::copy_options::overwrite_existing);

  // joint-state sequences in the target's encoding: per message an op byte (not a reset), the
  // number of names, one byte per name (< 200: the model's joint of that index), then position,
  // velocity and effort, each a shape byte (0: one value per name) and values (tag 4: an int16
  // in thousandths)
  {
    const rcfd_ros::JointStateMap map(env);
    for (int file = 0; file < 2; ++file) {
      std::string bytes;
      auto pi = rcfd::random_policy(env.act_dim(), 7 + static_cast<uint64_t>(file));
      rcfd::VecD o = env.reset(7 + static_cast<uint64_t>(file)), o2(env.obs_dim()), a = rcfd::VecD::Zero(env.act_dim());
      auto value = [&bytes](double v) {
        const long q = std::lround(std::clamp(v, -32.0, 32.0) * 1000.0);
        const auto s = static_cast<uint16_t>(static_cast<int16_t>(q));
        bytes += static_cast<char>(4);
        bytes += static_cast<char>(s >> 8);
        bytes += static_cast<char>(s & 0xff);
      };
      for (int k = 0; k < 24; ++k) {
        pi(o, a);
        env.step(a, o2);
        o = o2;
        const auto js = map.state(env, a);
        bytes += static_cast<char>(2);
        bytes += static_cast<char>(js.name.size());
        for (size_t j = 0; j < js.name.size(); ++j) bytes += static_cast<char>(j);
        for (const auto* field : {&js.position, &js.velocity, &js.effort}) {
          bytes += static_cast<char>(0);
          for (double v : *field) value(file == 1 && k == 12 && field == &js.velocity ? 1e9 : v);
        }
      }
      write_bytes(out / "joint_state" / ("hopper-24-" + std::to_string(file)), bytes);
    }
  }
  std::printf("fuzz corpus written to %s\n", out.string().c_str());
  return 0;
}
