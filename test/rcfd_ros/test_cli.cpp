// The rcfd tool as a user runs it: a real process, exit codes and messages.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <rcfd_core/autodiff/gemm.h>
#include <rcfd_core/data/bundle.h>
#include <rcfd_core/serving/policy.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <thread>
#include <vector>

namespace fs = std::filesystem;

namespace {
struct Result {
  int rc;
  std::string out;
};
// runs a shell command, stdout and stderr together
Result run_shell(const std::string& cmd) {
  FILE* p = ::popen((cmd + " 2>&1").c_str(), "r");
  std::string out;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = std::fread(buf.data(), 1, buf.size(), p)) > 0) out.append(buf.data(), n);
  const int st = ::pclose(p);
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, out};
}
// runs `rcfd args` (in `cwd` when given), stdout and stderr together
Result run(const std::string& args, const std::string& cwd = "") {
  return run_shell((cwd.empty() ? "" : "cd '" + cwd + "' && ") + std::string(RCFD_BIN) + " " + args);
}
std::string last_line(const std::string& s) {
  auto e = s.find_last_not_of('\n');
  auto b = s.rfind('\n', e);
  return s.substr(b == std::string::npos ? 0 : b + 1, e - (b == std::string::npos ? 0 : b + 1) + 1);
}
// every tensor of bundle `b` equals bundle `a`'s, bit for bit
void expect_same_policy(const std::string& a_path, const std::string& b_path, const std::string& what) {
  const rcfd::Bundle a = rcfd::Bundle::load(a_path);
  const rcfd::Bundle b = rcfd::Bundle::load(b_path);
  ASSERT_EQ(a.tensors.size(), b.tensors.size()) << what;
  for (const auto& [name, t] : a.tensors) {
    ASSERT_TRUE(b.tensors.count(name)) << name;
    EXPECT_TRUE((t.array() == b.tensors.at(name).array()).all()) << name << " differs " << what;
  }
}
}  // namespace

TEST(Cli, InspectModelBundleJson) {
  const fs::path dir = fs::temp_directory_path() / ("rcfd_cli_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  rcfd::Bundle b;
  b.tensors["actor.l0.weight"] = rcfd::MatF::Constant(4, 3, 0.5f);
  b.metadata["algo"] = "iql";
  b.save((dir / "m.rcfd").string());
  Result r = run("inspect " + (dir / "m.rcfd").string() + " --json");
  EXPECT_EQ(r.rc, 0) << r.out;
  const auto j = nlohmann::json::parse(last_line(r.out));
  EXPECT_EQ(j["num_values"], 12);
  EXPECT_EQ(j["metadata"]["algo"], "iql");

  // a corrupted file: non-zero exit and a message naming the file
  {
    FILE* f = std::fopen((dir / "m.rcfd").c_str(), "r+b");
    std::fseek(f, -2, SEEK_END);
    std::fputc(0x7f, f);
    std::fclose(f);
  }
  r = run("inspect " + (dir / "m.rcfd").string());
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.out.find("m.rcfd"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("checksum mismatch"), std::string::npos) << r.out;
  fs::remove_all(dir);
}

// A robot that is only logged (a spec without a model, its reward recorded): rcfd train needs no
// simulation of it. It trains without evaluations and the bundle carries the spec's gears; a log
// of another robot, or one whose actions differ from the spec's actuators, is refused.
TEST(Cli, TrainsARobotThatHasNoModelWithoutEvaluations) {
  const fs::path dir = fs::temp_directory_path() / ("rcfd_cli_nomodel_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string ws = RCFD_WORKSPACE_DIR, bag = ws + "/bags/planar_arm-full-replay.bag";
  std::ofstream(dir / "arm.yaml")
      << "name: planar_arm\nactuators: [{joint: shoulder, gear: 15}, {joint: elbow, gear: 8}]\n"
      << "reward: {source: topic}\n";
  std::ofstream(dir / "train.yaml") << "defaults: " << ws << "/config/defaults.yaml\nenv: arm.yaml\n";
  const std::string out = (dir / "arm.rcfd").string();
  Result r = run("train --algo iql --bag " + bag + " --config " + (dir / "train.yaml").string() + " --steps 50 --out " +
                 out + " --run-dir " + (dir / "run").string() + " --json");
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("has no model: training without evaluations"), std::string::npos) << r.out;
  const auto j = nlohmann::json::parse(last_line(r.out));
  EXPECT_TRUE(!j.contains("eval_curve") || j.at("eval_curve").empty()) << j.dump();
  EXPECT_TRUE(j.at("final_normalized").is_null()) << "no evaluation, no score: " << j.dump();
  const rcfd::LoadedPolicy p(out);
  EXPECT_EQ(p.meta().env, "planar_arm");
  EXPECT_EQ(p.meta().gear, (std::vector<double>{15, 8}));
  EXPECT_EQ(p.meta().velocity_clip, 0.0);
  // the hopper's log is not this robot's; nor is a spec whose actuators differ from the log's actions
  r = run("train --algo iql --bag " + ws + "/bags/hopper-medium-replay.bag --config " + (dir / "train.yaml").string() +
          " --steps 50 --out " + out + " --run-dir " + (dir / "run2").string());
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.out.find("the log comes from robot 'hopper' but the robot spec"), std::string::npos) << r.out;
  std::ofstream(dir / "arm.yaml")
      << "name: planar_arm\nactuators: [{joint: shoulder, gear: 15}]\nreward: {source: topic}\n";
  r = run("train --algo iql --bag " + bag + " --config " + (dir / "train.yaml").string() + " --steps 50 --out " + out +
          " --run-dir " + (dir / "run3").string());
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.out.find("action 1: log has 'elbow', robot has '(none)'"), std::string::npos) << r.out;
  fs::remove_all(dir);
}

TEST(Cli, BadInputsExitNonZeroWithAMessage) {
  Result r = run("inspect /nonexistent/file.rcfd");
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.out.find("/nonexistent/file.rcfd: no such file"), std::string::npos) << r.out;
  r = run("frobnicate");
  EXPECT_NE(r.rc, 0);
  r = run("bench engine --steps 0 --no-torch");
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.out.find("--steps must be positive"), std::string::npos) << r.out;
  const std::string bag = std::string(RCFD_WORKSPACE_DIR) + "/bags/hopper-medium-replay.bag";
  const std::string cfg = std::string(RCFD_WORKSPACE_DIR) + "/config/hopper.yaml";
  r = run("train --algo iql --bag " + bag + " --config " + cfg + " --out /tmp/never.rcfd --matmul fp16");
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.out.find("--matmul: matmul precision: 'fp16', expected fp32 or bf16"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists("/tmp/never.rcfd"));
}

// `rcfd --version` names the commit the binary was built from: this checkout's, as git says
TEST(Cli, VersionNamesTheCommitTheBinaryWasBuiltFrom) {
  const Result v = run("--version");
  ASSERT_EQ(v.rc, 0) << v.out;
  EXPECT_EQ(v.out.rfind("rcfd ", 0), 0u) << v.out;
  const Result head = run_shell("git -C '" + std::string(RCFD_WORKSPACE_DIR) + "' rev-parse --short=12 HEAD");
  if (head.rc != 0) GTEST_SKIP() << "not a git checkout: the binary says " << v.out;
  EXPECT_NE(v.out.find("built from commit " + last_line(head.out)), std::string::npos)
      << v.out << " (HEAD " << head.out << ")";
}

// `bench train` on a list of algorithms; with IQL and RCFD both it states RCFD's step over IQL's
// (the training-speed goal) and records it in the JSON; a wrong name in the list is refused
TEST(Cli, BenchTrainStatesRcfdOverIql) {
  Result r = run("bench train --algo iql,rcfd --steps 2 --threads 1 --no-torch --no-bf16 --json");
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("rcfd step / iql step, fp32: 1 thread(s) "), std::string::npos) << r.out;
  const auto j = nlohmann::json::parse(last_line(r.out));
  ASSERT_TRUE(j.contains("rcfd_over_iql")) << r.out;
  const double ratio = j["rcfd_over_iql"]["1"].get<double>();
  EXPECT_NEAR(ratio,
              j["algos"]["rcfd"]["step_ms_by_threads"]["1"].get<double>() /
                  j["algos"]["iql"]["step_ms_by_threads"]["1"].get<double>(),
              1e-9);
  EXPECT_GT(ratio, 0.5);  // RCFD's step holds IQL's value learning and more
  r = run("bench train --algo iql,sac --steps 2 --threads 1 --no-torch");
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.out.find("--algo:"), std::string::npos) << r.out;
}

// a short IQL run with bf16 products on the CPU's bf16 kernel: it trains, says which, records it in
// the bundle, and repeats exactly
TEST(Cli, TrainWithBf16Products) {
  const fs::path dir = fs::temp_directory_path() / ("rcfd_cli_bf16_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string bag = std::string(RCFD_WORKSPACE_DIR) + "/bags/hopper-medium-replay.bag";
  const std::string cfg = std::string(RCFD_WORKSPACE_DIR) + "/config/hopper.yaml";
  auto train = [&](const std::string& name) {
    return run("train --algo iql --bag " + bag + " --config " + cfg +
               " --steps 300 --eval-every 300 --eval-episodes 1 " + "--seed 4 --matmul bf16 --out " +
               (dir / (name + ".rcfd")).string() + " --run-dir " + (dir / name).string() + " --json");
  };
  const Result a = train("a");
  if (a.rc != 0 && a.out.find("offers neither the AMX-BF16 tile unit nor AVX512-BF16") != std::string::npos)
    GTEST_SKIP() << "no bf16 kernel here";
  ASSERT_EQ(a.rc, 0) << a.out;
  const std::string kernel = rcfd::bf16_kernel_name(rcfd::best_bf16_kernel());
  EXPECT_NE(a.out.find("bf16 (" + kernel + ") products"), std::string::npos) << a.out;
  const auto ja = nlohmann::json::parse(last_line(a.out));
  EXPECT_EQ(ja["matmul"], "bf16");
  EXPECT_EQ(ja["matmul_kernel"], kernel);
  EXPECT_EQ(rcfd::Bundle::load((dir / "a.rcfd").string()).meta("rcfd.matmul_kernel"), kernel);
  EXPECT_TRUE(std::isfinite(ja["final_return"].get<double>()));
  const Result b = train("b");
  ASSERT_EQ(b.rc, 0) << b.out;
  EXPECT_EQ(nlohmann::json::parse(last_line(b.out))["final_return"], ja["final_return"]);
  // resuming a bf16 run with float32 products would not be exact: refused, naming the checkpoint
  const Result c = run("train --algo iql --bag " + bag + " --config " + cfg + " --steps 600 --eval-every 300 " +
                       "--eval-episodes 1 --seed 4 --matmul fp32 --resume --out " + (dir / "a.rcfd").string() +
                       " --run-dir " + (dir / "a").string());
  EXPECT_NE(c.rc, 0) << c.out;
  EXPECT_NE(c.out.find("was trained with bf16 products, this run uses fp32 (resume with --matmul bf16)"),
            std::string::npos)
      << c.out;
  EXPECT_NE(c.out.find((dir / "a" / "checkpoint.rcfd").string()), std::string::npos) << c.out;
  fs::remove_all(dir);
}

// RDT on a log with corrupted actions: its correction scored against the bag's CorruptionRecords
// in --json, and the bundle served by `rcfd eval` as training evaluated it (context, return-to-go)
TEST(Cli, TrainRdtReportsItsCorrectionAndServesAsEvaluated) {
  const fs::path dir = fs::temp_directory_path() / ("rcfd_cli_rdt_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string ws = RCFD_WORKSPACE_DIR;
  const std::string bag = (dir / "act.bag").string(), cfg = (dir / "hopper.yaml").string();
  const Result c = run("corrupt --in " + ws + "/bags/hopper-medium-replay.bag --out " + bag +
                       " --element act --mode random --rate 0.3 --scale 1.0 --seed 0");
  ASSERT_EQ(c.rc, 0) << c.out;
  // a small transformer, corrections from the third step at a low threshold (so some happen)
  std::ofstream(cfg) << "defaults: " << ws << "/config/defaults.yaml\nenv: hopper\nrdt:\n  embed: 16\n  layers: 1\n"
                     << "  context: 5\n  correct_start: 2\n  correct_actions_z: 0.5\n";
  const Result t = run("train --algo rdt --bag " + bag + " --config " + cfg +
                       " --steps 6 --eval-every 0 --eval-episodes 1 --seed 1 --out " + (dir / "rdt.rcfd").string() +
                       " --run-dir " + (dir / "run").string() + " --json");
  ASSERT_EQ(t.rc, 0) << t.out;
  const auto j = nlohmann::json::parse(last_line(t.out));
  ASSERT_TRUE(j.contains("correction") && j["correction"].is_object()) << j.dump();
  const auto& a = j["correction"]["action"];
  EXPECT_GT(a["corrupted"].get<int>(), 10000) << a.dump();  // about 0.3 of the 50,000 actions
  EXPECT_GT(a["transitions_corrected"].get<int>(), 0) << a.dump();
  EXPECT_GE(a["precision"].get<double>(), 0.0);
  EXPECT_LE(a["precision"].get<double>(), 1.0);
  EXPECT_EQ(j["correction"], nlohmann::json::parse(std::ifstream(dir / "run" / "report.json"))["correction"]);
  // served by rcfd eval from the same initial state (seed 42): training's final return exactly
  const Result e = run("eval --env hopper --model " + (dir / "rdt.rcfd").string() + " --episodes 1 --seed 42 --json");
  ASSERT_EQ(e.rc, 0) << e.out;
  EXPECT_DOUBLE_EQ(nlohmann::json::parse(last_line(e.out))["returns"][0].get<double>(),
                   j["final_return"].get<double>());
  fs::remove_all(dir);
}

TEST(Cli, CollectInspectSubsampleEval) {
  const fs::path dir = fs::temp_directory_path() / ("rcfd_cli_pipe_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string bag = (dir / "h.bag").string();
  Result r =
      run("collect --env hopper --max-steps 600 --start-steps 300 --eval-every 300 --eval-episodes 1 --seed 3 --out " +
          bag + " --json");
  ASSERT_EQ(r.rc, 0) << r.out;
  auto j = nlohmann::json::parse(last_line(r.out));
  EXPECT_EQ(j["transitions"], 600);
  EXPECT_EQ(j["mujoco_warnings"], 0);
  EXPECT_TRUE(fs::exists(dir / "h.sac.rcfd"));

  r = run("inspect " + bag + " --json");
  ASSERT_EQ(r.rc, 0) << r.out;
  j = nlohmann::json::parse(last_line(r.out));
  EXPECT_EQ(j["transitions"], 600);
  EXPECT_EQ(j["env"], "hopper");
  EXPECT_TRUE(j["ok"].get<bool>());
  EXPECT_TRUE(j["channels"].contains("thigh_joint/velocity"));

  const std::string sub = (dir / "sub.bag").string();
  r = run("subsample " + bag + " --out " + sub + " --max-transitions 200 --json");
  ASSERT_EQ(r.rc, 0) << r.out;
  j = nlohmann::json::parse(last_line(r.out));
  EXPECT_LE(j["transitions"].get<int>(), 200);
  EXPECT_GT(j["transitions"].get<int>(), 0);
  r = run("inspect " + sub + " --json");
  EXPECT_EQ(r.rc, 0) << r.out;

  // corruption, random and adversarial (a tiny attacker trained and cached on the way)
  const std::string cor = (dir / "c.bag").string();
  r = run("corrupt --in " + bag + " --out " + cor + " --element obs,rew --mode random --seed 2 --json");
  ASSERT_EQ(r.rc, 0) << r.out;
  j = nlohmann::json::parse(last_line(r.out));
  EXPECT_GT(j["elements"]["obs"]["corrupted"].get<int>(), 100);
  r = run("inspect " + cor + " --json");
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_GT(nlohmann::json::parse(last_line(r.out))["corruption"]["observation (random)"].get<int>(), 100);
  r = run("corrupt --in " + cor + " --out " + (dir / "cc.bag").string() + " --element act");
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.out.find("already corrupted"), std::string::npos) << r.out;
  const std::string adv = (dir / "a.bag").string();
  r = run("corrupt --in " + bag + " --out " + adv +
          " --element act --mode adversarial --attacker-steps 50 --pgd-iterations 5 --config " +
          std::string(RCFD_CONFIG_DIR) + "/hopper.yaml --json");
  ASSERT_EQ(r.rc, 0) << r.out;
  j = nlohmann::json::parse(last_line(r.out));
  EXPECT_TRUE(fs::exists(dir / "h.edac.rcfd"));
  EXPECT_TRUE(std::isfinite(j["elements"]["act"]["q_after"].get<double>()));  // lowering Q: test_corrupt.cpp
  r = run("corrupt --in " + bag + " --out " + adv + " --element speed");
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.out.find("--element: 'speed', expected obs, act, rew or dyn"), std::string::npos) << r.out;

  r = run("eval --env hopper --policy random --episodes 3 --seed 1 --json");
  ASSERT_EQ(r.rc, 0) << r.out;
  j = nlohmann::json::parse(last_line(r.out));
  EXPECT_EQ(j["episodes"], 3);
  EXPECT_EQ(j["mujoco_warnings"], 0);

  r = run("collect --env hopper --out /nonexistent/dir/x.bag");
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.out.find("/nonexistent/dir"), std::string::npos) << r.out;
  r = run("eval --env ant");
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.out.find("unknown robot 'ant'"), std::string::npos) << r.out;
  fs::remove_all(dir);
}

TEST(Cli, ShippedBundleDetectsLiveCorruptionWithFewFalseAlarms) {
  // the shipped RCFD bundle against the paper's random observation corruption (rate 0.3) in the
  // in-process sim: nearly every corrupted state is caught (an episode's first state is not
  // judged: it has no past), and a clean state after a corrupted one is judged against the
  // repaired past too and with raised thresholds (per-message precision was 0.58 without either,
  // 0.77 with the first, 0.92 with both)
  const fs::path trace = fs::temp_directory_path() / ("rcfd_cli_trace_" + std::to_string(::getpid()) + ".csv");
  const Result r = run(std::string("eval --env hopper --model ") + RCFD_SHIPPED_BUNDLE +
                       " --episodes 20 --seed 8 --obs-noise 0.3 --json --trace " + trace.string());
  ASSERT_EQ(r.rc, 0) << r.out;
  std::string line, json_line;
  std::istringstream lines(r.out);
  while (std::getline(lines, line))
    if (!line.empty() && line[0] == '{') json_line = line;
  ASSERT_FALSE(json_line.empty()) << r.out;
  const auto j = nlohmann::json::parse(json_line);
  const auto& d = j.at("detection");
  const auto& rt = j.at("runtime");
  std::printf(
      "shipped bundle, live random corruption 0.3: precision %.3f recall %.3f over %d states; false-alarm rate %.3f\n",
      d.at("precision").get<double>(), d.at("recall").get<double>(), d.at("steps").get<int>(),
      rt.at("false_alarm_rate").get<double>());
  EXPECT_GT(d.at("recall").get<double>(), 0.97);
  EXPECT_GT(d.at("precision").get<double>(), 0.85);
  EXPECT_LT(rt.at("false_alarm_rate").get<double>(), 0.08);
  EXPECT_EQ(rt.at("steps").get<int>(), d.at("steps").get<int>());
  EXPECT_GT(d.at("steps").get<int>(), 1000);
  // --trace: one row per step, the columns named after the channels; its corrupted and flagged
  // columns give the same counts as the summary
  std::ifstream in(trace);
  std::string header;
  ASSERT_TRUE(std::getline(in, header)) << trace;
  EXPECT_EQ(header.rfind("episode,step,corrupted,flagged,action:thigh_joint,", 0), 0u) << header;
  EXPECT_NE(header.find(",true:foot_joint/velocity,received:foot_joint/velocity,used:foot_joint/velocity,"
                        "score:foot_joint/velocity,threshold:foot_joint/velocity"),
            std::string::npos);
  int rows = 0, flagged = 0, false_alarms = 0;
  while (std::getline(in, line)) {
    std::istringstream f(line);
    std::string ep, st, corrupted, nflag;
    std::getline(f, ep, ',');
    std::getline(f, st, ',');
    std::getline(f, corrupted, ',');
    std::getline(f, nflag, ',');
    ++rows;
    flagged += std::stoi(nflag) > 0;
    false_alarms += corrupted == "0" && std::stoi(nflag) > 0;
  }
  EXPECT_EQ(rows, d.at("steps").get<int>());
  EXPECT_EQ(flagged, rt.at("flagged_steps").get<int>());
  EXPECT_EQ(false_alarms, rt.at("false_alarms").get<int>());
  // the trace's plot: detection over an episode against the truth (Debian's python3-matplotlib)
  const std::string plot = std::string(RCFD_WORKSPACE_DIR) + "/src/rcfd_ros/scripts/plot_trace.py";
  const fs::path png = fs::temp_directory_path() / ("rcfd_cli_trace_" + std::to_string(::getpid()) + ".png");
  Result p = run_shell("/usr/bin/python3 " + plot + " " + trace.string() + " " + png.string() + " --episode 1");
  ASSERT_EQ(p.rc, 0) << p.out;
  EXPECT_NE(p.out.find("episode 1, "), std::string::npos) << p.out;
  EXPECT_NE(p.out.find(" steps, 11 channels"), std::string::npos) << p.out;
  EXPECT_GT(fs::file_size(png), 10000u);
  p = run_shell("/usr/bin/python3 " + plot + " " + trace.string() + " " + png.string() + " --channels nope/position");
  EXPECT_NE(p.rc, 0);
  EXPECT_NE(p.out.find("has no channel nope/position"), std::string::npos) << p.out;
  fs::remove(png);
  fs::remove(trace);
}

TEST(Cli, AnalyzeExportsAndPlotsFromAnotherDirectory) {
  // run where the workspace is not: the t-SNE export lands in the working directory, and
  // plot_tsne.py is found in the rcfd_ros package, not relative to it
  const fs::path dir = fs::temp_directory_path() / ("rcfd_cli_analyze_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string args =
      std::string("analyze --model ") + RCFD_SHIPPED_BUNDLE + " --bag " + RCFD_WORKSPACE_DIR +
      "/bags/hopper-medium-replay.bag --samples 20 --bootstrap 20 --tsne-points 50 --tsne-out x.csv";
  Result r = run(args + " --ksg-draws 5 --json", dir.string());
  ASSERT_EQ(r.rc, 0) << r.out;
  auto j = nlohmann::json::parse(last_line(r.out));
  EXPECT_EQ(j["tsne_export"], "x.csv");
  EXPECT_EQ(j["mutual_information"]["samples"], 20);
  // the KSG estimate on 200 states and its spread over 5 independent draws of 200 (the first is the estimate)
  const auto& ksg = j["mutual_information"]["ksg_large"];
  EXPECT_EQ(ksg["samples"], 200);
  EXPECT_EQ(ksg["draws"], 5);
  const double low = ksg["range95"][0], high = ksg["range95"][1], est = ksg["nats"], sd = ksg["draws_sd"];
  EXPECT_LE(low, est);
  EXPECT_GE(high, est);
  EXPECT_LT(low, high) << "independent draws of states give different estimates";
  EXPECT_GT(sd, 0.0);
  EXPECT_GE(double(ksg["draws_mean"]), low);
  EXPECT_LE(double(ksg["draws_mean"]), high);
  EXPECT_TRUE(j.contains("detection_gcan_only")) << r.out;
  std::ifstream csv(dir / "x.csv");
  std::string header;
  ASSERT_TRUE(std::getline(csv, header));
  EXPECT_EQ(header.rfind("kind,index,f0,", 0), 0u) << header;
  r = run(std::string("analyze --model ") + RCFD_SHIPPED_BUNDLE + " --bag x.bag --plot x.png", dir.string());
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.out.find("rcfd: error: --plot needs --tsne-out"), std::string::npos) << r.out;
  r = run(args + " --ksg-draws 0", dir.string());
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.out.find("rcfd: error: --ksg-draws must be at least 1"), std::string::npos) << r.out;

  if (std::system("/usr/bin/python3 -c 'import sklearn, matplotlib' 2>/dev/null") != 0) {
    fs::remove_all(dir);
    GTEST_SKIP() << "rcfd analyze --plot not run: needs python3-sklearn and python3-matplotlib";
  }
  r = run(args + " --plot x.png --json", dir.string());
  ASSERT_EQ(r.rc, 0) << r.out;
  j = nlohmann::json::parse(last_line(r.out));
  EXPECT_EQ(j["tsne_plot"], "x.png");
  ASSERT_TRUE(fs::exists(dir / "x.png"));
  EXPECT_GT(fs::file_size(dir / "x.png"), 1000u);
  fs::remove_all(dir);
}

// `rcfd train --resume` after SIGKILL at random moments (loading the log, training, writing a
// checkpoint): every checkpoint left behind is readable, and the run ends with the policy of an
// uninterrupted run, bit for bit
TEST(Cli, TrainKilledAtRandomMomentsResumesToTheSamePolicy) {
  const fs::path dir = fs::temp_directory_path() / ("rcfd_cli_kill_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string ws = RCFD_WORKSPACE_DIR;
  const std::string cfg = (dir / "hopper.yaml").string();
  std::ofstream(cfg) << "defaults: " << ws << "/config/defaults.yaml\nenv: hopper\n"
                     << "train: {checkpoint_every: 100, eval_every: 1500, eval_episodes: 1, log_every: 100}\n";
  auto args = [&](const std::string& name) {
    return std::vector<std::string>{RCFD_BIN,
                                    "train",
                                    "--algo",
                                    "iql",
                                    "--bag",
                                    ws + "/bags/hopper-medium-replay.bag",
                                    "--config",
                                    cfg,
                                    "--steps",
                                    "1500",
                                    "--seed",
                                    "3",
                                    "--matmul",
                                    "fp32",
                                    "--resume",
                                    "--out",
                                    (dir / (name + ".rcfd")).string(),
                                    "--run-dir",
                                    (dir / name).string()};
  };
  auto spawn = [](std::vector<std::string> a) {
    const pid_t pid = ::fork();
    if (pid == 0) {
      const int null = ::open("/dev/null", O_WRONLY);
      ::dup2(null, 1);
      ::dup2(null, 2);
      std::vector<char*> argv;
      for (auto& s : a) argv.push_back(s.data());
      argv.push_back(nullptr);
      ::execv(argv[0], argv.data());
      ::_exit(127);
    }
    return pid;
  };
  auto finish = [](pid_t pid) {
    int st = 0;
    ::waitpid(pid, &st, 0);
    return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  };
  ASSERT_EQ(finish(spawn(args("whole"))), 0);

  // the first kill while the log loads or training starts; the others at a random moment after
  // the run's newest checkpoint appeared (so the run resumes from one, and a kill may land during
  // a checkpoint's write)
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> delay_ms(0, 800);
  const fs::path ckpt = dir / "killed" / "checkpoint.rcfd";
  int killed = 0, with_checkpoint = 0;
  for (int k = 0; k < 5; ++k) {
    const auto before = fs::exists(ckpt) ? fs::last_write_time(ckpt) : fs::file_time_type::min();
    const pid_t pid = spawn(args("killed"));
    if (k == 0) {
      std::this_thread::sleep_for(std::chrono::milliseconds(300 + delay_ms(rng)));
    } else {
      const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(120);
      while (std::chrono::steady_clock::now() < end && !(fs::exists(ckpt) && fs::last_write_time(ckpt) > before))
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
      std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms(rng)));
    }
    if (::kill(pid, SIGKILL) == 0) ++killed;
    int st = 0;
    ::waitpid(pid, &st, 0);
    if (fs::exists(ckpt)) {
      ++with_checkpoint;
      EXPECT_NO_THROW(rcfd::Bundle::load(ckpt.string())) << "the checkpoint after kill " << k;
    }
    if (fs::exists(dir / "killed.rcfd")) break;  // it finished before the signal
  }
  EXPECT_GE(killed, 3);
  EXPECT_GE(with_checkpoint, 3) << "kills after a checkpoint";
  ASSERT_EQ(finish(spawn(args("killed"))), 0);
  expect_same_policy((dir / "whole.rcfd").string(), (dir / "killed.rcfd").string(), "after the killed run resumed");
  fs::remove_all(dir);
}

// The disk fills up during a checkpoint's write (a real full filesystem: a tmpfs the size of one
// and a half checkpoints, mounted in a mount namespace of its own): training stops with an error
// that names the checkpoint and the cause, the previous checkpoint stays whole and no temporary
// file is left, and `--resume` from it on a disk with room ends with the uninterrupted run's policy.
TEST(Cli, TrainOnAFullDiskKeepsThePreviousCheckpointAndResumes) {
  const std::string unshare =
      ::geteuid() == 0 ? "unshare --mount --propagation private" : "unshare --user --map-root-user --mount";
  if (std::system((unshare + " true > /dev/null 2>&1").c_str()) != 0)
    GTEST_SKIP() << "no mount namespace here (`" << unshare << " true` failed): cannot mount a small filesystem";
  const fs::path dir = fs::temp_directory_path() / ("rcfd_cli_full_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir / "full");
  const std::string ws = RCFD_WORKSPACE_DIR;
  const std::string cfg = (dir / "hopper.yaml").string();
  std::ofstream(cfg) << "defaults: " << ws << "/config/defaults.yaml\nenv: hopper\n"
                     << "train: {checkpoint_every: 100, eval_every: 600, eval_episodes: 1, log_every: 50}\n";
  auto train = [&](const fs::path& run_dir, const fs::path& out) {
    return "train --algo iql --bag " + ws + "/bags/hopper-medium-replay.bag --config " + cfg +
           " --steps 600 --seed 3 --matmul fp32 --resume --out " + out.string() + " --run-dir " + run_dir.string();
  };
  const Result whole = run(train(dir / "whole", dir / "whole.rcfd"));
  ASSERT_EQ(whole.rc, 0) << whole.out;
  const auto ckpt_size = fs::file_size(dir / "whole" / "checkpoint.rcfd");

  // room for the config, the log and one checkpoint, not for a second one beside it
  const auto room = ckpt_size + ckpt_size / 2;
  const std::string script =
      "mount -t tmpfs -o size=" + std::to_string(room) + " rcfd_full " + (dir / "full").string() + " || exit 90; " +
      RCFD_BIN + " " + train(dir / "full" / "run", dir / "full.rcfd") + " > " + (dir / "full.txt").string() +
      " 2>&1; echo $? > " + (dir / "full.rc").string() + "; df -B1 " + (dir / "full").string() + " >> " +
      (dir / "full.txt").string() + "; cp -a " + (dir / "full" / "run").string() + " " + (dir / "kept").string();
  const int ns = std::system((unshare + " sh -c '" + script + "'").c_str());
  ASSERT_TRUE(WIFEXITED(ns) && WEXITSTATUS(ns) == 0) << "the mount namespace's script: " << ns;
  std::ifstream rc_in(dir / "full.rc");
  int rc = -1;
  rc_in >> rc;
  std::stringstream msg;
  msg << std::ifstream(dir / "full.txt").rdbuf();
  const std::string ckpt = (dir / "full" / "run" / "checkpoint.rcfd").string();
  EXPECT_NE(rc, 0) << "training on a full disk exited 0:\n" << msg.str();
  EXPECT_NE(msg.str().find("cannot write " + ckpt), std::string::npos) << "the error names the checkpoint:\n"
                                                                       << msg.str();
  EXPECT_NE(msg.str().find("No space left on device"), std::string::npos) << "the error names the cause:\n"
                                                                          << msg.str();
  EXPECT_FALSE(fs::exists(dir / "full.rcfd")) << "a model from a run that failed";

  // what the full disk kept: the previous checkpoint, whole; no temporary file
  for (const auto& e : fs::directory_iterator(dir / "kept"))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << "left behind: " << e.path();
  rcfd::Bundle kept;
  ASSERT_NO_THROW(kept = rcfd::Bundle::load((dir / "kept" / "checkpoint.rcfd").string()));
  EXPECT_EQ(kept.meta("rcfd.checkpoint_step"), "100") << "the checkpoint the full disk kept";

  // --resume from it with room: the uninterrupted run's policy
  const Result resumed = run(train(dir / "kept", dir / "kept.rcfd"));
  ASSERT_EQ(resumed.rc, 0) << resumed.out;
  expect_same_policy((dir / "whole.rcfd").string(), (dir / "kept.rcfd").string(), "after the resume");
  // the log of the resumed run has every row once, in order
  std::ifstream csv(dir / "kept" / "log.csv");
  std::string line;
  std::vector<long> steps;
  while (std::getline(csv, line))
    if (!line.empty() && line.rfind("step,", 0) != 0) steps.push_back(std::stol(line.substr(0, line.find(','))));
  ASSERT_FALSE(steps.empty());
  for (size_t i = 1; i < steps.size(); ++i) EXPECT_LT(steps[i - 1], steps[i]) << "log.csv row " << i;
  EXPECT_EQ(steps.back(), 600);
  fs::remove_all(dir);
}

// `rcfd export --onnx` for each kind of policy (BC: deterministic tanh; EDAC: tanh Gaussian;
// the shipped RCFD bundle), run by an evaluator that is not our engine (scripts/onnx_run.py:
// onnx's full checker, then numpy node by node) on 256 states around the log's: its actions
// equal the served policy's (LoadedPolicy through serve_command; RCFD with repair off, as the
// graph) to 1e-5.
TEST(Cli, ExportedOnnxPoliciesActAsTheServedPolicies) {
  const fs::path dir = fs::temp_directory_path() / ("rcfd_cli_onnx_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string ws = RCFD_WORKSPACE_DIR;
  const std::string cfg = (dir / "hopper.yaml").string();
  std::ofstream(cfg) << "defaults: " << ws << "/config/defaults.yaml\nenv: hopper\n"
                     << "train: {eval_every: 100000, eval_episodes: 1}\n";
  std::vector<std::string> bundles;
  for (const std::string algo : {"bc", "edac"}) {
    const std::string out = (dir / (algo + ".rcfd")).string();
    const Result r = run("train --algo " + algo + " --bag " + ws + "/bags/hopper-medium-replay.bag --config " + cfg +
                         " --steps 60 --out " + out + " --run-dir " + (dir / algo).string());
    ASSERT_EQ(r.rc, 0) << r.out;
    bundles.push_back(out);
  }
  bundles.push_back(RCFD_SHIPPED_BUNDLE);
  const std::string runner = ws + "/src/rcfd_ros/scripts/onnx_run.py";
  for (const auto& b : bundles) {
    SCOPED_TRACE(b);
    const std::string onnx = (dir / (fs::path(b).stem().string() + ".onnx")).string();
    const Result e = run("export --model " + b + " --onnx " + onnx + " --json");
    ASSERT_EQ(e.rc, 0) << e.out;
    const auto j = nlohmann::json::parse(last_line(e.out));
    rcfd::LoadedPolicy p(b);
    p.set_repair(false);
    EXPECT_EQ(j.at("obs_dim").get<size_t>(), p.meta().obs_names.size());
    EXPECT_EQ(j.at("act_dim").get<size_t>(), p.meta().act_names.size());
    std::mt19937 rng(5);
    std::normal_distribution<float> z(0.0f, 2.0f);
    std::ofstream states(dir / "states.csv"), actions(dir / "actions.csv");
    rcfd::VecF s(p.meta().obs_mean.size()), cmd(static_cast<Eigen::Index>(p.meta().act_names.size()));
    for (int i = 0; i < 256; ++i) {
      for (Eigen::Index k = 0; k < s.size(); ++k) s(k) = p.meta().obs_mean(k) + p.meta().obs_std(k) * z(rng);
      p.reset();
      rcfd::serve_command(p, s, cmd);
      for (Eigen::Index k = 0; k < s.size(); ++k) states << (k ? "," : "") << std::setprecision(9) << s(k);
      for (Eigen::Index k = 0; k < cmd.size(); ++k) actions << (k ? "," : "") << std::setprecision(9) << cmd(k);
      states << "\n";
      actions << "\n";
    }
    states.close();
    actions.close();
    const std::string check = "/usr/bin/python3 " + runner + " " + onnx + " " + (dir / "states.csv").string() +
                              " --compare " + (dir / "actions.csv").string() + " --tol 1e-5";
    const Result c = run_shell(check);
    ASSERT_EQ(c.rc, 0) << check << "\n" << c.out;
    const auto o = nlohmann::json::parse(last_line(c.out));
    std::printf("[onnx] %s: 256 states, largest difference %.3g\n", b.c_str(), o.at("max_abs_diff").get<double>());
    EXPECT_LE(o.at("max_abs_diff").get<double>(), 1e-5);
    EXPECT_EQ(o.at("metadata").at("rcfd.kind").get<std::string>(), p.meta().kind);
  }
  // a bundle that is not one, a missing output folder: clear errors
  const Result bad = run("export --model " + (dir / "states.csv").string() + " --onnx " + (dir / "x.onnx").string());
  EXPECT_EQ(bad.rc, 2);
  EXPECT_NE(bad.out.find((dir / "states.csv").string()), std::string::npos) << bad.out;
  const Result nodir = run("export --model " + bundles[0] + " --onnx " + (dir / "no" / "x.onnx").string());
  EXPECT_EQ(nodir.rc, 2) << nodir.out;
  fs::remove_all(dir);
}

// `rcfd render`: a strip and films of the shipped RCFD bundle, headless (OSMesa, ffmpeg). The
// episode is `rcfd eval --episodes 1`'s (the same return for the same seed and corruption), the
// strip is the frames side by side, the bodies of flagged channels are drawn red, and the films have
// a frame per --every control steps.
namespace {
std::vector<uint8_t> rgb_pixels(const std::string& image, int& w, int& h) {
  const Result probe =
      run_shell("ffprobe -v error -select_streams v:0 -show_entries stream=width,height -of csv=p=0 '" + image + "'");
  EXPECT_EQ(probe.rc, 0) << probe.out;
  EXPECT_EQ(std::sscanf(probe.out.c_str(), "%d,%d", &w, &h), 2) << probe.out;
  const std::string raw = image + ".rgb";
  const Result conv =
      run_shell("ffmpeg -loglevel error -y -i '" + image + "' -f rawvideo -pix_fmt rgb24 '" + raw + "'");
  EXPECT_EQ(conv.rc, 0) << conv.out;
  std::ifstream f(raw, std::ios::binary);
  return std::vector<uint8_t>((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}
int video_frames(const std::string& film) {
  const Result r = run_shell(
      "ffprobe -v error -count_frames -select_streams v:0 -show_entries stream=nb_read_frames "
      "-of csv=p=0 '" +
      film + "'");
  EXPECT_EQ(r.rc, 0) << r.out;
  return std::atoi(r.out.c_str());
}
}  // namespace

TEST(Cli, RenderMakesStripsAndFilmsOfTheEvaluatedEpisode) {
  const fs::path dir = fs::path(::testing::TempDir()) / ("render_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string model = RCFD_SHIPPED_BUNDLE;
  const std::string common = "--model " + model + " --env hopper --seed 42 --obs-noise 1.0 ";
  // the strip: 5 frames of 128x96 (too small for the overlay texts), 4-pixel gaps
  Result r = run("render " + common + "--out " + (dir / "strip.png").string() +
                 " --steps 50 --frames 5 --width 128 --height 96 --json");
  ASSERT_EQ(r.rc, 0) << r.out;
  const auto j = nlohmann::json::parse(last_line(r.out));
  EXPECT_EQ(j["frames"], 5);
  EXPECT_FALSE(fs::exists(dir / "strip.png.tmp"));
  int w = 0, h = 0;
  const std::vector<uint8_t> px = rgb_pixels((dir / "strip.png").string(), w, h);
  EXPECT_EQ(w, 5 * 128 + 4 * 4);
  EXPECT_EQ(h, 96);
  ASSERT_EQ(px.size(), static_cast<size_t>(w * h * 3));
  size_t red = 0, gap = 0, sky = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const uint8_t* p = &px[static_cast<size_t>((y * w + x) * 3)];
      red += p[0] > 170 && p[1] < 90 && p[2] < 90;
      gap += x >= 128 && x < 132 && p[0] == 255 && p[1] == 255 && p[2] == 255;
      sky += y < 8 && p[2] > p[0] + 20;  // the sky's blue at the top of every frame
    }
  EXPECT_EQ(gap, static_cast<size_t>(4 * h)) << "the white gap between the first two frames";
  EXPECT_GT(sky, static_cast<size_t>(w));
  EXPECT_GT(j["flagged_steps"].get<int>(), 0);
  EXPECT_GT(red, 0u) << "every observation corrupted, yet no body drawn red";
  // the same episode as rcfd eval's
  r = run("eval " + common + "--episodes 1 --json");
  ASSERT_EQ(r.rc, 0) << r.out;
  const auto e = nlohmann::json::parse(last_line(r.out));
  EXPECT_DOUBLE_EQ(e["returns"][0].get<double>(), j["return"].get<double>());
  EXPECT_EQ(e["lengths"][0].get<int>(), j["episode_length"].get<int>());
  // films: a frame per step (.mp4), per 4 steps (.gif)
  r = run("render " + common + "--out " + (dir / "film.mp4").string() + " --steps 20 --width 64 --height 48");
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_EQ(video_frames((dir / "film.mp4").string()), 20);
  r = run("render " + common + "--out " + (dir / "film.gif").string() + " --steps 20 --width 64 --height 48");
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_EQ(video_frames((dir / "film.gif").string()), 5);
  // mistakes
  r = run("render " + common + "--out " + (dir / "film.avi").string());
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.out.find("film.avi: expected a .mp4 or .gif film or a .png strip"), std::string::npos) << r.out;
  r = run("render " + common + "--out /nonexistent/dir/strip.png");
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.out.find("/nonexistent/dir"), std::string::npos) << r.out;
  r = run("render --model " + model + " --env hopper --out " + (dir / "s.png").string() + " --width 63");
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.out.find("--width/--height"), std::string::npos) << r.out;
  fs::remove_all(dir);
}
