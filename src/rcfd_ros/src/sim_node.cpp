// rcfd_ros: sim_node.
#include "rcfd_ros/sim_node.h"

#include <mujoco/mujoco.h>
#include <rcfd_msgs/EpisodeStats.h>
#include <rcfd_msgs/StepReward.h>
#include <rcfd_msgs/Transition.h>
#include <ros/callback_queue_interface.h>
#include <rosgraph_msgs/Clock.h>
#include <sensor_msgs/JointState.h>

#include <algorithm>
#include <cmath>

namespace rcfd_ros {

SimParams SimParams::load(ros::NodeHandle& pnh, ros::NodeHandle& nh) {
  SimParams p;
  pnh.param("robot", p.robot, p.robot);
  int seed = 0;
  pnh.param("seed", seed, 0);
  if (seed < 0) throw std::invalid_argument("~seed must be >= 0, got " + std::to_string(seed));
  p.seed = static_cast<uint64_t>(seed);
  pnh.param("mode", p.mode, p.mode);
  if (p.mode != "lockstep" && p.mode != "realtime")
    throw std::invalid_argument("~mode must be lockstep or realtime, got '" + p.mode + "'");
  pnh.param("real_time_factor", p.real_time_factor, p.real_time_factor);
  if (!(p.real_time_factor > 0)) throw std::invalid_argument("~real_time_factor must be > 0");
  pnh.param("republish_period", p.republish_period, p.republish_period);
  pnh.param("start_paused", p.start_paused, p.start_paused);
  pnh.param("publish_tf", p.publish_tf, p.publish_tf);
  pnh.param("odom_frame", p.odom_frame, p.odom_frame);
  pnh.param("base_frame", p.base_frame, p.base_frame);
  if (p.publish_tf && p.odom_frame.empty()) throw std::invalid_argument("~odom_frame must not be empty");
  if (!ros::param::has("/use_sim_time"))
    throw std::invalid_argument(
        "/use_sim_time must be set explicitly (true: sim_node drives /clock; false: wall time)");
  ros::param::get("/use_sim_time", p.use_sim_time);
  pnh.param("clock_every", p.clock_every, p.clock_every);
  if (p.clock_every < 1) throw std::invalid_argument("~clock_every must be >= 1, got " + std::to_string(p.clock_every));
  (void)nh;
  return p;
}

SimNode::SimNode(ros::NodeHandle nh, ros::NodeHandle pnh, ros::CallbackQueueInterface* command_queue)
    : nh_(nh), pnh_(pnh), diag_(nh, pnh, pnh.getNamespace()) {  // named after this node, also in a manager
  p_ = SimParams::load(pnh_, nh_);
  env_ = std::make_unique<rcfd::MujocoEnv>(p_.robot);
  map_.emplace(*env_);
  if (p_.publish_tf) {
    const mjModel* m = env_->model();
    if (p_.base_frame.empty()) p_.base_frame = mj_id2name(m, mjOBJ_BODY, env_->root_body());
    if (p_.base_frame == p_.odom_frame)
      throw std::invalid_argument("~base_frame and ~odom_frame are both '" + p_.odom_frame + "'");
    tf_.emplace();
  }
  // outgoing queues far deeper than a realtime catch-up burst (kMaxCatchUp states at once) and
  // than what a lockstep loop publishes in a tenth of a second: a subscriber that the machine's
  // load holds back for a moment (a recorder, a monitor) loses none of them
  js_pub_ = nh_.advertise<sensor_msgs::JointState>("joint_states", 1000);
  tr_pub_ = nh_.advertise<rcfd_msgs::Transition>("rcfd/transitions", 1000);
  ep_pub_ = nh_.advertise<rcfd_msgs::EpisodeStats>("rcfd/episode", 10, /*latch=*/true);
  rew_pub_ = nh_.advertise<rcfd_msgs::StepReward>("rcfd/reward", 1000);
  if (p_.use_sim_time) clock_pub_ = nh_.advertise<rosgraph_msgs::Clock>("/clock", 100);
  {
    ros::SubscribeOptions so = ros::SubscribeOptions::create<std_msgs::Float64MultiArray>(
        "rcfd/command", 10, [this](const std_msgs::Float64MultiArray::ConstPtr& m) { on_command(m); },
        ros::VoidConstPtr(), p_.mode == "lockstep" ? command_queue : nullptr);
    so.transport_hints = ros::TransportHints().tcpNoDelay();
    cmd_sub_ = nh_.subscribe(so);
  }
  reset_srv_ = pnh_.advertiseService("reset", &SimNode::on_reset, this);
  pause_srv_ = pnh_.advertiseService("pause", &SimNode::on_pause, this);
  diag_.setHardwareID("mujoco/" + env_->name());
  diag_.add("simulation", this, &SimNode::diagnose);
  action_ = rcfd::VecD::Zero(env_->act_dim());
  next_.resize(env_->obs_dim());
  // simulated time starts at 1 s (ROS time zero means "unset")
  sim_time_ = ros::Time(1.0);
  started_ = ros::WallTime::now();
  seeds_.seed(p_.seed);
  paused_ = p_.start_paused;
  {
    std::unique_lock<std::mutex> lock(mu_);
    new_episode(seeds_.next());
    send(lock);
  }
  // live parameters: the server starts from the value loaded and calls on_reconfigure once,
  // which changes nothing
  reconfigure_ = std::make_unique<dynamic_reconfigure::Server<SimConfig>>(pnh_);
  reconfigure_->setCallback([this](SimConfig& c, uint32_t level) { on_reconfigure(c, level); });
  ROS_INFO("sim_node: %s, %s mode, seed %llu, dt %.3f s, use_sim_time %s", env_->name().c_str(), p_.mode.c_str(),
           static_cast<unsigned long long>(p_.seed), env_->dt(), p_.use_sim_time ? "true" : "false");
}

void SimNode::start() {
  if (p_.mode == "realtime") {
    // simulated time follows the wall clock: a timer that fires late (a loaded machine) steps
    // every control period that is due, up to kMaxCatchUp at once; beyond that the simulator
    // falls behind and counts the periods it skipped
    rt_period_ = env_->dt() / p_.real_time_factor;
    rt_base_ = ros::WallTime::now();
    rt_steps_ = 0;
    timer_ = nh_.createWallTimer(ros::WallDuration(rt_period_), [this](const ros::WallTimerEvent&) {
      {
        std::unique_lock<std::mutex> lock(mu_);
        const ros::WallTime now = ros::WallTime::now();
        if (paused_) {  // paused time is not owed
          rt_base_ = now;
          rt_steps_ = 0;
          return;
        }
        const auto due = static_cast<uint64_t>(std::floor((now - rt_base_).toSec() / rt_period_));
        if (due <= rt_steps_) return;
        uint64_t todo = due - rt_steps_;
        if (todo > kMaxCatchUp) {
          skipped_ += todo - kMaxCatchUp;
          rt_steps_ += todo - kMaxCatchUp;
          todo = kMaxCatchUp;
        }
        for (uint64_t k = 0; k < todo; ++k) {
          realtime_period();
          ++rt_steps_;
        }
        send(lock);
      }
      diag_.update();  // without mu_: diagnose() takes it
    });
  } else {
    // lockstep: resend the state when nobody answered (a policy that joined late)
    timer_ = nh_.createWallTimer(ros::WallDuration(p_.republish_period), [this](const ros::WallTimerEvent&) {
      {
        std::unique_lock<std::mutex> lock(mu_);
        if (!paused_ && (ros::WallTime::now() - last_publish_).toSec() >= p_.republish_period) publish_state(false);
        send(lock);
      }
      diag_.update();
    });
  }
}

void SimNode::realtime_period() {
  if (!have_command_) {  // no fresh command for this control period: hold the last one
    ++late_;
    if (++gap_ == gap_report_periods()) {
      ++gaps_;
      ROS_WARN("sim_node: no command for %.2f s; holding the last one", gap_ * env_->dt());
    }
    longest_gap_ = std::max(longest_gap_, gap_);
  } else if (gap_ > 0) {
    if (gap_ >= gap_report_periods())
      ROS_WARN("sim_node: commands resumed after a %.2f s gap (%llu control periods on the last command)",
               gap_ * env_->dt(), static_cast<unsigned long long>(gap_));
    gap_ = 0;
  }
  have_command_ = false;
  step_once(action_);
}

// a gap worth a warning and a count: a quarter of a second of simulated time (a policy that
// stopped or restarted, not one late answer)
uint64_t SimNode::gap_report_periods() const {
  return std::max<uint64_t>(2, static_cast<uint64_t>(std::ceil(0.25 / env_->dt())));
}

void SimNode::new_episode(uint64_t seed) {
  // a reset takes one control period of simulated time: every JointState has a new stamp
  if (steps_total_ > 0 || episode_ > 0) sim_time_ += ros::Duration(env_->dt());
  episode_seed_ = seed;
  obs_ = env_->reset(seed);
  step_ = 0;
  clock_wait_ = p_.clock_every - 1;  // the reset state ticks whatever the count
  episode_return_ = 0;
  publish_state();
}

void SimNode::publish_state(bool fresh) {
  // a republished state keeps its stamp: stamps identify states (recorders drop the repeats)
  if (fresh || stamp_.isZero()) stamp_ = p_.use_sim_time ? sim_time_ : ros::Time::now();
  sensor_msgs::JointState js = map_->state(*env_, action_);  // effort: the torque gear * action applied
  js.header.stamp = stamp_;
  // as a shared message: a subscriber in the same process (a nodelet manager) gets it without
  // serialisation, in the sending thread
  out_.add(js_pub_, boost::make_shared<sensor_msgs::JointState>(std::move(js)));
  // the clock ticks every clock_every fresh states, at a reset and with every republished state
  // (nothing else is moving then); the states' stamps carry the time of every step
  if (p_.use_sim_time && (!fresh || ++clock_wait_ >= p_.clock_every)) tick_clock();
  last_publish_ = ros::WallTime::now();
  if (tf_ && fresh) publish_base(stamp_);
}

void SimNode::tick_clock() {
  clock_wait_ = 0;
  auto c = boost::make_shared<rosgraph_msgs::Clock>();
  c->clock = sim_time_;
  out_.add(clock_pub_, c);
}

geometry_msgs::TransformStamped body_transform(const mjData* d, int body, const ros::Time& stamp,
                                               const std::string& parent_frame, const std::string& child_frame) {
  const mjtNum* p = d->xpos + 3 * body;
  const mjtNum* q = d->xquat + 4 * body;
  geometry_msgs::TransformStamped t;
  t.header.stamp = stamp;
  t.header.frame_id = parent_frame;
  t.child_frame_id = child_frame;
  t.transform.translation.x = p[0];
  t.transform.translation.y = p[1];
  t.transform.translation.z = p[2];
  t.transform.rotation.w = q[0];
  t.transform.rotation.x = q[1];
  t.transform.rotation.y = q[2];
  t.transform.rotation.z = q[3];
  return t;
}

void SimNode::publish_base(const ros::Time& stamp) {
  mj_kinematics(env_->model(), env_->data());  // the poses of the state just set, not of the step's start
  out_.add([this, t = body_transform(env_->data(), env_->root_body(), stamp, p_.odom_frame, p_.base_frame)] {
    tf_->sendTransform(t);
  });
}

void SimNode::on_command(const std_msgs::Float64MultiArray::ConstPtr& msg) {
  std::unique_lock<std::mutex> lock(mu_);
  ++commands_;
  const int ad = env_->act_dim();
  bool ok = static_cast<int>(msg->data.size()) == ad;
  for (double x : msg->data) ok = ok && std::isfinite(x);
  if (!ok) {
    ++rejected_;
    ROS_WARN_THROTTLE(
        1.0, "sim_node: rejected command with %zu values (expected %d finite values); holding the previous one",
        msg->data.size(), ad);
    return;
  }
  rcfd::VecD a(ad);
  for (int i = 0; i < ad; ++i) a(i) = msg->data[static_cast<size_t>(i)];
  if (p_.mode != "lockstep" || paused_) {  // realtime: the next control period acts on it
    action_ = a;
    have_command_ = true;
    return;
  }
  // lockstep: stepped on at once, or after the messages being sent (this command may be the
  // answer to one of them, delivered in this thread: see outbox.h)
  pending_.push_back(std::move(a));
  send(lock);
}

void SimNode::lockstep_command(const rcfd::VecD& action) {
  if (pending_reset_) {
    // the answer to the terminal state: start the next episode instead of stepping
    pending_reset_ = false;
    ++episode_;
    new_episode(seeds_.next());
    return;
  }
  action_ = action;
  have_command_ = true;
  step_once(action_);
}

class SimNode::Continuation : public ros::CallbackInterface {
 public:
  explicit Continuation(SimNode* node) : node_(node) {}
  CallResult call() override {
    std::unique_lock<std::mutex> lock(node_->mu_);
    node_->continuation_queued_ = false;
    node_->send(lock);
    return Success;
  }

 private:
  SimNode* node_;
};

SimNode::~SimNode() {
  // no command and no timer starts a send any more, and no send queues a continuation (it finds
  // one queued); one still queued must not run on a destroyed node (removeByID waits for a
  // running one)
  cmd_sub_.shutdown();
  timer_.stop();
  {
    std::lock_guard<std::mutex> lock(mu_);
    continuation_queued_ = true;
  }
  nh_.getCallbackQueue()->removeByID(reinterpret_cast<uint64_t>(this));
}

void SimNode::send(std::unique_lock<std::mutex>& lock) {
  int steps = 0;
  out_.send(lock, [this, &steps] {
    if (pending_.empty()) return false;
    if (++steps > kStepsPerTurn) {  // this thread's turn is over: a continuation steps on the rest
      if (!continuation_queued_) {
        if (!continuation_) continuation_ = boost::make_shared<Continuation>(this);
        continuation_queued_ = true;
        nh_.getCallbackQueue()->addCallback(continuation_, reinterpret_cast<uint64_t>(this));
      }
      return false;
    }
    if (paused_) {  // paused while they waited: the last one is held, none is stepped on
      action_ = pending_.back();
      have_command_ = true;
      pending_.clear();
      return false;
    }
    const rcfd::VecD a = std::move(pending_.front());
    pending_.pop_front();
    lockstep_command(a);
    return true;
  });
}

void SimNode::step_once(const rcfd::VecD& action) {
  const rcfd::StepResult r = env_->step(action, next_);
  ++steps_total_;
  sim_time_ += ros::Duration(env_->dt());
  const bool done = r.terminated || r.truncated;
  // s' first: in lockstep the policy's answer is the loop's critical path, the records are not
  publish_state();
  rcfd_msgs::Transition t;
  t.header.stamp = stamp_;  // s' and everything about this step
  t.episode = episode_;
  t.step = step_;
  t.observation.assign(obs_.data(), obs_.data() + obs_.size());
  t.action.reserve(static_cast<size_t>(action.size()));
  for (int i = 0; i < action.size(); ++i) t.action.push_back(static_cast<float>(std::clamp(action(i), -1.0, 1.0)));
  t.reward = static_cast<float>(r.reward);
  t.next_observation.assign(next_.data(), next_.data() + next_.size());
  t.terminal = r.terminated;
  t.timeout = r.truncated;
  out_.add(tr_pub_, boost::make_shared<rcfd_msgs::Transition>(std::move(t)));
  rcfd_msgs::StepReward rew;
  rew.header.stamp = stamp_;
  rew.episode = episode_;
  rew.step = step_;
  rew.reward = r.reward;
  rew.terminal = r.terminated;
  rew.timeout = r.truncated;
  out_.add(rew_pub_, boost::make_shared<rcfd_msgs::StepReward>(rew));
  episode_return_ += r.reward;
  ++step_;
  obs_ = next_;
  if (!done) return;
  rcfd_msgs::EpisodeStats es;
  es.header.stamp = stamp_;
  es.episode = episode_;
  es.return_value = episode_return_;
  es.length = step_;
  es.normalized_score = env_->normalized_score(episode_return_);
  es.terminated = r.terminated;
  es.truncated = r.truncated;
  out_.add(ep_pub_, boost::make_shared<rcfd_msgs::EpisodeStats>(es));
  ROS_INFO("sim_node: episode %u: return %.1f, %u steps, normalised %.1f", episode_, episode_return_, step_,
           es.normalized_score);
  if (p_.mode == "lockstep") {
    pending_reset_ = true;  // reset when the answer to the terminal state arrives
  } else {
    ++episode_;
    new_episode(seeds_.next());
  }
}

bool SimNode::on_reset(rcfd_msgs::Reset::Request& req, rcfd_msgs::Reset::Response& res) {
  std::unique_lock<std::mutex> lock(mu_);
  pending_reset_ = false;
  pending_.clear();  // answers to states of the episode that ends here
  ++episode_;
  new_episode(req.seed);
  send(lock);
  res.success = true;
  res.message = "episode " + std::to_string(episode_) + " started with seed " + std::to_string(req.seed);
  return true;
}

bool SimNode::on_pause(std_srvs::SetBool::Request& req, std_srvs::SetBool::Response& res) {
  std::unique_lock<std::mutex> lock(mu_);
  paused_ = req.data;
  res.success = true;
  res.message = paused_ ? "paused" : "running";
  if (!paused_) publish_state(false);
  // a pause holds the clock where the last state is: a tick if that state had none
  if (paused_ && p_.use_sim_time && clock_wait_ > 0) tick_clock();
  send(lock);
  return true;
}

void SimNode::on_reconfigure(SimConfig& c, uint32_t) {
  std::unique_lock<std::mutex> lock(mu_);
  if (c.real_time_factor == p_.real_time_factor) return;  // the first call (the value loaded) or nothing new
  if (p_.mode != "realtime") {
    last_reconfiguration_ = "refused: real_time_factor applies in realtime mode; this sim_node runs in " + p_.mode +
                            " mode (a step per command)";
    c.real_time_factor = p_.real_time_factor;
    ROS_WARN("sim_node: reconfiguration %s", last_reconfiguration_.c_str());
  } else {
    last_reconfiguration_ = "applied: real_time_factor " + std::to_string(p_.real_time_factor) + " -> " +
                            std::to_string(c.real_time_factor);
    p_.real_time_factor = c.real_time_factor;
    // the new rate from now on: no periods owed from before the change
    rt_period_ = env_->dt() / p_.real_time_factor;
    rt_base_ = ros::WallTime::now();
    rt_steps_ = 0;
    if (timer_.isValid()) timer_.setPeriod(ros::WallDuration(rt_period_));
    ROS_INFO("sim_node: reconfigured: %s", last_reconfiguration_.c_str() + 9);
  }
  lock.unlock();
  diag_.force_update();  // without mu_: diagnose() takes it
}

void SimNode::diagnose(diagnostic_updater::DiagnosticStatusWrapper& stat) {
  std::lock_guard<std::mutex> lock(mu_);
  const double wall = (ros::WallTime::now() - started_).toSec();
  const double rtf = wall > 0 ? steps_total_ * env_->dt() / wall : 0;
  stat.summary(
      rejected_ > 0 || late_ > 0 ? diagnostic_msgs::DiagnosticStatus::WARN : diagnostic_msgs::DiagnosticStatus::OK,
      paused_ ? "paused" : "running");
  stat.add("robot", env_->name());
  stat.add("mode", p_.mode);
  stat.add("real-time factor", rtf);
  if (p_.mode == "realtime") stat.add("real-time factor set", p_.real_time_factor);
  stat.add("last reconfiguration", last_reconfiguration_);
  stat.add("command rate (Hz)", wall > 0 ? commands_ / wall : 0.0);
  stat.add("rejected commands", rejected_);
  stat.add("late or missing commands", late_);
  if (p_.mode == "realtime") {
    stat.add("command gaps", gaps_);
    stat.add("longest command gap (s)", longest_gap_ * env_->dt());
    stat.add("current command gap (s)", gap_ * env_->dt());
    stat.add("skipped control periods", skipped_);
  }
  stat.add("episode", episode_);
  stat.add("mujoco warnings", env_->warning_count());
}

}  // namespace rcfd_ros
