// rcfd sweep's pieces: spec expansion and its errors, stable ids, the results file under concurrent
// writers, locks, and the report's tables and curves.
#include <gtest/gtest.h>
#include <rcfd_ros/sweep.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>

namespace fs = std::filesystem;
using nlohmann::json;
using namespace rcfd_sweep;

namespace {

// a folder with a fake "log" per robot (the plan only checksums logs) and the spec written there
struct Fixture {
  fs::path dir;
  explicit Fixture(const std::string& name)
      : dir(fs::temp_directory_path() / ("rcfd_sweep_" + name + "_" + std::to_string(::getpid()))) {
    fs::remove_all(dir);
    fs::create_directories(dir);
    log("hopper", "bytes of a hopper log");
    log("walker2d", "bytes of a walker2d log");
  }
  ~Fixture() { fs::remove_all(dir); }
  void log(const std::string& robot, const std::string& bytes) const {
    std::ofstream(dir / (robot + "-small.bag")) << bytes;
  }
  std::string spec(const std::string& body, const std::string& file = "spec.yaml",
                   const std::string& config_path = std::string(RCFD_CONFIG_DIR) + "/{robot}.yaml") const {
    const fs::path p = dir / file;
    std::ofstream(p) << "name: t\nwork: " << (dir / "work").string() << "\nshared: " << (dir / "shared").string()
                     << "\nlog_path: " << (dir / "{robot}-{log}.bag").string() << "\nconfig_path: " << config_path
                     << "\n"
                     << body;
    return p.string();
  }
};

std::string error_of(const std::string& path) {
  try {
    plan(load_spec(path));
  } catch (const SweepError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(Sweep, ExpandsTheProductOfItsAxesAndDropsCorruptionAxesOfCleanRuns) {
  Fixture f("expand");
  const Spec s =
      load_spec(f.spec("variants: {a: {}, b: {iql: {expectile: 0.9}}}\n"
                       "axes: {robot: [hopper, walker2d], log: small, algo: [iql], element: [none, obs], rate: [0.1, "
                       "0.3], seed: [0, 1], "
                       "steps: 100}\n"));
  // clean runs ignore rate, so they collapse: 2 robots x (1 clean + 2 rates) x 2 variants x 2 seeds
  EXPECT_EQ(s.points.size(), 2u * 3u * 2u * 2u);
  int clean = 0;
  for (const json& p : s.points) {
    if (p["element"] == "none") {
      ++clean;
      EXPECT_FALSE(p.contains("rate"));
      EXPECT_FALSE(p.contains("mode"));
    } else {
      EXPECT_EQ(p["mode"], "random");  // the axis' default
      EXPECT_EQ(p["protocol"], "riql");
    }
  }
  EXPECT_EQ(clean, 8);
  const std::vector<rcfd_sweep::Run> runs = plan(s);
  ASSERT_EQ(runs.size(), s.points.size());
  std::set<std::string> ids, logs;
  for (const rcfd_sweep::Run& r : runs) {
    ids.insert(r.id);
    if (!r.clean()) logs.insert(r.log);
    EXPECT_TRUE(fs::exists(r.config)) << r.config;
  }
  EXPECT_EQ(ids.size(), runs.size());
  EXPECT_EQ(logs.size(), 4u);  // one corrupted log per robot and rate, shared by variants and seeds
  // grids: several products, each changing some axes of `axes`; repeats appear once
  const Spec g =
      load_spec(f.spec("axes: {robot: hopper, log: small, algo: iql, steps: 100}\n"
                       "grids: [{seed: [0, 1]}, {seed: [1, 2], algo: [iql, bc]}]\n",
                       "grids.yaml"));
  EXPECT_EQ(g.points.size(), 2u + 4u - 1u);
}

TEST(Sweep, OnlySelectsPartOfTheGridByItsAxesValues) {
  Fixture f("only");
  const std::vector<rcfd_sweep::Run> runs = plan(load_spec(
      f.spec("axes: {robot: [hopper, walker2d], log: small, algo: [iql, riql, rcfd], seed: [0, 1], steps: 100}\n")));
  ASSERT_EQ(runs.size(), 12u);
  EXPECT_EQ(select_runs(runs, {}).size(), 12u);
  const std::vector<rcfd_sweep::Run> two = select_runs(runs, {"algo=iql,riql", "seed=1"});
  ASSERT_EQ(two.size(), 4u);  // 2 robots x 2 algorithms, seed 1
  for (const rcfd_sweep::Run& r : two) {
    EXPECT_NE(r.inputs["algo"], "rcfd");
    EXPECT_EQ(r.inputs["seed"], 1);
  }
  // the grid's order is kept
  std::vector<std::string> order;
  for (const rcfd_sweep::Run& r : runs)
    if (r.inputs["algo"] != "rcfd" && r.inputs["seed"] == 1) order.push_back(r.id);
  for (size_t i = 0; i < two.size(); ++i) EXPECT_EQ(two[i].id, order[i]);
  auto error = [&](const std::vector<std::string>& filters) {
    try {
      select_runs(runs, filters);
    } catch (const SweepError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(error({"algo"}).find("expected axis=value"), std::string::npos);
  EXPECT_NE(error({"colour=red"}).find("no run has the axis 'colour'"), std::string::npos);
  EXPECT_NE(error({"colour=red"}).find("algo"), std::string::npos);  // the known axes listed
  EXPECT_NE(error({"algo=cql"}).find("no run of the spec matches"), std::string::npos);
}

TEST(Sweep, IdsAreStableAndChangeWithEveryInputThatDecidesARun) {
  Fixture f("ids");
  const std::string body = "axes: {robot: hopper, log: small, algo: iql, element: obs, seed: 3, steps: 100}\n";
  const std::string id = plan(load_spec(f.spec(body)))[0].id;
  EXPECT_EQ(plan(load_spec(f.spec(body)))[0].id, id);  // planned again: the same id
  EXPECT_EQ(id.rfind("iql-hopper-small-obs-random-riql-r0.3-e1-c0-default-s3-n100-", 0), 0u) << id;
  std::set<std::string> ids = {id};
  auto differs = [&](const std::string& b, const std::string& what) {
    const std::string other = plan(load_spec(f.spec(b, "other.yaml")))[0].id;
    EXPECT_TRUE(ids.insert(other).second) << what << " did not change the id " << other;
  };
  differs("axes: {robot: hopper, log: small, algo: iql, element: obs, seed: 4, steps: 100}\n", "the seed");
  differs("axes: {robot: hopper, log: small, algo: iql, element: obs, seed: 3, steps: 101}\n", "the steps");
  differs("axes: {robot: hopper, log: small, algo: iql, element: obs, scale: 0.5, seed: 3, steps: 100}\n", "the scale");
  differs("axes: {robot: hopper, log: small, algo: iql, element: obs, seed: 3, steps: 100}\ncode_version: 2\n",
          "code_version");
  differs("run: {eval_episodes: 3}\naxes: {robot: hopper, log: small, algo: iql, element: obs, seed: 3, steps: 100}\n",
          "eval_episodes");
  // a variant that changes the resolved configuration changes the id
  differs("variants: {default: {iql: {expectile: 0.8}}}\n" + body, "a config override");
  f.log("hopper", "other bytes");
  differs(body, "the log's bytes");
}

// Every committed result is found again by its id: the id of a fixed run is pinned. The run reads
// its own robot file and log bytes, so that no config or log of the repository enters it; what
// does is how ids are made (the axes' defaults, the form of the resolved config, yaml-cpp's
// emitter, the hash) and the package version (package.xml), which is part of every id. A change
// of either fails here before it orphans every results file: raising the version does so on
// purpose (every grid runs again), anything else needs a reason as good.
TEST(Sweep, TheIdOfAFixedRunIsPinned) {
  Fixture f("pinned");
  std::ofstream(f.dir / "hopper.yaml") << "train: {batch_size: 64}\niql: {expectile: 0.8, beta: 3.0}\n";
  const std::string body =
      "variants: {wide: {iql: {hidden: [512, 512]}}}\n"
      "axes: {robot: hopper, log: small, algo: iql, element: act, rate: 0.2, seed: 1, steps: 5000, variant: wide}\n";
  const std::vector<rcfd_sweep::Run> runs =
      plan(load_spec(f.spec(body, "pinned.yaml", (f.dir / "{robot}.yaml").string())));
  ASSERT_EQ(runs.size(), 1u);
  EXPECT_EQ(runs[0].robot_config, (f.dir / "hopper.yaml").string());
  EXPECT_EQ(runs[0].id, "iql-hopper-small-act-random-riql-r0.2-e1-c0-wide-s1-n5000-a700462166f5");
}

TEST(Sweep, IdsFollowWhatARunReadsOfTheRobotsFileNotItsCommentsNorTheCodesDefaults) {
  Fixture f("config");
  const fs::path cfg = f.dir / "config";
  fs::create_directories(cfg);
  fs::copy_file(fs::path(RCFD_CONFIG_DIR) / "defaults.yaml", cfg / "defaults.yaml");
  fs::copy_file(fs::path(RCFD_CONFIG_DIR) / "hopper.yaml", cfg / "hopper.yaml");
  const std::string body = "axes: {robot: hopper, log: small, algo: iql, seed: 0, steps: 100}\n",
                    config_path = (cfg / "{robot}.yaml").string();
  auto id = [&] { return plan(load_spec(f.spec(body, "c.yaml", config_path)))[0].id; };
  const std::string first = id();
  { std::ofstream(cfg / "hopper.yaml", std::ios::app) << "# a comment changes nothing\n"; }
  EXPECT_EQ(id(), first);
  // the defaults are the code's: a key added there (with the value the code had) leaves the id
  const rcfd_sweep::Run before = plan(load_spec(f.spec(body, "c.yaml", config_path)))[0];
  EXPECT_FALSE(before.defaults_hash.empty());
  { std::ofstream(cfg / "defaults.yaml", std::ios::app) << "# another comment\n"; }
  EXPECT_EQ(id(), first);
  EXPECT_EQ(plan(load_spec(f.spec(body, "c.yaml", config_path)))[0].defaults_hash, before.defaults_hash);
  // ... but a result made with other defaults is counted, so `sweep plan` can warn about it
  // the first occurrence of `from` in the defaults file becomes `to`
  auto edit_defaults = [&](const std::string& from, const std::string& to) {
    std::ifstream in(cfg / "defaults.yaml");
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const size_t at = text.find(from);
    ASSERT_NE(at, std::string::npos) << from;
    text.replace(at, from.size(), to);
    std::ofstream(cfg / "defaults.yaml") << text;
  };
  edit_defaults("  lr: 3.0e-4", "  lr: 1.0e-3");  // BC's learning rate, the first in the file
  const std::vector<rcfd_sweep::Run> now = plan(load_spec(f.spec(body, "c.yaml", config_path)));
  EXPECT_EQ(now[0].id, first);
  EXPECT_NE(now[0].defaults_hash, before.defaults_hash);
  // a result that records only the whole file's hash is counted when the file changed anywhere
  EXPECT_EQ(results_with_other_defaults(now, {json{{"id", first}, {"defaults_hash", before.defaults_hash}}}), 1u);
  EXPECT_EQ(results_with_other_defaults(now, {json{{"id", first}, {"defaults_hash", now[0].defaults_hash}}}), 0u);
  EXPECT_EQ(results_with_other_defaults(now, {json{{"id", first}}}), 0u);  // older results record none
  // ... one that records the sections it read, only when they changed: BC's section is not IQL's
  ASSERT_FALSE(before.defaults_sections_hash.empty());
  EXPECT_EQ(now[0].defaults_sections_hash, before.defaults_sections_hash);
  const json made_before = {{"id", first},
                            {"defaults_hash", before.defaults_hash},
                            {"defaults_sections_hash", before.defaults_sections_hash}};
  EXPECT_EQ(results_with_other_defaults(now, {made_before}), 0u);
  edit_defaults("  expectile: 0.7", "  expectile: 0.6");  // IQL's, the first expectile in the file
  const std::vector<rcfd_sweep::Run> iql_changed = plan(load_spec(f.spec(body, "c.yaml", config_path)));
  EXPECT_EQ(iql_changed[0].id, first);
  EXPECT_NE(iql_changed[0].defaults_sections_hash, before.defaults_sections_hash);
  EXPECT_EQ(results_with_other_defaults(iql_changed, {made_before}), 1u);
  // the latest result of a run is the one that counts
  const json made_now = {{"id", first},
                         {"defaults_hash", iql_changed[0].defaults_hash},
                         {"defaults_sections_hash", iql_changed[0].defaults_sections_hash}};
  EXPECT_EQ(results_with_other_defaults(iql_changed, {made_before, made_now}), 0u);
  // another algorithm's section is not what an IQL run reads
  { std::ofstream(cfg / "hopper.yaml", std::ios::app) << "cql:\n  cql_alpha: 3.0\n"; }
  EXPECT_EQ(id(), first);
  { std::ofstream(cfg / "hopper.yaml", std::ios::app) << "iql:\n  expectile: 0.8\n"; }
  const std::string second = id();
  EXPECT_NE(second, first) << "a value of the robot's file must change the id";
  { std::ofstream(cfg / "hopper.yaml", std::ios::app) << "train:\n  batch_size: 128\n"; }
  EXPECT_NE(id(), second) << "every algorithm reads train";
}

TEST(Sweep, SpecErrorsNameTheFileAndTheKey) {
  Fixture f("errors");
  auto expect = [&](const std::string& body, const std::string& needle) {
    const std::string path = f.spec(body, "bad.yaml");
    const std::string e = error_of(path);
    EXPECT_NE(e.find(path), std::string::npos) << e;
    EXPECT_NE(e.find(needle), std::string::npos) << "wanted `" << needle << "` in: " << e;
  };
  expect("axes: {robot: hopper, log: small, algo: iql, steps: 100}\nfrobs: 1\n", "unknown key `frobs`");
  expect("axes: {robot: hopper, log: small, algo: iql, steps: 100, speed: 2}\n", "unknown axis `speed`");
  expect("axes: {robot: hopper, log: small, algo: iql}\n", "`steps` is required");
  expect("axes: {robot: hopper, log: small, algo: sarsa, steps: 100}\n", "algo");
  expect("axes: {robot: hopper, log: small, algo: iql, steps: -5}\n", "steps must be a positive integer");
  expect("axes: {robot: hopper, log: small, algo: iql, element: obs, mode: gentle, steps: 100}\n",
         "mode must be random or adversarial");
  expect("axes: {robot: hopper, log: small, algo: iql, element: obs, rate: 1.5, steps: 100}\n",
         "rate must be in (0, 1]");
  expect("axes: {robot: hopper, log: missing, algo: iql, steps: 100}\n", "missing.bag");
  expect("axes: {robot: hopper, log: small, algo: iql, steps: 100, variant: x}\n", "variant `x` is not in `variants`");
  expect("variants: {v: {iql: {frobnicate: 1}}}\naxes: {robot: hopper, log: small, algo: iql, steps: 100}\n",
         "frobnicate");
  expect("run: {evals: 3}\naxes: {robot: hopper, log: small, algo: iql, steps: 100}\n", "run: unknown key `evals`");
}

TEST(Sweep, ConcurrentWritersLoseAndTearNoLines) {
  const fs::path file = fs::temp_directory_path() / ("rcfd_sweep_append_" + std::to_string(::getpid()) + ".jsonl");
  fs::remove(file);
  const int writers = 8, lines = 150;
  // lines longer than a pipe buffer and than one page, so a torn write would show
  const std::string pad(9000, 'x');
  std::vector<pid_t> pids;
  for (int w = 0; w < writers; ++w) {
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      for (int i = 0; i < lines; ++i) append_line(file.string(), json{{"w", w}, {"i", i}, {"pad", pad}}.dump());
      _exit(0);
    }
    pids.push_back(pid);
  }
  for (pid_t p : pids) {
    int st = 0;
    ::waitpid(p, &st, 0);
    ASSERT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 0);
  }
  int bad = -1;
  const std::vector<json> rs = read_results(file.string(), &bad);
  EXPECT_EQ(bad, 0);
  ASSERT_EQ(rs.size(), static_cast<size_t>(writers * lines));
  std::set<std::pair<int, int>> seen;
  for (const json& r : rs) {
    EXPECT_EQ(r["pad"].get<std::string>().size(), pad.size());
    seen.insert({r["w"].get<int>(), r["i"].get<int>()});
  }
  EXPECT_EQ(seen.size(), rs.size());
  // a torn line (as a crash of a naive writer leaves) is counted and named, the rest still read
  { std::ofstream(file, std::ios::app) << "{\"w\": 1, \"i\"\n"; }
  std::string first;
  EXPECT_EQ(read_results(file.string(), &bad, &first).size(), rs.size());
  EXPECT_EQ(bad, 1);
  EXPECT_EQ(first, file.string() + ":" + std::to_string(writers * lines + 1));
  fs::remove(file);
}

TEST(Sweep, LocksExcludeOtherProcessesAndDieWithTheirHolder) {
  const std::string path = (fs::temp_directory_path() / ("rcfd_sweep_lock_" + std::to_string(::getpid()))).string();
  EXPECT_FALSE(FileLock::held(path));
  int to_child[2], to_parent[2];
  ASSERT_EQ(::pipe(to_child), 0);
  ASSERT_EQ(::pipe(to_parent), 0);
  const pid_t pid = ::fork();
  if (pid == 0) {
    FileLock l;
    const char ok = l.try_lock(path) ? 'y' : 'n';
    (void)!::write(to_parent[1], &ok, 1);
    char c;
    (void)!::read(to_child[0], &c, 1);  // hold it until told
    _exit(0);
  }
  char c = 0;
  ASSERT_EQ(::read(to_parent[0], &c, 1), 1);
  EXPECT_EQ(c, 'y');
  EXPECT_TRUE(FileLock::held(path));
  FileLock mine;
  EXPECT_FALSE(mine.try_lock(path));
  ::kill(pid, SIGKILL);  // the holder dies without unlocking
  ::waitpid(pid, nullptr, 0);
  EXPECT_FALSE(FileLock::held(path));
  EXPECT_TRUE(mine.try_lock(path));
  fs::remove(path);
}

TEST(Sweep, WriteAtomicLeavesTheOldFileOrTheNewOne) {
  const std::string path = (fs::temp_directory_path() / ("rcfd_sweep_atomic_" + std::to_string(::getpid()))).string();
  write_atomic(path, "old\n");
  write_atomic(path, "new\n");
  std::ifstream f(path);
  std::string s;
  std::getline(f, s);
  EXPECT_EQ(s, "new");
  for (const auto& e : fs::directory_iterator(fs::temp_directory_path()))
    EXPECT_EQ(e.path().string().find(path + ".tmp"), std::string::npos) << "left behind: " << e.path();
  fs::remove(path);
}

TEST(Sweep, TablesAreMeanAndStdOverSeedsInTheAxesOrder) {
  auto r = [](const std::string& robot, const std::string& algo, int seed, double score, double f1) {
    json j = {{"inputs", {{"robot", robot}, {"algo", algo}, {"seed", seed}}}, {"final_normalized", score}};
    if (f1 >= 0) j["detection"]["observation"]["f1"] = f1;
    return j;
  };
  const std::vector<json> rs = {r("walker2d", "iql", 0, 10, -1), r("hopper", "iql", 0, 1, -1),
                                r("hopper", "iql", 1, 3, -1),    r("hopper", "rcfd", 0, 2, 0.5),
                                r("hopper", "rcfd", 1, 6, 0.7),  r("hopper", "iql", 2, 5, -1)};
  const std::string t =
      markdown_table(rs, {{"rows", {"robot"}}, {"columns", "algo"}, {"metric", "final_normalized"}}, "test");
  // hopper/iql: 1, 3, 5 -> 3.0 ± 2.0 (sample std); hopper/rcfd: 2, 6 -> 4.0 ± 2.8; walker2d/iql: 10. Every count
  // occurs once, so the header states the smallest and each other cell gets its (n); a missing cell is –
  EXPECT_NE(t.find("| robot | algo iql | algo rcfd |"), std::string::npos) << t;
  EXPECT_NE(t.find("| hopper | 3.0 ± 2.0 (3) | 4.0 ± 2.8 (2) |"), std::string::npos) << t;
  EXPECT_NE(t.find("| walker2d | 10.0 | – |"), std::string::npos) << t;
  EXPECT_NE(t.find("one seed; (n) where a cell has another count"), std::string::npos) << t;
  EXPECT_LT(t.find("| hopper"), t.find("| walker2d"));
  // a nested metric, a filter and an explicit order
  const std::string d = markdown_table(
      rs,
      {{"rows", {"algo"}}, {"metric", "detection.observation.f1"}, {"digits", 2}, {"filter", {{"robot", "hopper"}}}},
      "test");
  EXPECT_NE(d.find("| rcfd | 0.60 ± 0.14 |"), std::string::npos) << d;
  EXPECT_EQ(d.find("| iql"), std::string::npos) << d;  // no detection metric: no row
  const std::string o = markdown_table(
      rs, {{"rows", {"robot"}}, {"metric", "final_normalized"}, {"order", {{"robot", {"walker2d", "hopper"}}}}},
      "test");
  EXPECT_LT(o.find("| walker2d"), o.find("| hopper")) << o;
  EXPECT_EQ(metric(rs[3], "detection.observation.f1").value(), 0.5);
  EXPECT_FALSE(metric(rs[0], "detection.observation.f1").has_value());
  EXPECT_FALSE(metric(rs[0], "inputs.robot").has_value());  // not a number
  const json ci = {{"mi", {{"ci95", {0.19, 0.28}}}}};
  EXPECT_EQ(metric(ci, "mi.ci95.1").value(), 0.28);  // an array element by index
  EXPECT_FALSE(metric(ci, "mi.ci95.2").has_value());
  // a curve's tail: the mean score of its last K [step, score] points
  const json curve = {{"eval_curve", {{10, 1.0}, {20, 4.0}, {30, 6.0}, {40, 11.0}}}};
  EXPECT_DOUBLE_EQ(metric(curve, "eval_curve.tail.3").value(), 7.0);
  EXPECT_DOUBLE_EQ(metric(curve, "eval_curve.tail.1").value(), 11.0);
  EXPECT_DOUBLE_EQ(metric(curve, "eval_curve.tail.4").value(), 5.5);
  EXPECT_FALSE(metric(curve, "eval_curve.tail.5").has_value());  // shorter than its tail
  EXPECT_FALSE(metric(curve, "eval_curve.tail.0").has_value());
  EXPECT_FALSE(metric(curve, "eval_curve.tail").has_value());
  EXPECT_FALSE(metric(curve, "eval_curve.tail.x").has_value());
  EXPECT_EQ(metric(curve, "eval_curve.1.1").value(), 4.0);  // indices as before
}

TEST(Sweep, PlotsAgainstAnAxisAverageTheFinalScoreOverSeeds) {
  auto r = [](double rate, const std::string& algo, int seed, double score) {
    return json{{"inputs", {{"robot", "walker2d"}, {"rate", rate}, {"algo", algo}, {"seed", seed}}},
                {"final_normalized", score}};
  };
  const std::vector<json> rs = {r(0.3, "iql", 0, 10), r(0.1, "iql", 0, 30), r(0.1, "iql", 1, 20), r(0.1, "rcfd", 0, 40),
                                json{{"inputs", {{"algo", "iql"}}}}};
  const json c = curve_data(rs, {{"file", "f4.png"}, {"panels", {"robot"}}, {"series", "algo"}, {"x", "rate"}});
  EXPECT_EQ(c["xlabel"], "rate");
  ASSERT_EQ(c["panels"].size(), 1u);  // the result without a rate is left out
  const json& iql = c["panels"][0]["series"][0];
  EXPECT_EQ(iql["name"], "algo iql");
  EXPECT_EQ(iql["step"], json({0.1, 0.3}));
  EXPECT_EQ(iql["mean"], json({25.0, 10.0}));
  EXPECT_EQ(iql["n"], json({2, 1}));
  EXPECT_EQ(c["panels"][0]["series"][1]["mean"], json({40.0}));
}

TEST(Sweep, PlotsAgainstNamedValuesGiveOnePanelPerKeyAndShareTheCommonPoint) {
  // the paper's Figure 5: variants that each set one weight, the default point in every panel
  auto r = [](const std::string& variant, int seed, double score) {
    return json{{"inputs", {{"robot", "hopper"}, {"variant", variant}, {"seed", seed}}}, {"final_normalized", score}};
  };
  const std::vector<json> rs = {r("joint", 0, 10), r("joint", 1, 20), r("cause_0", 0, 5), r("contrastive_1.0", 0, 7),
                                r("staged", 0, 99)};
  const json plot = {{"file", "f5.png"},
                     {"x", "variant"},
                     {"x_values",
                      {{"(a) contrastive", {{"contrastive_1.0", 1.0}, {"joint", 0.5}}},
                       {"(c) cause", {{"cause_0", 0.0}, {"joint", 0.5}}}}}};
  const json c = curve_data(rs, plot);
  ASSERT_EQ(c["panels"].size(), 2u);
  EXPECT_EQ(c["panels"][0]["title"], "(a) contrastive");
  EXPECT_EQ(c["panels"][1]["title"], "(c) cause");
  const json& a = c["panels"][0]["series"][0];
  EXPECT_EQ(a["step"], json({0.5, 1.0}));
  EXPECT_EQ(a["mean"], json({15.0, 7.0}));  // the two seeds of the default point, then contrastive 1.0
  EXPECT_EQ(a["n"], json({2, 1}));
  EXPECT_EQ(c["panels"][1]["series"][0]["step"], json({0.0, 0.5}));  // staged is in no panel
  EXPECT_THROW(curve_data(rs, {{"file", "x.png"}, {"x", "variant"}, {"x_values", {{"p", {{"joint", "half"}}}}}}),
               std::invalid_argument);
  EXPECT_THROW(curve_data(rs, {{"file", "x.png"}, {"x_values", {{"p", {{"joint", 0.5}}}}}}), std::invalid_argument);
}

TEST(Sweep, BarPlotsPutOneBarPerValueInTheGivenOrder) {
  // the paper's Figure 3: one bar per variant, mean and std over seeds
  auto r = [](const std::string& variant, int seed, double score) {
    return json{{"inputs", {{"robot", "hopper"}, {"variant", variant}, {"seed", seed}}}, {"final_normalized", score}};
  };
  const std::vector<json> rs = {r("no_gcan", 0, 4), r("full", 0, 10), r("full", 1, 20), r("no_perturbation", 0, 6)};
  const json c = curve_data(rs, {{"file", "f3.png"},
                                 {"kind", "bar"},
                                 {"x", "variant"},
                                 {"order", {"full", "no_perturbation", "no_gcan"}},
                                 {"labels", {{"full", "RCFD"}}}});
  EXPECT_EQ(c["kind"], "bar");
  EXPECT_EQ(c["xticklabels"], json({"RCFD", "no_perturbation", "no_gcan"}));
  ASSERT_EQ(c["panels"].size(), 1u);
  const json& s = c["panels"][0]["series"][0];
  EXPECT_EQ(s["step"], json({0.0, 1.0, 2.0}));
  EXPECT_EQ(s["mean"], json({15.0, 6.0, 4.0}));
  EXPECT_NEAR(s["std"][0].get<double>(), std::sqrt(50.0), 1e-12);
  // one panel per element, in the paper's order rather than the names' (act, obs, rew)
  std::vector<json> by_element;
  for (const char* e : {"rew", "act", "obs"}) {
    json x = r("full", 0, 1);
    x["inputs"]["element"] = e;
    by_element.push_back(x);
  }
  json spec = {{"file", "f3.png"}, {"kind", "bar"}, {"x", "variant"}, {"panels", {"element"}}};
  auto titles = [](const json& c) {
    std::vector<std::string> t;
    for (const json& p : c["panels"]) t.push_back(p["title"]);
    return t;
  };
  EXPECT_EQ(titles(curve_data(by_element, spec)),
            (std::vector<std::string>{"element act", "element obs", "element rew"}));
  spec["panel_order"] = {{"element", {"obs", "act"}}};  // rew, not listed, comes after them
  EXPECT_EQ(titles(curve_data(by_element, spec)),
            (std::vector<std::string>{"element obs", "element act", "element rew"}));
  // two axes: the first one groups the panels, in its values' own order when it is not listed
  std::vector<json> two;
  for (const char* robot : {"walker2d", "hopper"})
    for (const char* e : {"rew", "act", "obs"}) {
      json x = r("full", 0, 1);
      x["inputs"]["robot"] = robot;
      x["inputs"]["element"] = e;
      two.push_back(x);
    }
  json spec2 = {{"file", "f.png"},
                {"kind", "bar"},
                {"x", "variant"},
                {"panels", {"robot", "element"}},
                {"panel_order", {{"element", {"obs", "act", "rew"}}}}};
  EXPECT_EQ(titles(curve_data(two, spec2)),
            (std::vector<std::string>{"robot hopper, element obs", "robot hopper, element act",
                                      "robot hopper, element rew", "robot walker2d, element obs",
                                      "robot walker2d, element act", "robot walker2d, element rew"}));
  spec["panel_order"] = {{"robot", {"hopper"}}};  // not an axis of panels
  EXPECT_THROW(curve_data(by_element, spec), std::invalid_argument);
  spec["panel_order"] = {{"element", {true}}};  // not a value
  EXPECT_THROW(curve_data(by_element, spec), std::invalid_argument);
  EXPECT_THROW(curve_data(rs, {{"file", "x.png"}, {"kind", "bar"}}), std::invalid_argument);  // bars of what?
  EXPECT_THROW(curve_data(rs, {{"file", "x.png"}, {"kind", "pie"}, {"x", "variant"}}), std::invalid_argument);
}

TEST(Sweep, ComparisonsGiveTheDifferenceWithABootstrapInterval) {
  auto r = [](const std::string& robot, const std::string& algo, int seed, double score) {
    return json{{"inputs", {{"robot", robot}, {"element", "obs"}, {"algo", algo}, {"seed", seed}}},
                {"final_normalized", score}};
  };
  // rcfd is iql + 5 in every cell, riql iql + 2 on hopper and iql - 2 on walker2d; seeds agree
  // within a cell, so only the drawing of cells moves the differences
  std::vector<json> rs;
  const double base[2][3] = {{12, 12, 12}, {30, 30, 30}};
  const char* robots[2] = {"hopper", "walker2d"};
  for (int c = 0; c < 2; ++c)
    for (int s = 0; s < 3; ++s) {
      rs.push_back(r(robots[c], "iql", s, base[c][s]));
      rs.push_back(r(robots[c], "rcfd", s, base[c][s] + 5));
      rs.push_back(r(robots[c], "riql", s, base[c][s] + (c == 0 ? 2 : -2)));
    }
  rs.push_back(r("halfcheetah", "rcfd", 0, 99));  // a cell the others lack: left out
  const json cmp = {
      {"method", "rcfd"}, {"against", {"iql", "riql"}}, {"cells", {"robot", "element"}}, {"bootstrap", 2000}};
  const std::string t = markdown_comparison(rs, cmp, "test");
  EXPECT_NE(t.find("over the 2 cells (robot x element)"), std::string::npos) << t;
  EXPECT_NE(t.find("3 seed(s) per cell"), std::string::npos) << t;
  // means over cells: iql (12 + 30) / 2 = 21, riql 21, rcfd 26; the interval of a constant
  // difference is that constant, and every resample is above 0
  EXPECT_NE(t.find("| rcfd | 26.0 |"), std::string::npos) << t;
  EXPECT_NE(t.find("| iql (best) | 21.0 | +5.0 | [+5.0, +5.0] | 1.000 |"), std::string::npos) << t;
  EXPECT_NE(t.find("the best of the others (iql): +5.0, 95 % interval [+5.0, +5.0]: ahead"), std::string::npos) << t;
  // riql's difference is 3 on hopper and 7 on walker2d: the interval spans them, and it is
  // deterministic (the same seed, the same text). The seeds of different methods are different
  // runs, drawn independently (no pairing by seed index)
  EXPECT_NE(t.find("| riql | 21.0 | +5.0 | [+3.0, +7.0] |"), std::string::npos) << t;
  EXPECT_EQ(t, markdown_comparison(rs, cmp, "test"));
  // noise larger than the difference: the interval covers 0
  std::vector<json> noisy;
  for (int s = 0; s < 4; ++s) {
    noisy.push_back(r("hopper", "iql", s, s % 2 ? 40 : 0));
    noisy.push_back(r("hopper", "rcfd", s, s % 2 ? 0 : 42));
  }
  const std::string n =
      markdown_comparison(noisy, {{"method", "rcfd"}, {"against", {"iql"}}, {"cells", {"robot"}}}, "t");
  EXPECT_NE(n.find("no difference shown"), std::string::npos) << n;
  EXPECT_NE(markdown_comparison({}, cmp, "test").find("no cell has results"), std::string::npos);
  EXPECT_THROW(markdown_comparison(rs, {{"method", "rcfd"}, {"cells", {"robot"}}}, "test"), std::exception);
  // two runs of one method, cell and seed (here: by variant, where an IQL run and an RCFD run
  // share the variant's name) are not pooled as seeds: the comparison names them and the axis
  std::vector<json> shared = {{{"id", "a"},
                               {"inputs", {{"element", "obs"}, {"algo", "rcfd"}, {"variant", "full"}, {"seed", 0}}},
                               {"final_normalized", 30}},
                              {{"id", "b"},
                               {"inputs", {{"element", "obs"}, {"algo", "iql"}, {"variant", "full"}, {"seed", 0}}},
                               {"final_normalized", 20}},
                              {{"id", "c"},
                               {"inputs", {{"element", "obs"}, {"algo", "rcfd"}, {"variant", "no_gcan"}, {"seed", 0}}},
                               {"final_normalized", 25}}};
  const json by_variant = {{"method", "full"}, {"against", {"no_gcan"}}, {"by", "variant"}, {"cells", {"element"}}};
  try {
    markdown_comparison(shared, by_variant, "spec.yaml: report.comparisons[0]");
    ADD_FAILURE() << "two runs of one cell and seed were pooled";
  } catch (const SweepError& e) {
    EXPECT_NE(std::string(e.what()).find("has two runs (a and b)"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("report.comparisons[0]"), std::string::npos) << e.what();
  }
  const std::string named = markdown_comparison(shared,
                                                {{"method", "full"},
                                                 {"against", {"no_gcan"}},
                                                 {"by", "variant"},
                                                 {"cells", {"element"}},
                                                 {"filter", {{"algo", "rcfd"}}}},
                                                "t");
  EXPECT_NE(named.find("+5.0"), std::string::npos) << named;
}

TEST(Sweep, CurvesAverageTheEvaluationsOfEachStepOverSeeds) {
  auto r = [](int seed, const std::string& v, json curve) {
    return json{{"inputs", {{"robot", "hopper"}, {"variant", v}, {"seed", seed}}}, {"eval_curve", curve}};
  };
  const std::vector<json> rs = {r(0, "full", {{100, 1.0}, {200, 3.0}}), r(1, "full", {{100, 3.0}, {200, 5.0}}),
                                r(0, "no_gcan", {{100, 2.0}})};
  const json c = curve_data(rs, {{"file", "x.png"}, {"panels", {"robot"}}, {"series", "variant"}});
  ASSERT_EQ(c["panels"].size(), 1u);
  EXPECT_EQ(c["panels"][0]["title"], "robot hopper");
  const json& full = c["panels"][0]["series"][0];
  EXPECT_EQ(full["name"], "variant full");
  EXPECT_EQ(full["step"], json({100.0, 200.0}));
  EXPECT_EQ(full["mean"], json({2.0, 4.0}));
  EXPECT_NEAR(full["std"][0].get<double>(), std::sqrt(2.0), 1e-12);
  EXPECT_EQ(c["panels"][0]["series"][1]["n"], json({1}));
}

TEST(Sweep, HashIsFnv1a128) {
  // the FNV-1a 128-bit reference values of "" and "a"
  EXPECT_EQ(hash_hex(""), "6c62272e07bb014262b821756295c58d");
  EXPECT_EQ(hash_hex("a"), "d228cb696f1a8caf78912b704e4a8964");
}
