// rcfd_ros: sim_node, the MuJoCo robot behind ROS topics (a thin wrapper of rcfd::MujocoEnv).
//
// Publishes joint_states (sensor_msgs/JointState: every MJCF joint, position/velocity/effort),
// rcfd/transitions, rcfd/reward (rcfd_msgs/StepReward, stamped like the JointState of its s'), rcfd/episode and, with
// /use_sim_time, /clock (one tick per control step, or per ~clock_every steps and at every reset, republish and pause;
// never backwards, across resets too). At an episode end the terminal state is published first; in lockstep mode the
// answer to it is discarded and the reset state follows, so every command acts on the state it was computed from. Per
// step the JointState of s' goes out first (the policy's answer is the lockstep loop's critical path), then /clock,
// then the transition and reward records; consumers align topics by header stamp, never by arrival order. Publishes
// /tf: the floating base (~odom_frame -> the root body, e.g. odom -> torso) at every new state, for
// robot_state_publisher's tree of the rest (docs/ros.md#the-robot-in-rviz). Subscribes rcfd/command
// (std_msgs/Float64MultiArray, one value per actuator, ros_control JointGroupEffortController layout). Services ~reset
// (rcfd_msgs/Reset) and ~pause (std_srvs/SetBool). Modes: lockstep (publish the state, wait for the command, step: as
// fast as the policy answers, deterministic) and realtime (step at the control rate times the real-time factor, holding
// the last command and counting late or missing ones). Live parameter (dynamic_reconfigure, cfg/Sim.cfg):
// ~real_time_factor in realtime mode, from the next control period on; a change in lockstep mode is refused with a
// reason.
#pragma once

#include <diagnostic_updater/diagnostic_updater.h>
#include <dynamic_reconfigure/server.h>
#include <geometry_msgs/TransformStamped.h>
#include <rcfd_core/env/env.h>
#include <rcfd_msgs/Reset.h>
#include <rcfd_ros/SimConfig.h>
#include <ros/ros.h>
#include <std_msgs/Float64MultiArray.h>
#include <std_srvs/SetBool.h>
#include <tf2_ros/transform_broadcaster.h>

#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "rcfd_ros/joint_state_map.h"
#include "rcfd_ros/outbox.h"

namespace rcfd_ros {

struct SimParams {
  std::string robot = "hopper";
  uint64_t seed = 0;
  std::string mode = "lockstep";  // lockstep | realtime
  double real_time_factor = 1.0;  // realtime: simulated seconds per wall second
  double republish_period = 0.5;  // lockstep: wall seconds before the state is sent again unanswered
  bool start_paused = false;      // as after ~pause true: nothing steps until ~pause false
  bool use_sim_time = false;      // from /use_sim_time, which must be set explicitly
  int clock_every = 1;     // /use_sim_time: a /clock tick per this many steps (and at resets, republishes, pauses)
  bool publish_tf = true;  // the floating base on /tf: odom_frame -> base_frame, per fresh state
  std::string odom_frame = "odom";
  std::string base_frame;  // empty: the name of the model's root body (the URDF's root link)
  /// reads ~ parameters and /use_sim_time; throws std::invalid_argument naming the bad one
  static SimParams load(ros::NodeHandle& pnh, ros::NodeHandle& nh);
};

/// The pose of MuJoCo body `body` (xpos, xquat of `d`: call mj_kinematics first) as the transform
/// parent_frame -> child_frame at `stamp`.
geometry_msgs::TransformStamped body_transform(const mjData_* d, int body, const ros::Time& stamp,
                                               const std::string& parent_frame, const std::string& child_frame);

class SimNode {
 public:
  /// command_queue: where the rcfd/command callback runs in lockstep mode (nullptr: nh's queue).
  /// Both the plain node and the nodelet pass an InlineCallbackQueue: the step runs in the thread
  /// that delivers the command (roscpp's network thread; in a nodelet manager the thread that
  /// published it, which is sim_node's own while it sends the state, see outbox.h).
  SimNode(ros::NodeHandle nh, ros::NodeHandle pnh, ros::CallbackQueueInterface* command_queue = nullptr);
  ~SimNode();
  SimNode(const SimNode&) = delete;
  SimNode& operator=(const SimNode&) = delete;
  /// realtime mode steps from a timer; lockstep steps in the command callback
  void start();

 private:
  void on_command(const std_msgs::Float64MultiArray::ConstPtr& msg);
  /// lockstep: the answer to the state last published (mu_ held): a step, or the next episode
  /// after a terminal state
  void lockstep_command(const rcfd::VecD& action);
  /// sends out_ with mu_ released; in lockstep, steps on the commands that arrived meanwhile
  void send(std::unique_lock<std::mutex>& lock);
  bool on_reset(rcfd_msgs::Reset::Request& req, rcfd_msgs::Reset::Response& res);
  bool on_pause(std_srvs::SetBool::Request& req, std_srvs::SetBool::Response& res);
  void step_once(const rcfd::VecD& action);
  /// fresh: a new state (new stamp); false: the same state again (same stamp)
  void publish_state(bool fresh = true);
  void tick_clock();  // /clock at sim_time_ (under mu_, sent by send())
  /// odom_frame -> base_frame from MuJoCo's pose of the root body at the state stamped `stamp`
  void publish_base(const ros::Time& stamp);
  void new_episode(uint64_t seed);
  void diagnose(diagnostic_updater::DiagnosticStatusWrapper& stat);
  void on_reconfigure(SimConfig& c, uint32_t level);

  ros::NodeHandle nh_, pnh_;
  SimParams p_;
  std::unique_ptr<rcfd::MujocoEnv> env_;
  std::optional<JointStateMap> map_;  // the robot's JointState
  ros::Publisher js_pub_, tr_pub_, ep_pub_, clock_pub_, rew_pub_;
  ros::Subscriber cmd_sub_;
  std::optional<tf2_ros::TransformBroadcaster> tf_;
  ros::ServiceServer reset_srv_, pause_srv_;
  ros::WallTimer timer_;
  diagnostic_updater::Updater diag_;
  std::mutex mu_;
  // every publication goes through out_ and leaves with mu_ released (outbox.h); lockstep commands
  // that arrive while it is sent (in a nodelet manager: the policy's answer, in this same thread)
  // wait in pending_ and are stepped on by the sending call
  Outbox out_;
  std::deque<rcfd::VecD> pending_;
  // a lockstep loop in one process never returns to its queue by itself (each step's answer comes
  // back inside the step's send): after kStepsPerTurn steps in one send the rest waits for a
  // continuation on nh_'s queue, so that queue's other callbacks (~pause, ~reset, timers) run
  static constexpr int kStepsPerTurn = 32;
  class Continuation;
  boost::shared_ptr<Continuation> continuation_;
  bool continuation_queued_ = false;
  rcfd::VecD obs_, next_, action_;
  ros::Time sim_time_;
  int clock_wait_ = 0;  // fresh states since the last /clock tick
  ros::Time stamp_;     // of the JointState last published
  rcfd::Rng seeds_;     // episode reset seeds: the sequence rcfd::evaluate draws (`rcfd eval --seed`)
  uint32_t episode_ = 0, step_ = 0;
  uint64_t episode_seed_ = 0;
  double episode_return_ = 0;
  bool paused_ = false, have_command_ = false;
  bool pending_reset_ = false;  // lockstep: the terminal state was published; its answer is discarded
  uint64_t commands_ = 0, rejected_ = 0, late_ = 0, steps_total_ = 0;
  // realtime: control periods in a row without a fresh command (the gap now), the longest such
  // run, and how many runs of at least gap_report_periods() there were (a policy that stopped)
  uint64_t gap_ = 0, longest_gap_ = 0, gaps_ = 0;
  uint64_t gap_report_periods() const;
  // realtime: one control period (the last command, held when none came) and the wall-clock
  // schedule: periods stepped since rt_base_, periods skipped past the catch-up bound
  void realtime_period();
  static constexpr uint64_t kMaxCatchUp = 25;
  ros::WallTime rt_base_;
  double rt_period_ = 0;  // wall seconds per control period: dt / real_time_factor
  uint64_t rt_steps_ = 0, skipped_ = 0;
  ros::WallTime last_publish_, started_;
  std::string last_reconfiguration_ = "none";
  // last: destroyed first, so no reconfiguration runs while the members it changes go
  std::unique_ptr<dynamic_reconfigure::Server<SimConfig>> reconfigure_;
};

}  // namespace rcfd_ros
