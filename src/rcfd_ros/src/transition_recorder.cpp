// rcfd_ros: transition_recorder.
#include "rcfd_ros/transition_recorder.h"

#include "rcfd_ros/bag_io.h"

namespace rcfd_ros {

namespace {
constexpr uint32_t kQueue = 100000;  // per subscription
}  // namespace

TransitionRecorder::TransitionRecorder(ros::NodeHandle nh, ros::NodeHandle pnh) : nh_(nh), pnh_(pnh) {
  pnh_.param("robot", robot_, robot_);
  if (!pnh_.getParam("output", output_) || output_.empty())
    throw std::invalid_argument("~output is required: the transition bag to write");
  pnh_.param("compression", compression_, compression_);
  if (compression_ != "none" && compression_ != "lz4" && compression_ != "bz2")
    throw std::invalid_argument("~compression must be none, lz4 or bz2, got '" + compression_ + "'");
  as_ = std::make_unique<TransitionAssembler>(robot_);  // throws for an unknown robot
  // deep queues: a bag replayed faster than real time to a recorder that the machine's load holds
  // back for seconds must not drop messages (a JointState is about half a kilobyte)
  js_sub_ =
      nh_.subscribe("joint_states", kQueue, &TransitionRecorder::on_state, this, ros::TransportHints().tcpNoDelay());
  rew_sub_ =
      nh_.subscribe("rcfd/reward", kQueue, &TransitionRecorder::on_reward, this, ros::TransportHints().tcpNoDelay());
  save_srv_ = pnh_.advertiseService("save", &TransitionRecorder::on_save, this);
  diag_.setHardwareID("recorder/" + robot_);
  diag_.add("recorder", this, &TransitionRecorder::diagnose);
  diag_timer_ = nh_.createWallTimer(ros::WallDuration(1.0), [this](const ros::WallTimerEvent&) { diag_.update(); });
  ROS_INFO("transition_recorder: %s, joint_states + rcfd/reward -> %s", robot_.c_str(), output_.c_str());
}

void TransitionRecorder::on_state(const sensor_msgs::JointState::ConstPtr& m) {
  std::lock_guard<std::mutex> lock(mu_);
  as_->add_state(*m);
}

void TransitionRecorder::on_reward(const rcfd_msgs::StepReward::ConstPtr& m) {
  std::lock_guard<std::mutex> lock(mu_);
  as_->add_reward(*m);
}

std::string TransitionRecorder::save(bool final) {
  std::lock_guard<std::mutex> lock(mu_);
  if (final) as_->finish();
  rcfd::Dataset d = as_->take();
  const AssemblerStats& s = as_->stats();
  if (d.size() == 0)
    return "no transitions assembled yet (" + std::to_string(s.states) + " states, " + std::to_string(s.rewards) +
           " rewards received); nothing written";
  d.info.producer = "transition_recorder " + robot_ + " (" + std::to_string(s.transitions) + " transitions, " +
                    std::to_string(s.skipped_steps) + " steps skipped, " + std::to_string(s.duplicate_states) +
                    " republished states)";
  write_transition_bag(output_, d, as_->dt(), compression_);
  saved_ = static_cast<uint64_t>(d.size());
  return std::to_string(d.size()) + " transitions in " + std::to_string(d.num_episodes()) + " episodes -> " + output_ +
         " (" + std::to_string(s.skipped_steps) + " steps skipped)";
}

bool TransitionRecorder::on_save(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& res) {
  try {
    res.message = save(false);
    res.success = saved_ > 0;
  } catch (const std::exception& e) {
    res.success = false;
    res.message = e.what();
  }
  ROS_INFO("transition_recorder: %s", res.message.c_str());
  return true;
}

void TransitionRecorder::diagnose(diagnostic_updater::DiagnosticStatusWrapper& stat) {
  std::lock_guard<std::mutex> lock(mu_);
  const AssemblerStats& s = as_->stats();
  stat.summary(s.skipped_steps || s.invalid_states ? diagnostic_msgs::DiagnosticStatus::WARN
                                                   : diagnostic_msgs::DiagnosticStatus::OK,
               s.skipped_steps ? "steps skipped: " + s.last_problem : "recording");
  stat.add("states", s.states);
  stat.add("republished states", s.duplicate_states);
  stat.add("invalid states", s.invalid_states);
  stat.add("rewards", s.rewards);
  stat.add("transitions", s.transitions);
  stat.add("skipped steps", s.skipped_steps);
  stat.add("transitions written", saved_);
  stat.add("output", output_);
}

}  // namespace rcfd_ros
