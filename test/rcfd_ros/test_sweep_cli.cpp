// rcfd sweep as a user runs it: a grid through GNU parallel stopped at any moment (SIGKILL, then
// Ctrl-C) and started again until every run is done exactly once; a failing run; the report; and
// the same grid submitted as Slurm job arrays to a real single-node Slurm cluster on localhost.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <thread>

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

struct Result {
  int rc;
  std::string out;
};

Result sh(const std::string& cmd) {
  FILE* p = ::popen((cmd + " 2>&1").c_str(), "r");
  std::string out;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = std::fread(buf.data(), 1, buf.size(), p)) > 0) out.append(buf.data(), n);
  const int st = ::pclose(p);
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, out};
}

Result rcfd(const std::string& args) { return sh(std::string(RCFD_BIN) + " " + args); }

std::string last_line(const std::string& s) {
  auto e = s.find_last_not_of('\n');
  auto b = s.rfind('\n', e);
  return s.substr(b == std::string::npos ? 0 : b + 1, e - (b == std::string::npos ? 0 : b + 1) + 1);
}

// `rcfd args` in a session of its own (as a terminal would run it), output to a file
pid_t start(const std::string& args, const std::string& log) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::setsid();
    const std::string cmd = std::string("exec ") + RCFD_BIN + " " + args + " > '" + log + "' 2>&1";
    ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  return pid;
}

int wait_exit(pid_t pid) {
  int st = 0;
  ::waitpid(pid, &st, 0);
  return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
}

template <class F>
bool wait_for(F cond, double seconds) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    if (cond()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return cond();
}

std::vector<json> results(const fs::path& file) {
  std::vector<json> out;
  std::ifstream f(file);
  std::string line;
  while (std::getline(f, line))
    if (!line.empty()) out.push_back(json::parse(line));
  return out;
}

std::set<std::string> planned_ids(const std::string& spec) {
  const Result r = rcfd("sweep plan " + spec + " --list");
  std::set<std::string> ids;
  std::istringstream in(r.out);
  std::string state, id;
  while (in >> state) {
    if (state == "pending" || state == "done" || state == "partial" || state == "failed" || state == "running") {
      in >> id;
      ids.insert(id);
    }
    std::getline(in, id);
  }
  return ids;
}

bool any_checkpoint(const fs::path& runs) {
  if (!fs::exists(runs)) return false;
  for (const auto& d : fs::directory_iterator(runs))
    if (fs::exists(d.path() / "checkpoint.rcfd")) return true;
  return false;
}

// no process holds a run's lock any more (every worker of a stopped sweep has exited)
bool no_worker(const fs::path& runs) {
  const Result r = sh("for f in '" + runs.string() + "'/*/lock; do flock -n \"$f\" true || echo busy; done");
  return r.out.find("busy") == std::string::npos;
}

class SweepCli : public ::testing::Test {
 protected:
  static fs::path dir;
  static void SetUpTestSuite() {
    dir = fs::temp_directory_path() / ("rcfd_sweep_cli_" + std::to_string(::getpid()));
    fs::remove_all(dir);
    fs::create_directories(dir);
    const Result r = rcfd(std::string("subsample ") + RCFD_WORKSPACE_DIR + "/bags/hopper-medium-replay.bag --out " +
                          (dir / "hopper-tiny.bag").string() + " --max-transitions 3000");
    ASSERT_EQ(r.rc, 0) << r.out;
  }
  static void TearDownTestSuite() { fs::remove_all(dir); }

  // a spec in dir/<name>.yaml over the tiny hopper log
  static std::string spec(const std::string& name, const std::string& body) {
    const fs::path p = dir / (name + ".yaml");
    std::ofstream(p) << "name: " << name << "\nwork: " << (dir / name).string()
                     << "\nshared: " << (dir / (name + "-shared")).string()
                     << "\nlog_path: " << (dir / "hopper-{log}.bag").string() << "\nconfig_path: " << RCFD_WORKSPACE_DIR
                     << "/config/{robot}.yaml\n"
                     << body;
    return p.string();
  }
};
fs::path SweepCli::dir;

}  // namespace

TEST_F(SweepCli, AGridStoppedAtAnyMomentFinishesWithEveryRunDoneOnce) {
  const std::string s =
      spec("grid",
           "run: {eval_every: 0, eval_episodes: 1}\n"
           "variants: {ck: {train: {checkpoint_every: 200}}}\n"
           "axes: {robot: hopper, log: tiny, algo: iql, element: [none, obs], seed: [0, 1], steps: 1500}\n"
           "report:\n  out: " +
               (dir / "report").string() +
               "\n  tables: [{rows: [element], columns: seed, metric: final_normalized}]\n"
               "  plots: [{file: curves.png, panels: [element], series: seed}]\n");
  const fs::path work = dir / "grid", runs = work / "runs", res = work / "results.jsonl";
  const std::set<std::string> ids = planned_ids(s);
  ASSERT_EQ(ids.size(), 4u);
  Result r = rcfd("sweep plan " + s + " --json");
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_EQ(json::parse(last_line(r.out))["runs"], 4);

  // 1. killed outright once a checkpoint exists: the workers stop with it (they checkpoint)
  pid_t pid = start("sweep run " + s + " --jobs 2", (dir / "run1.log").string());
  ASSERT_TRUE(wait_for([&] { return any_checkpoint(runs); }, 120)) << "no checkpoint within 120 s";
  ::kill(-pid, SIGKILL);
  wait_exit(pid);
  ASSERT_TRUE(wait_for([&] { return no_worker(runs); }, 30)) << "workers outlived a killed sweep";
  r = rcfd("sweep status " + s + " --json");
  ASSERT_EQ(r.rc, 0) << r.out;
  json st = json::parse(last_line(r.out));
  EXPECT_LT(st["done"].get<int>(), 4) << r.out;
  EXPECT_GE(st["partial"].get<int>(), 1) << r.out;

  // 2. started again and interrupted as Ctrl-C does, once a run has finished
  pid = start("sweep run " + s + " --jobs 2", (dir / "run2.log").string());
  ASSERT_TRUE(wait_for([&] { return fs::exists(res) && !results(res).empty(); }, 180)) << "no run finished";
  ::kill(-pid, SIGINT);
  wait_exit(pid);
  ASSERT_TRUE(wait_for([&] { return no_worker(runs); }, 30)) << "waited 30 s for the workers to stop after SIGINT";

  // 3. started again to the end
  r = rcfd("sweep run " + s + " --jobs 2");
  ASSERT_EQ(r.rc, 0) << r.out;
  const std::vector<json> rs = results(res);
  std::multiset<std::string> got;
  bool resumed = false;
  for (const json& x : rs) {
    got.insert(x["id"].get<std::string>());
    resumed = resumed || x["resumed_from"].get<long>() > 0;
    EXPECT_EQ(x["inputs"]["steps"], 1500);
    EXPECT_TRUE(x.contains("final_normalized") && x.contains("steps_per_s") && x.contains("cpu")) << x.dump();
    // the binary's commit beside the tree's (the two differ when a grid runs a newer binary from
    // an older worktree)
    ASSERT_TRUE(x.contains("binary_commit") && x["binary_commit"].is_string()) << x.dump();
    EXPECT_FALSE(x["binary_commit"].get<std::string>().empty()) << x.dump();
  }
  EXPECT_EQ(std::set<std::string>(got.begin(), got.end()), ids);
  EXPECT_EQ(got.size(), ids.size()) << "a run was recorded twice";
  EXPECT_TRUE(resumed)
      << "no run resumed from its checkpoint; the sweep's logs:\n"
      << sh("tail -n 20 '" + (dir / "run1.log").string() + "' '" + (dir / "run2.log").string() + "'").out;
  // the corrupted log was built once and shared by both seeds
  int bags = 0;
  for (const auto& e : fs::directory_iterator(dir / "grid-shared")) bags += e.path().extension() == ".bag";
  EXPECT_EQ(bags, 1);
  r = rcfd("sweep status " + s + " --json");
  st = json::parse(last_line(r.out));
  EXPECT_EQ(st["done"], 4);
  EXPECT_EQ(st["pending"], 0);
  EXPECT_EQ(st["core_hours_left"], 0.0);

  // 4. a finished grid runs nothing again
  r = rcfd("sweep run " + s);
  EXPECT_EQ(r.rc, 0) << r.out;
  EXPECT_EQ(results(res).size(), 4u);

  // 4b. the results file says what is done, not the joblog: a result removed from it (as a
  // restore from git would) is run again, and only that one
  {
    std::vector<json> rs4 = results(res);
    const std::string gone = rs4.back()["id"].get<std::string>();
    std::ofstream out(res, std::ios::trunc);
    for (size_t k = 0; k + 1 < rs4.size(); ++k) out << rs4[k].dump() << "\n";
    out.close();
    r = rcfd("sweep run " + s);
    EXPECT_EQ(r.rc, 0) << r.out;
    EXPECT_NE(r.out.find("1 finished job(s) have no result"), std::string::npos) << r.out;
    std::multiset<std::string> again;
    for (const json& x : results(res)) again.insert(x["id"].get<std::string>());
    EXPECT_EQ(std::set<std::string>(again.begin(), again.end()), ids);
    EXPECT_EQ(again.size(), ids.size());
    EXPECT_EQ(again.count(gone), 1u);
  }

  // 4c. a joblog whose last record was cut by a machine stopped mid-write, and after it a record
  // without its first two fields (as a second sweep writing over the first left one): GNU parallel
  // refuses such a joblog. The lines are dropped, the cut record's run is retried and found done,
  // and nothing runs again. Then an emptied joblog: it gets its header, so that GNU parallel
  // appends to it, and every run is retried and found done.
  {
    std::vector<fs::path> logs;
    for (const auto& e : fs::directory_iterator(work))
      if (e.path().filename().string().rfind("joblog-", 0) == 0 && e.path().extension() == ".txt")
        logs.push_back(e.path());
    ASSERT_EQ(logs.size(), 1u);
    std::vector<std::string> lines;
    {
      std::ifstream in(logs[0]);
      for (std::string line; std::getline(in, line);) lines.push_back(line);
    }
    ASSERT_GE(lines.size(), 2u);
    const std::string last = lines.back();
    lines.pop_back();
    const size_t host_end = last.find('\t', last.find('\t') + 1);
    ASSERT_NE(host_end, std::string::npos) << last;
    {
      std::ofstream out(logs[0], std::ios::trunc);
      for (const std::string& line : lines) out << line << "\n";
      out << last.substr(0, host_end + 6) << "\n" << last.substr(host_end + 1) << "\n";
    }
    r = rcfd("sweep run " + s);
    EXPECT_EQ(r.rc, 0) << r.out;
    EXPECT_NE(r.out.find("2 line(s) were not whole records"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("done already"), std::string::npos) << r.out;
    EXPECT_EQ(results(res).size(), 4u);
    auto records = [&] {
      std::ifstream in(logs[0]);
      std::vector<std::string> got;
      for (std::string line; std::getline(in, line);) got.push_back(line);
      return got;
    };
    for (const std::string& line : records()) EXPECT_EQ(std::count(line.begin(), line.end(), '\t'), 8) << line;
    std::ofstream(logs[0], std::ios::trunc).close();
    r = rcfd("sweep run " + s);
    EXPECT_EQ(r.rc, 0) << r.out;
    EXPECT_EQ(results(res).size(), 4u);
    const std::vector<std::string> after = records();
    ASSERT_FALSE(after.empty());
    EXPECT_EQ(after[0].rfind("Seq\tHost\t", 0), 0u) << after[0];
    EXPECT_EQ(after.size(), 5u) << "the header and one record per run";
  }

  // 5. the report: the table from the results, the plot drawn
  r = rcfd("sweep report " + s);
  ASSERT_EQ(r.rc, 0) << r.out;
  std::ifstream md(dir / "report" / "grid.md");
  std::stringstream text;
  text << md.rdbuf();
  EXPECT_NE(text.str().find("4 of 4 planned runs finished"), std::string::npos) << text.str();
  EXPECT_NE(text.str().find("| element | seed 0 | seed 1 |"), std::string::npos) << text.str();
  EXPECT_NE(text.str().find("| obs |"), std::string::npos) << text.str();
  EXPECT_GT(fs::file_size(dir / "report" / "curves.png"), 1000u);
}

TEST_F(SweepCli, TheEstimateTakesTheMedianRunNotAPausedOne) {
  // three finished IQL runs on hopper at 100 steps/s with 2 s of fixed cost, one of them paused
  // for a long time (1 step/s): two pending 1,000-step runs take 2 x (1000 / 100 + 2) s
  const std::string s = spec("estimate",
                             "axes: {robot: hopper, log: tiny, element: none, algo: iql, steps: 1000, "
                             "seed: [0, 1]}\n");
  fs::create_directories(dir / "estimate");
  std::ofstream out(dir / "estimate" / "results.jsonl");
  for (double sps : {100.0, 1.0, 100.0})
    out << json{{"id", "other-" + std::to_string(sps)},
                {"inputs", {{"algo", "iql"}, {"robot", "hopper"}, {"steps", 1000}}},
                {"steps_per_s", sps},
                {"wall_s", 1000.0 / sps + 2.0},
                {"threads", 1}}
               .dump()
        << "\n";
  out.close();
  const Result r = rcfd("sweep status " + s + " --json");
  ASSERT_EQ(r.rc, 0) << r.out;
  const json st = json::parse(last_line(r.out));
  EXPECT_EQ(st["pending"], 2);
  EXPECT_NEAR(st["core_hours_left"].get<double>() * 3600.0, 24.0, 0.01) << r.out;
}

TEST_F(SweepCli, StatusAndPlanCountThePartThatOnlySelects) {
  // 2 algorithms x 3 seeds; nothing has run
  const std::string s = spec("only",
                             "axes: {robot: hopper, log: tiny, element: none, algo: [iql, bc], steps: 100, "
                             "seed: [0, 1, 2]}\n");
  Result r = rcfd("sweep status " + s + " --only seed=1,2 --only algo=bc --json");
  ASSERT_EQ(r.rc, 0) << r.out;
  json st = json::parse(last_line(r.out));
  EXPECT_EQ(st["runs"], 2);
  EXPECT_EQ(st["pending"], 2);
  EXPECT_NE(r.out.find("0/2 selected by --only done"), std::string::npos) << r.out;
  // the listed runs are the selected ones
  EXPECT_EQ(r.out.find("iql-"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("-s0-"), std::string::npos) << r.out;
  // plan counts the part, and its manifest keeps the whole grid
  r = rcfd("sweep plan " + s + " --only seed=0 --json");
  ASSERT_EQ(r.rc, 0) << r.out;
  st = json::parse(last_line(r.out));
  EXPECT_EQ(st["runs"], 2);
  std::ifstream manifest(dir / "only" / "manifest.jsonl");
  int lines = 0;
  for (std::string l; std::getline(manifest, l);) lines += !l.empty();
  EXPECT_EQ(lines, 6);
  // a filter nothing matches, or an axis no run has, is an error naming it
  r = rcfd("sweep status " + s + " --only seed=7");
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.out.find("--only seed=7: no run of the spec matches"), std::string::npos) << r.out;
  r = rcfd("sweep plan " + s + " --only colour=red");
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.out.find("no run has the axis 'colour'"), std::string::npos) << r.out;
}

TEST_F(SweepCli, AReportWithoutResultsSaysSoAndDropsAStalePlot) {
  const fs::path out = dir / "empty-report";
  const std::string s = spec("empty",
                             "axes: {robot: hopper, log: tiny, algo: iql, element: [none, obs], steps: 100}\n"
                             "report:\n  out: " +
                                 out.string() +
                                 "\n  tables: [{rows: [element], metric: final_normalized},\n"
                                 "           {rows: [element], columns: algo, metric: final_normalized}]\n"
                                 "  plots: [{file: curves.png, title: Curves, panels: [element], series: seed}]\n");
  fs::create_directories(out);
  std::ofstream(out / "curves.png") << "an image of results that no longer count";
  const Result r = rcfd("sweep report " + s);
  ASSERT_EQ(r.rc, 0) << r.out;
  std::ifstream md(out / "empty.md");
  std::stringstream text;
  text << md.rdbuf();
  EXPECT_NE(text.str().find("0 of 2 planned runs finished"), std::string::npos) << text.str();
  EXPECT_NE(text.str().find("*Curves: no results to plot yet.*"), std::string::npos) << text.str();
  EXPECT_EQ(text.str().find("](curves.png)"), std::string::npos) << text.str();
  EXPECT_FALSE(fs::exists(out / "curves.png")) << "the stale plot stayed beside a report without results";
  // every empty table is well formed: its separator has as many columns as its header
  std::istringstream lines(text.str());
  std::string prev, line;
  int separators = 0;
  while (std::getline(lines, line)) {
    if (line.rfind("|---", 0) == 0) {
      ++separators;
      EXPECT_EQ(std::count(line.begin(), line.end(), '|'), std::count(prev.begin(), prev.end(), '|')) << prev << "\n"
                                                                                                      << line;
    }
    prev = line;
  }
  EXPECT_EQ(separators, 2) << text.str();
  EXPECT_NE(text.str().find("(no runs)"), std::string::npos) << text.str();
}

TEST_F(SweepCli, AFailingRunIsReportedAndRetried) {
  std::ofstream(dir / "hopper-broken.bag") << "not a bag";
  const std::string s = spec("broken", "axes: {robot: hopper, log: [tiny, broken], algo: bc, steps: 50}\n");
  Result r = rcfd("sweep run " + s);
  EXPECT_NE(r.rc, 0) << r.out;
  r = rcfd("sweep status " + s + " --json");
  const json st = json::parse(last_line(r.out));
  EXPECT_EQ(st["done"], 1);
  EXPECT_EQ(st["failed"], 1);
  EXPECT_NE(r.out.find("failed: bc-hopper-broken"), std::string::npos) << r.out;
  // the failure names the stage and keeps the log's tail
  bool found = false;
  for (const auto& d : fs::directory_iterator(dir / "broken" / "runs"))
    if (fs::exists(d.path() / "failed.json")) {
      std::ifstream f(d.path() / "failed.json");
      const json j = json::parse(f);
      EXPECT_EQ(j["stage"], "train");
      EXPECT_NE(j["tail"].get<std::string>().find("hopper-broken.bag"), std::string::npos) << j.dump();
      found = true;
    }
  EXPECT_TRUE(found);
  // fixed, and run again: only the failed run runs
  fs::copy_file(dir / "hopper-tiny.bag", dir / "hopper-broken.bag", fs::copy_options::overwrite_existing);
  // the log's bytes are part of the id: the fixed log is a new run, the old id leaves the plan
  r = rcfd("sweep run " + s);
  EXPECT_EQ(r.rc, 0) << r.out;
  EXPECT_EQ(json::parse(last_line(rcfd("sweep status " + s + " --json").out))["done"], 2);
}

TEST_F(SweepCli, BadInputsExitNonZeroNamingWhatIsWrong) {
  Result r = rcfd("sweep plan /nonexistent/spec.yaml");
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.out.find("/nonexistent/spec.yaml: no such file"), std::string::npos) << r.out;
  const std::string s = spec("bad", "axes: {robot: hopper, log: tiny, algo: bc, steps: 50}\n");
  r = rcfd("sweep exec " + s + " bc-nothing-like-this");
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.out.find("run bc-nothing-like-this is not in " + s), std::string::npos) << r.out;
  r = rcfd("sweep run " + s + " --threads 0");
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.out.find("--threads"), std::string::npos) << r.out;
}

TEST_F(SweepCli, SubmitsTheGridAsSlurmArraysAndCollectsTheResults) {
  const fs::path cluster = dir / "slurm";
  Result up = sh(std::string("bash ") + RCFD_SLURM_SCRIPT + " start " + cluster.string());
  if (up.rc == 77) GTEST_SKIP() << "no single-node Slurm here: " << up.out;
  ASSERT_EQ(up.rc, 0) << up.out;
  struct Down {
    fs::path c;
    ~Down() { sh(std::string("bash ") + RCFD_SLURM_SCRIPT + " stop " + c.string()); }
  } down{cluster};
  const std::string env = "SLURM_CONF=" + (cluster / "slurm.conf").string() + " ";
  const std::string s = spec("slurm",
                             "run: {eval_every: 0, eval_episodes: 1}\n"
                             "slurm: {cpus: {default: 1}, time: '00:10:00'}\n"
                             "axes: {robot: hopper, log: tiny, algo: [bc, iql], element: [none, obs], seed: [0, 1], "
                             "steps: 100}\n");
  Result r = sh(env + RCFD_BIN + " sweep submit " + s);
  ASSERT_EQ(r.rc, 0) << r.out;
  // two arrays (one per algorithm), four tasks each
  std::vector<std::string> jobs;
  std::ifstream jl(dir / "slurm" / "slurm" / "jobs.jsonl");
  std::string line;
  while (std::getline(jl, line)) {
    const json j = json::parse(line);
    EXPECT_EQ(j["runs"], 4);
    jobs.push_back(j["job"]);
  }
  ASSERT_EQ(jobs.size(), 2u) << r.out;
  const bool finished = wait_for(
      [&] {
        const Result q = sh(env + "squeue -h -j " + jobs[0] + "," + jobs[1]);
        return q.rc == 0 && q.out.find_first_not_of(" \n") == std::string::npos;
      },
      240);
  ASSERT_TRUE(finished) << sh(env + "squeue").out;
  const std::vector<json> rs = results(dir / "slurm" / "results.jsonl");
  std::set<std::string> got;
  for (const json& x : rs) got.insert(x["id"].get<std::string>());
  EXPECT_EQ(rs.size(), 8u) << sh("cat " + (dir / "slurm" / "slurm" / "logs").string() + "/*").out;
  EXPECT_EQ(got, planned_ids(s));
  // every task wrote its log; nothing is left to submit
  int logs = 0;
  for (const auto& e : fs::directory_iterator(dir / "slurm" / "slurm" / "logs")) logs += e.path().extension() == ".out";
  EXPECT_EQ(logs, 8);
  r = sh(env + RCFD_BIN + " sweep submit " + s);
  EXPECT_EQ(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("nothing to submit"), std::string::npos) << r.out;
}
