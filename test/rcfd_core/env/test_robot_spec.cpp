// Robot specs: the built-in specs reproduce the gym robots as they were before specs existed (the
// same returns for the same seeds), a spec file equals its built-in, a robot of one's own from an
// MJCF or a URDF, the reward and termination terms, the bundle's robot contract, and every
// mistake a user makes in a spec refused with a message naming the file, field and joint.
#include <gtest/gtest.h>
#include <mujoco/mujoco.h>
#include <rcfd_core/env/eval.h>

#include <cmath>
#include <filesystem>
#include <fstream>

using namespace rcfd;
namespace fs = std::filesystem;

namespace {

struct Golden {
  const char* robot;
  uint64_t seed;
  double first_obs_sum, ret;
  int length;
  bool terminated;
  double last_obs_sum;
};

// Measured with the MujocoEnv that hard-coded the three robots (commit a085a22, before robot
// specs), by the rollout below: reset(seed), actions from Rng(100 + seed) uniform in [-1.3, 1.3]
// (seed 3: 0.4 sin(0.05 t + i)), at most 300 steps.
const Golden kGolden[] = {
    {"hopper", 0, 1.2561098848624179, 23.625606968024755, 21, true, -8.1612107147749864},
    {"hopper", 1, 1.2376678996266581, 4.1212360619132973, 9, true, -5.7067382170527319},
    {"hopper", 2, 1.2510276493848704, 18.956023670695959, 21, true, -8.2674731517058628},
    {"hopper", 3, 1.2428811039068226, 63.471084831661436, 39, true, 1.6963676636338816},
    {"walker2d", 0, 1.2607070090569001, 3.0040987177436436, 13, true, -39.64430409926819},
    {"walker2d", 1, 1.235416230416359, -2.2927321198529009, 11, true, -24.473552029966321},
    {"walker2d", 2, 1.2487152416535972, 4.6293957958304377, 15, true, -13.101462797249301},
    {"walker2d", 3, 1.2412787419509406, 0.72175997765508204, 28, true, -44.488911739566092},
    {"halfcheetah", 0, 0.21486378917796037, -105.55952188398757, 300, false, 6.339854284216468},
    {"halfcheetah", 1, -0.47888671429636182, -113.36459913100602, 300, false, 9.0568307395875678},
    {"halfcheetah", 2, -0.2722892665528977, -66.125047905800116, 300, false, -15.4023981084563},
    {"halfcheetah", 3, -0.0080575628144450226, -17.897410848832479, 300, false, -0.38801259895704104},
};

Golden rollout(MujocoEnv& env, uint64_t seed) {
  Golden g{env.name().c_str(), seed, 0, 0, 0, false, 0};
  VecD o = env.reset(seed), n(env.obs_dim()), a(env.act_dim());
  g.first_obs_sum = o.sum();
  Rng rng(100 + seed);
  for (int t = 0; t < 300; ++t) {
    for (int i = 0; i < env.act_dim(); ++i) a(i) = seed == 3 ? 0.4 * std::sin(0.05 * t + i) : rng.uniform(-1.3, 1.3);
    const StepResult r = env.step(a, n);
    g.ret += r.reward;
    ++g.length;
    if (r.terminated) {
      g.terminated = true;
      break;
    }
  }
  g.last_obs_sum = n.sum();
  return g;
}

void expect_close(double got, double want, const std::string& what) {
  EXPECT_NEAR(got, want, 1e-9 * std::max(1.0, std::abs(want))) << what;
}

std::string config_dir() { return RCFD_CONFIG_DIR; }

// a folder of its own per test, holding the files it writes
struct TempDir {
  fs::path path;
  explicit TempDir(const std::string& name) : path(fs::temp_directory_path() / ("rcfd_spec_" + name)) {
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
  std::string write(const std::string& file, const std::string& text) const {
    std::ofstream(path / file) << text;
    return (path / file).string();
  }
};

// a two-joint slider-and-hinge robot in MJCF: root slide x, one actuated hinge
const char* kSliderXml = R"(<mujoco model="slider">
  <option timestep="0.01"/>
  <worldbody>
    <body name="cart" pos="0 0 1">
      <joint name="x" type="slide" axis="1 0 0"/>
      <geom type="box" size="0.1 0.1 0.1" mass="1"/>
      <body name="pole">
        <joint name="hinge" type="hinge" axis="0 1 0" damping="0.1"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.5" size="0.02" mass="0.2"/>
      </body>
    </body>
  </worldbody>
  <actuator><motor joint="x" gear="50" ctrllimited="true" ctrlrange="-1 1"/></actuator>
</mujoco>)";

std::string expect_refused(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  ADD_FAILURE() << "accepted";
  return "";
}

}  // namespace

TEST(RobotSpec, BuiltinSpecsGiveTheSameReturnsAsTheHardCodedRobots) {
  for (const Golden& want : kGolden) {
    MujocoEnv env(want.robot);
    const Golden got = rollout(env, want.seed);
    const std::string what = std::string(want.robot) + " seed " + std::to_string(want.seed);
    expect_close(got.first_obs_sum, want.first_obs_sum, what + " reset");
    expect_close(got.ret, want.ret, what + " return");
    EXPECT_EQ(got.length, want.length) << what;
    EXPECT_EQ(got.terminated, want.terminated) << what;
    expect_close(got.last_obs_sum, want.last_obs_sum, what + " last observation");
    EXPECT_EQ(env.warning_count(), 0) << what;
  }
}

TEST(RobotSpec, SpecFilesEqualTheBuiltinsAndNameTheirContract) {
  for (const auto& name : builtin_robots()) {
    const RobotSpec built_in = load_robot_spec(name);
    const RobotSpec file = load_robot_spec(config_dir() + "/robots/" + name + ".yaml");
    EXPECT_TRUE(built_in.embedded);
    EXPECT_FALSE(file.embedded);
    EXPECT_EQ(built_in.hash, file.hash) << name << ": the embedded spec and model are the committed files";
    EXPECT_EQ(built_in.hash_hex().size(), 16u);
    MujocoEnv a(name), b(config_dir() + "/robots/" + name + ".yaml");
    EXPECT_EQ(a.obs_names(), b.obs_names());
    EXPECT_EQ(a.mjcf(), b.mjcf());
    EXPECT_EQ(rollout(a, 5).ret, rollout(b, 5).ret) << name;
    EXPECT_EQ(a.velocity_clip(), name == "halfcheetah" ? 0.0 : 10.0);
    EXPECT_EQ(std::string(mj_id2name(a.model(), mjOBJ_BODY, a.root_body())), "torso");
  }
  EXPECT_TRUE(is_builtin_robot("Hopper-v2"));
  EXPECT_TRUE(is_builtin_robot("cheetah"));
  EXPECT_FALSE(is_builtin_robot("ant"));
  const std::string unknown = expect_refused([] { load_robot_spec("ant"); });
  EXPECT_NE(unknown.find("unknown robot 'ant'"), std::string::npos) << unknown;
  EXPECT_NE(unknown.find("robot spec file"), std::string::npos) << unknown;
  const std::string missing = expect_refused([] { load_robot_spec("/nonexistent/arm.yaml"); });
  EXPECT_NE(missing.find("robot spec /nonexistent/arm.yaml: cannot read the file"), std::string::npos) << missing;
}

TEST(RobotSpec, ARobotOfOnesOwnFromAnMjcfWithItsRewardAndTermination) {
  TempDir dir("mjcf");
  dir.write("slider.xml", kSliderXml);
  const std::string spec = dir.write("slider.yaml", R"(name: slider
model: slider.xml
frame_skip: 2
max_episode_steps: 7
observation: {omit_positions: [x], velocity_clip: 0.5}
reward:
  forward_velocity: {joint: x, weight: 2.0}
  alive_bonus: 0.25
  control_cost: 0.5
  pose_cost: {weight: 3.0, target: {hinge: 0.1}}
termination:
  healthy_range: {hinge: [-1.5, 1.5]}
reset_noise:
  qpos: {distribution: normal, scale: 0.0}
)");
  MujocoEnv env(spec);
  EXPECT_EQ(env.name(), "slider");
  EXPECT_EQ(env.obs_names(), (std::vector<std::string>{"hinge/position", "x/velocity", "hinge/velocity"}));
  EXPECT_EQ(env.act_names(), std::vector<std::string>{"x"});
  EXPECT_DOUBLE_EQ(env.dt(), 0.02);
  EXPECT_DOUBLE_EQ(env.gear(0), 50.0);
  EXPECT_EQ(env.max_episode_steps(), 7);
  EXPECT_EQ(std::string(mj_id2name(env.model(), mjOBJ_BODY, env.root_body())),
            "cart");  // the first body below the world
  // no reference scores: the normalised score is the return
  EXPECT_DOUBLE_EQ(env.normalized_score(12.5), 12.5);
  // reward = 2 x_vel + 0.25 - 0.5 a^2 - 3 (hinge - 0.1)^2, from the state MuJoCo reached
  VecD o = env.reset(0), n(env.obs_dim()), a(1);
  EXPECT_EQ(o, VecD::Zero(3)) << "zero reset noise";
  a << 1.7;  // clipped to 1
  const double x0 = env.qpos()(0);
  const StepResult r = env.step(a, n);
  const VecD q = env.qpos(), v = env.qvel();
  const double xv = (q(0) - x0) / env.dt();
  EXPECT_DOUBLE_EQ(r.x_velocity, xv);
  EXPECT_NEAR(r.reward, 2 * xv + 0.25 - 0.5 - 3 * (q(1) - 0.1) * (q(1) - 0.1), 1e-12);
  EXPECT_EQ(n(1), std::clamp(v(0), -0.5, 0.5)) << "velocities clipped to the spec's bound";
  EXPECT_GT(std::abs(v(0)), 0.5) << "the push is fast enough to be clipped";
  // the time limit is the spec's
  int steps = 1;
  bool truncated = false;
  a << 0.0;
  while (!truncated) {
    const StepResult s = env.step(a, n);
    ++steps;
    truncated = s.truncated;
    ASSERT_FALSE(s.terminated);
  }
  EXPECT_EQ(steps, 7);
  // a pole outside its healthy range ends the episode
  env.reset(0);
  env.data()->qpos[1] = 1.6;
  a << 0.0;
  EXPECT_TRUE(env.step(a, n).terminated);
}

TEST(RobotSpec, AUrdfRobotGetsTheSpecsMotors) {
  const std::string spec = config_dir() + "/robots/planar_arm.yaml";
  MujocoEnv env(spec);
  EXPECT_EQ(env.name(), "planar_arm");
  EXPECT_EQ(env.joint_names(), (std::vector<std::string>{"shoulder", "elbow"}));
  EXPECT_EQ(env.act_names(), (std::vector<std::string>{"shoulder", "elbow"}));
  EXPECT_EQ(env.obs_names(),
            (std::vector<std::string>{"shoulder/position", "elbow/position", "shoulder/velocity", "elbow/velocity"}));
  EXPECT_DOUBLE_EQ(env.gear(0), 15.0);
  EXPECT_DOUBLE_EQ(env.gear(1), 8.0);
  EXPECT_DOUBLE_EQ(env.dt(), 0.02);
  EXPECT_EQ(std::string(mj_id2name(env.model(), mjOBJ_BODY, env.root_body())), "base");
  EXPECT_NE(env.mjcf().find("<motor name=\"shoulder\""), std::string::npos) << "the compiled MJCF holds the motors";
  // without the spec's motors the URDF still yields MuJoCo's MJCF of it (not the URDF's text),
  // and a model without actuators is refused
  RobotSpec bare = load_robot_spec(spec);
  bare.actuators.clear();
  std::string bare_mjcf;
  mjModel* m0 = compile_robot_model(bare, &bare_mjcf);
  EXPECT_EQ(m0->nu, 0);
  mj_deleteModel(m0);
  EXPECT_NE(bare_mjcf.find("<mujoco"), std::string::npos);
  EXPECT_EQ(bare_mjcf.find("<robot"), std::string::npos);
  EXPECT_THROW(MujocoEnv{bare}, std::invalid_argument);
  // the model recompiles from its MJCF (rcfd render does this)
  mjModel* again = compile_mjcf("arm.xml", env.mjcf());
  EXPECT_EQ(again->nu, 2);
  mj_deleteModel(again);
  // hanging still costs the pose error; a controller that holds the target pose earns more
  VecD o = env.reset(3), n(env.obs_dim()), a(2);
  double idle = 0, held = 0;
  for (int t = 0; t < env.max_episode_steps(); ++t) idle += env.step(VecD::Zero(2), n).reward;
  o = env.reset(3);
  for (int t = 0; t < env.max_episode_steps(); ++t) {
    a(0) = std::clamp(3.0 * (1.2 - o(0)) - 0.5 * o(2) + 0.45, -1.0, 1.0);
    a(1) = std::clamp(3.0 * (-0.8 - o(1)) - 0.5 * o(3), -1.0, 1.0);
    held += env.step(a, n).reward;
    o = n;
  }
  EXPECT_GT(held, idle + 100) << "idle " << idle << ", held " << held;
  EXPECT_NEAR(o(0), 1.2, 0.15);
  EXPECT_EQ(env.warning_count(), 0);
}

TEST(RobotSpec, MistakesInASpecAreRefusedNamingTheFileFieldAndJoint) {
  TempDir dir("errors");
  dir.write("slider.xml", kSliderXml);
  auto refused = [&](const std::string& body) {
    const std::string path = dir.write("bad.yaml", body);
    return expect_refused([&] { MujocoEnv env(path); });
  };
  auto expect_says = [](const std::string& msg, std::initializer_list<const char*> parts) {
    for (const char* p : parts) EXPECT_NE(msg.find(p), std::string::npos) << "'" << p << "' not in: " << msg;
  };
  const std::string base = "name: slider\nmodel: slider.xml\n";
  expect_says(refused(base + "observation: {omit_positions: [rootx]}\n"),
              {"bad.yaml", "observation.omit_positions", "joint 'rootx' is not in the model", "its joints: x, hinge"});
  expect_says(refused(base + "reward: {forward_velocity: {joint: foo}}\n"),
              {"reward.forward_velocity.joint", "joint 'foo'"});
  expect_says(refused(base + "termination: {healthy_range: {hinge: [1, -1]}}\n"),
              {"termination.healthy_range.hinge", "low < high"});
  expect_says(refused(base + "termination: {healthy_range: {nope: [-1, 1]}}\n"), {"joint 'nope'"});
  expect_says(refused(base + "frame_skipp: 4\n"), {"unknown field 'frame_skipp'", "known here"});
  expect_says(refused(base + "reward: {control_costs: 1}\n"), {"unknown field 'reward.control_costs'"});
  expect_says(refused(base + "frame_skip: 0\n"), {"field 'frame_skip'"});
  expect_says(refused(base + "reset_noise: {qpos: {distribution: cauchy}}\n"), {"reset_noise.qpos.distribution"});
  expect_says(refused("model: slider.xml\n"), {"field 'name'"});
  expect_says(refused("name: a b\nmodel: slider.xml\n"), {"field 'name'", "letters, digits"});
  expect_says(refused("name: slider\nmodel: missing.xml\n"), {"field 'model'", "missing.xml is not a file"});
  expect_says(refused(base + "actuators: [{joint: hinge, gear: 2}]\n"), {"already has 1 actuators"});
  expect_says(refused(base + "reward: {source: topic, control_cost: 1}\n"), {"no reward terms"});
  expect_says(refused("name: slider\nmodel: slider.xml\nobservation: [1, 2]\n"), {"field 'observation'"});
  expect_says(refused("name: [\n"), {"not valid YAML"});
  // what JointState cannot carry, and actuators outside rcfd's [-1, 1] contract
  std::string xml = kSliderXml;
  dir.write("ball.xml", std::string(xml).replace(xml.find("type=\"hinge\" axis=\"0 1 0\""), 25, "type=\"ball\""));
  expect_says(refused("name: ball\nmodel: ball.xml\n"), {"joint 'hinge' is a ball joint", "slide and hinge"});
  dir.write("range.xml", std::string(xml).replace(xml.find("ctrlrange=\"-1 1\""), 16, "ctrlrange=\"-2 2\""));
  expect_says(refused("name: range\nmodel: range.xml\n"), {"actuator", "ctrlrange=\"-1 1\""});
  dir.write("broken.xml", "<mujoco><worldbody><body></mujoco>");
  expect_says(refused("name: broken\nmodel: broken.xml\n"), {"model", "MuJoCo could not compile it"});
  // a spec without a model describes a logged robot: no simulation of it
  expect_says(refused("name: real_arm\nactuators: [{joint: j1, gear: 3}]\n"), {"has no model to simulate"});
  EXPECT_FALSE(
      load_robot_spec(dir.write("real.yaml", "name: real_arm\nactuators: [{joint: j1, gear: 3}]\n")).has_model());
}

TEST(RobotSpec, BundlesCarryTheRobotContractAndOldOnesGetItFromTheBuiltin) {
  MujocoEnv env("walker2d");
  PolicyMeta m;
  m.algo = "bc";
  m.env = "walker2d";
  m.obs_names = env.obs_names();
  m.act_names = env.act_names();
  m.obs_mean = VecF::Zero(env.obs_dim());
  m.obs_std = VecF::Ones(env.obs_dim());
  // an old bundle: no rcfd.robot.* keys; the built-in robot supplies them
  PolicyMeta old = read_policy_meta(make_policy_bundle(m, {}), "old.rcfd", {});
  EXPECT_FALSE(old.has_robot_contract());
  EXPECT_TRUE(complete_robot_contract(old));
  EXPECT_EQ(old.gear, std::vector<double>(6, 100.0));
  EXPECT_EQ(old.velocity_clip, 10.0);
  EXPECT_EQ(old.robot_spec_hash, env.spec().hash_hex());
  // a new one keeps what it was trained with, whatever the robot is called
  m.env = "planar_arm";
  m.gear = {15, 8, 1, 2, 3, 4};
  m.velocity_clip = 0;
  m.robot_spec_hash = "0123456789abcdef";
  Bundle b = make_policy_bundle(m, {});
  PolicyMeta back = read_policy_meta(b, "new.rcfd", {});
  ASSERT_TRUE(back.has_robot_contract());
  EXPECT_TRUE(complete_robot_contract(back));  // leaves it as it is
  EXPECT_EQ(back.gear, m.gear);
  EXPECT_EQ(back.velocity_clip, 0.0);
  EXPECT_EQ(back.robot_spec_hash, "0123456789abcdef");
  b.metadata["rcfd.robot.gear"] = "[15, 8]";
  try {
    read_policy_meta(b, "new.rcfd", {});
    ADD_FAILURE() << "a gear per action is required";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("rcfd.robot.gear has 2 values for 6 actions"), std::string::npos) << e.what();
  }
  // an old bundle of a robot that is not built in has none (policy_node refuses to serve it)
  m.gear.clear();
  m.velocity_clip = -1;
  PolicyMeta orphan = read_policy_meta(make_policy_bundle(m, {}), "orphan.rcfd", {});
  EXPECT_FALSE(complete_robot_contract(orphan));
  EXPECT_FALSE(orphan.has_robot_contract());
  m.env = "walker2d";  // a built-in name with other channels: no contract from it either
  m.act_names = {"a", "b", "c", "d", "e", "f"};
  PolicyMeta renamed = read_policy_meta(make_policy_bundle(m, {}), "renamed.rcfd", {});
  EXPECT_FALSE(complete_robot_contract(renamed));
}
