// rostest: live reconfiguration (dynamic_reconfigure) of policy_node, fault_injector_node and
// sim_node through their ~set_parameters services, the way rqt_reconfigure and `dynparam set`
// change them. Each change must act on the messages after it and show in /diagnostics; a value the
// node cannot use must be refused with its reason, the values in force kept (and answered).
#include <diagnostic_msgs/DiagnosticArray.h>
#include <dynamic_reconfigure/Reconfigure.h>
#include <gtest/gtest.h>
#include <rcfd_msgs/Diagnosis.h>
#include <rcfd_msgs/Fault.h>
#include <ros/ros.h>
#include <sensor_msgs/JointState.h>

#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "serve_probe.h"

namespace {

// what the test hears: the latest status of each diagnostic task, diagnoses and fault records
// (with the wall time they arrived), joint_states arrival times
struct Probe {
  std::mutex mu;
  std::map<std::string, diagnostic_msgs::DiagnosticStatus> status;  // by name
  std::vector<rcfd_msgs::Diagnosis> diagnoses;
  std::vector<rcfd_msgs::Fault> faults;
  std::vector<ros::WallTime> states;
  std::vector<ros::Subscriber> subs;

  explicit Probe(ros::NodeHandle& nh) {
    subs.push_back(nh.subscribe<diagnostic_msgs::DiagnosticArray>(
        "/diagnostics", 1000, [this](const diagnostic_msgs::DiagnosticArray::ConstPtr& m) {
          std::lock_guard<std::mutex> l(mu);
          for (const auto& s : m->status) status[s.name] = s;
        }));
    subs.push_back(
        nh.subscribe<rcfd_msgs::Diagnosis>("rcfd/diagnosis", 10000, [this](const rcfd_msgs::Diagnosis::ConstPtr& m) {
          std::lock_guard<std::mutex> l(mu);
          diagnoses.push_back(*m);
        }));
    subs.push_back(nh.subscribe<rcfd_msgs::Fault>("rcfd/faults", 10000, [this](const rcfd_msgs::Fault::ConstPtr& m) {
      std::lock_guard<std::mutex> l(mu);
      faults.push_back(*m);
    }));
    subs.push_back(nh.subscribe<sensor_msgs::JointState>("joint_states_raw", 10000,
                                                         [this](const sensor_msgs::JointState::ConstPtr&) {
                                                           std::lock_guard<std::mutex> l(mu);
                                                           states.push_back(ros::WallTime::now());
                                                         }));
  }
  // a value of the task's latest status ("" when not seen); call under the lock
  std::string value(const std::string& status_name, const std::string& key) const {
    const auto it = status.find(status_name);
    if (it == status.end()) return "";
    for (const auto& kv : it->second.values)
      if (kv.key == key) return kv.value;
    return "";
  }
  std::string seen(const std::string& status_name, const std::string& key) const {
    const std::string v = value(status_name, key);
    return status.count(status_name) ? "'" + key + "' = '" + v + "'" : "no status named '" + status_name + "' yet";
  }
};

struct Change {
  std::map<std::string, bool> bools;
  std::map<std::string, int> ints;
  std::map<std::string, double> doubles;
  std::map<std::string, std::string> strs;
};

template <typename P, typename V>
void add_parameters(std::vector<P>& into, const std::map<std::string, V>& from) {
  for (const auto& [k, v] : from) {
    P p;
    p.name = k;
    p.value = v;
    into.push_back(p);
  }
}

// calls <node>/set_parameters; the configuration in force after it (what the node answered)
dynamic_reconfigure::Config reconfigure(const std::string& node, const Change& c) {
  dynamic_reconfigure::Reconfigure srv;
  add_parameters(srv.request.config.bools, c.bools);
  add_parameters(srv.request.config.ints, c.ints);
  add_parameters(srv.request.config.doubles, c.doubles);
  add_parameters(srv.request.config.strs, c.strs);
  const std::string service = node + "/set_parameters";
  EXPECT_TRUE(ros::service::waitForService(service, ros::Duration(30))) << service << " never came up";
  EXPECT_TRUE(ros::service::call(service, srv)) << service;
  return srv.response.config;
}

// a value of the answer (a failure when it lacks the parameter)
template <typename P>
auto answer(const std::vector<P>& from, const std::string& k) -> decltype(P().value) {
  for (const auto& p : from)
    if (p.name == k) return p.value;
  ADD_FAILURE() << "no parameter '" << k << "' in the answer";
  return {};
}
bool get_bool(const dynamic_reconfigure::Config& c, const std::string& k) { return answer(c.bools, k); }
int get_int(const dynamic_reconfigure::Config& c, const std::string& k) { return answer(c.ints, k); }
double get_double(const dynamic_reconfigure::Config& c, const std::string& k) { return answer(c.doubles, k); }
std::string get_str(const dynamic_reconfigure::Config& c, const std::string& k) { return answer(c.strs, k); }

// waits until the task's status shows `key` satisfying ok()
::testing::AssertionResult shows(Probe& p, const std::string& status_name, const std::string& key,
                                 const std::function<bool(const std::string&)>& ok, const std::string& what) {
  return rcfd_test::waited_for(
      p.mu, status_name + " to show " + what, [&] { return ok(p.value(status_name, key)); },
      [&] { return p.seen(status_name, key); }, 30.0);
}
auto starts_with(const std::string& prefix) {
  return [prefix](const std::string& v) { return v.rfind(prefix, 0) == 0; };
}
auto equals(const std::string& want) {
  return [want](const std::string& v) { return v == want; };
}

const char* const kPolicy = "policy: policy";
const char* const kInjector = "injector: faults";

}  // namespace

// repair off and on again while the injector's spikes are flagged: with repair off the policy acts
// on the values received (repaired == observed on every channel, flags still reported); with it
// on, flagged channels are repaired
TEST(Reconfigure, PolicyRepairSwitchesAtTheNextStateAndShowsInDiagnostics) {
  ros::NodeHandle nh;
  Probe p(nh);
  ASSERT_TRUE(shows(p, kPolicy, "repair", equals("true"), "repair true"));
  const auto f = reconfigure(
      "/injector",
      {{}, {}, {{"magnitude", 6.0}, {"rate", 0.3}}, {{"kind", "spike"}, {"channels", "thigh_joint/velocity"}}});
  EXPECT_EQ(get_str(f, "kind"), "spike");
  EXPECT_EQ(get_str(f, "channels"), "thigh_joint/velocity");

  auto off = reconfigure("/policy", {{{"repair", false}}, {}, {}, {}});
  const ros::Time off_at = ros::Time::now();
  EXPECT_FALSE(get_bool(off, "repair"));
  EXPECT_TRUE(
      shows(p, kPolicy, "last reconfiguration", starts_with("applied: repair true -> false"), "the change applied"));
  EXPECT_TRUE(shows(p, kPolicy, "repair", equals("false"), "repair false"));
  // the states after the change: acted on as received, whatever is flagged
  size_t after = 0, flagged = 0, changed = 0;
  ASSERT_TRUE(rcfd_test::waited_for(
      p.mu, "300 diagnoses of states after repair was turned off, 5 of them with a flagged channel",
      [&] {
        after = flagged = changed = 0;
        for (const auto& d : p.diagnoses) {
          if (d.header.stamp <= off_at) continue;
          ++after;
          for (const auto& c : d.channels) {
            flagged += c.corrupted;
            changed += c.repaired != c.observed;
          }
        }
        return after >= 300 && flagged >= 5;
      },
      [&] { return std::to_string(after) + " diagnoses, " + std::to_string(flagged) + " flagged channels"; }, 60.0));
  EXPECT_EQ(changed, 0u) << "channels acted on with a value other than the one received after repair was turned off";

  auto on = reconfigure("/policy", {{{"repair", true}}, {}, {}, {}});
  const ros::Time on_at = ros::Time::now();
  EXPECT_TRUE(get_bool(on, "repair"));
  size_t repaired = 0;
  EXPECT_TRUE(rcfd_test::waited_for(
      p.mu, "a flagged channel repaired (a value other than the one received) after repair was turned on",
      [&] {
        repaired = 0;
        for (const auto& d : p.diagnoses)
          if (d.header.stamp > on_at)
            for (const auto& c : d.channels) repaired += c.corrupted && c.repaired != c.observed;
        return repaired > 0;
      },
      [&] { return std::to_string(p.diagnoses.size()) + " diagnoses in all"; }, 60.0));
  EXPECT_TRUE(shows(p, kPolicy, "repair", equals("true"), "repair true"));
  reconfigure("/injector", {{}, {}, {}, {{"kind", "none"}}});
}

TEST(Reconfigure, PolicyRefusesWhatItCannotUseAndKeepsItsValues) {
  ros::NodeHandle nh;
  Probe p(nh);
  // more repaired channels than the model has
  auto r = reconfigure("/policy", {{}, {{"max_repaired", 50}}, {}, {}});
  EXPECT_EQ(get_int(r, "max_repaired"), 11) << "the refused value must not be in force";
  EXPECT_TRUE(shows(p, kPolicy, "last reconfiguration",
                    equals("refused: max_repaired 50: the model has 11 observation channels"), "the refusal"));
  EXPECT_TRUE(shows(p, kPolicy, "max repaired", equals("11"), "max repaired 11"));
  // all or nothing: a good value beside a refused one is not applied either
  r = reconfigure("/policy", {{}, {{"max_repaired", 50}}, {{"input_timeout", 2.0}}, {}});
  EXPECT_DOUBLE_EQ(get_double(r, "input_timeout"), 0.5);
  // alone it is; here through the command-line tool users have (dynparam)
  const auto cli = rcfd_test::run_command("rosrun dynamic_reconfigure dynparam set /policy input_timeout 2.0 2>&1");
  EXPECT_EQ(cli.status, 0) << cli.out;
  EXPECT_TRUE(shows(p, kPolicy, "input timeout (s)", equals("2"), "input timeout 2 s"));
  EXPECT_TRUE(shows(p, kPolicy, "last reconfiguration", equals("applied: input_timeout 0.500000 -> 2.000000"),
                    "the change applied"));
  reconfigure("/policy", {{}, {}, {{"input_timeout", 0.5}}, {}});
  // a bundle that does not repair has no repair settings
  r = reconfigure("/plain/policy", {{{"repair", false}}, {}, {}, {}});
  EXPECT_TRUE(get_bool(r, "repair"));
  EXPECT_TRUE(shows(p, "plain/policy: policy", "last reconfiguration",
                    starts_with("refused: repair: the test bundle does not diagnose or repair"), "the refusal"));
}

TEST(Reconfigure, FaultInjectorChangesItsFaultAtTheNextMessageAndRefusesBadOnes) {
  ros::NodeHandle nh;
  Probe p(nh);
  auto r = reconfigure("/injector", {{},
                                     {},
                                     {{"magnitude", 2.0}, {"rate", 1.0}},
                                     {{"kind", "bias"}, {"channels", "thigh_joint/position, foot_joint/velocity"}}});
  const ros::Time at = ros::Time::now();
  EXPECT_EQ(get_str(r, "kind"), "bias");
  EXPECT_EQ(get_str(r, "channels"), "thigh_joint/position,foot_joint/velocity");
  size_t records = 0, wrong = 0;
  EXPECT_TRUE(rcfd_test::waited_for(
      p.mu, "100 fault records of states after the change",
      [&] {
        records = wrong = 0;
        for (const auto& f : p.faults) {
          if (f.header.stamp <= at) continue;
          ++records;
          wrong += !(f.kind == "bias" && f.magnitude == 2.0f &&
                     f.channels == std::vector<std::string>{"thigh_joint/position", "foot_joint/velocity"});
        }
        return records >= 100;
      },
      [&] { return std::to_string(records) + " records"; }, 60.0));
  EXPECT_EQ(wrong, 0u) << "fault records after the change that are not the new bias";
  EXPECT_TRUE(shows(p, kInjector, "kind", equals("bias"), "kind bias"));
  EXPECT_TRUE(shows(p, kInjector, "channels", equals("thigh_joint/position,foot_joint/velocity"), "the channels"));

  struct Bad {
    Change change;
    std::string reason;
  };
  const std::vector<Bad> bad = {
      {{{}, {}, {}, {{"channels", "knee_joint/position"}}},
       "refused: ~channels: no joint 'knee_joint' in the joint_states received (rootx, rootz, rooty, thigh_joint, "
       "leg_joint, foot_joint)"},
      {{{}, {}, {}, {{"channels", "thigh_joint/angle"}}},
       "refused: ~channels: 'thigh_joint/angle' is not <joint>/position or <joint>/velocity"},
      {{{}, {}, {{"magnitude", 1.5}}, {{"kind", "delay"}}},
       "refused: ~magnitude of a delay is a whole number of messages >= 1"},
  };
  for (const auto& b : bad) {
    r = reconfigure("/injector", b.change);
    EXPECT_EQ(get_str(r, "kind"), "bias") << b.reason;
    EXPECT_EQ(get_str(r, "channels"), "thigh_joint/position,foot_joint/velocity") << b.reason;
    EXPECT_DOUBLE_EQ(get_double(r, "magnitude"), 2.0) << b.reason;
    EXPECT_TRUE(shows(p, kInjector, "last reconfiguration", equals(b.reason), "the refusal"));
  }
  reconfigure("/injector", {{}, {}, {}, {{"kind", "none"}}});
  EXPECT_TRUE(shows(p, kInjector, "kind", equals("none"), "kind none"));
}

// realtime: twice the real-time factor, twice the states a wall second; lockstep has none to set
TEST(Reconfigure, SimulatorRealTimeFactorChangesTheRateAndLockstepRefusesIt) {
  ros::NodeHandle nh;
  Probe p(nh);
  // JointStates a wall second over the `seconds` from now
  auto rate = [&](double seconds) {
    size_t before = 0;
    {
      std::lock_guard<std::mutex> l(p.mu);
      before = p.states.size();
    }
    const ros::WallTime t0 = ros::WallTime::now();
    ros::WallDuration(seconds).sleep();
    std::lock_guard<std::mutex> l(p.mu);
    return static_cast<double>(p.states.size() - before) / (ros::WallTime::now() - t0).toSec();
  };
  ASSERT_TRUE(rcfd_test::waited_for(
      p.mu, "joint_states from the realtime simulator", [&] { return p.states.size() > 50; },
      [&] { return std::to_string(p.states.size()) + " states"; }, 30.0));
  const double r1 = rate(3.0);
  auto r = reconfigure("/sim", {{}, {}, {{"real_time_factor", 2.0}}, {}});
  EXPECT_DOUBLE_EQ(get_double(r, "real_time_factor"), 2.0);
  const double r2 = rate(3.0);
  std::printf("[reconfigure] joint_states at %.1f Hz with real_time_factor 1, %.1f Hz with 2\n", r1, r2);
  EXPECT_NEAR(r2 / r1, 2.0, 0.3) << r1 << " Hz, then " << r2 << " Hz";
  EXPECT_TRUE(shows(p, "sim: simulation", "real-time factor set", equals("2"), "real-time factor set 2"));
  reconfigure("/sim", {{}, {}, {{"real_time_factor", 1.0}}, {}});

  r = reconfigure("/lockstep/sim", {{}, {}, {{"real_time_factor", 2.0}}, {}});
  EXPECT_DOUBLE_EQ(get_double(r, "real_time_factor"), 1.0);
  EXPECT_TRUE(shows(p, "lockstep/sim: simulation", "last reconfiguration",
                    equals("refused: real_time_factor applies in realtime mode; this sim_node runs in lockstep mode "
                           "(a step per command)"),
                    "the refusal"));
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_reconfigure");
  ros::AsyncSpinner spinner(2);
  spinner.start();
  return RUN_ALL_TESTS();
}
