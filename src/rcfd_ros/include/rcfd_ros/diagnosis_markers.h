// rcfd_ros: diagnosis_markers, policy_node's per-channel diagnosis drawn on the robot in rviz
// (docs/ros.md#the-robot-in-rviz).
//
// Subscribes rcfd/diagnosis (rcfd_msgs/Diagnosis) and joint_states_truth (the clean JointStates the
// robot_state_publisher draws; remap it to joint_states_raw behind a fault injector). Reads
// robot_description (the URDF of `rcfd urdf`) and ~robot (the MuJoCo model, for the floating base).
// Publishes, per diagnosis, stamped like it:
// - rcfd/diagnosis_markers (visualization_msgs/MarkerArray): namespace "joints", one sphere per
//   link that carries an observed joint, in that link's frame, red when a channel of the joint is
//   flagged and green otherwise (the root joints' channels belong to the root link); namespace
//   "flagged", one text over the root link naming the flagged channels and their scores;
// - rcfd/repaired_joint_states (sensor_msgs/JointState): the truth with every observed channel
//   replaced by the value the policy used, for a second robot_state_publisher that draws the ghost
//   (its URDF from `rcfd urdf --prefix repaired/`);
// - /tf ~odom_frame -> ~ghost_prefix + root link: the floating base of the ghost, the truth's with the
//   root joints' positions replaced by the repaired ones (MuJoCo's kinematics of ~robot).
// A diagnosis whose channel names a joint the URDF and the model lack is drawn without it, with a
// throttled warning naming the channel.
#pragma once

#include <rcfd_core/env/env.h>
#include <rcfd_msgs/Diagnosis.h>
#include <ros/ros.h>
#include <sensor_msgs/JointState.h>
#include <tf2_ros/transform_broadcaster.h>
#include <visualization_msgs/MarkerArray.h>

#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

namespace rcfd_ros {

/// Which link each joint's marker sits on: a URDF joint's child link; any other joint of the
/// MuJoCo model (the planar root's slides and hinge) -> the root link.
struct MarkerLayout {
  std::string root_link;
  std::map<std::string, std::string> link_of_joint;
  std::vector<std::string> links;  // marker order (id = index): links that carry a joint, tree order
  /// from URDF text and the MuJoCo model's joint names; throws std::invalid_argument on a bad URDF
  static MarkerLayout make(const std::string& urdf_xml, const std::vector<std::string>& model_joints);
};

/// The MarkerArray of one diagnosis (see the header comment); `unknown` collects the channels
/// whose joint the layout lacks.
visualization_msgs::MarkerArray diagnosis_markers(const rcfd_msgs::Diagnosis& d, const MarkerLayout& layout,
                                                  std::vector<std::string>* unknown = nullptr);

class DiagnosisMarkers {
 public:
  DiagnosisMarkers(ros::NodeHandle nh, ros::NodeHandle pnh);

 private:
  void on_truth(const sensor_msgs::JointState::ConstPtr& js);
  void on_diagnosis(const rcfd_msgs::Diagnosis::ConstPtr& d);

  ros::NodeHandle nh_, pnh_;
  std::string odom_frame_ = "odom", ghost_prefix_ = "repaired/";
  std::unique_ptr<rcfd::MujocoEnv> env_;
  MarkerLayout layout_;
  int root_body_ = -1;  // the MuJoCo body of the URDF's root link (-1: none: no ghost base)
  std::mutex mu_;
  std::deque<sensor_msgs::JointState::ConstPtr> truth_;  // the last kTruthKept, by arrival
  static constexpr size_t kTruthKept = 512;
  ros::Publisher markers_pub_, ghost_pub_;
  ros::Subscriber truth_sub_, diag_sub_;
  std::optional<tf2_ros::TransformBroadcaster> tf_;
};

}  // namespace rcfd_ros
