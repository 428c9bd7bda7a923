// rcfd_ros: diagnosis_markers (see rcfd_ros/diagnosis_markers.h).
#include "rcfd_ros/diagnosis_markers.h"

#include <mujoco/mujoco.h>
#include <urdf/model.h>

#include <algorithm>
#include <cstdio>
#include <functional>
#include <set>
#include <stdexcept>

#include "rcfd_ros/joint_state_map.h"
#include "rcfd_ros/sim_node.h"

namespace rcfd_ros {

MarkerLayout MarkerLayout::make(const std::string& urdf_xml, const std::vector<std::string>& model_joints) {
  urdf::Model model;
  if (!model.initString(urdf_xml)) throw std::invalid_argument("robot_description is not a URDF that parses");
  MarkerLayout l;
  l.root_link = model.getRoot()->name;
  for (const auto& [name, joint] : model.joints_)
    if (joint->type != urdf::Joint::FIXED) l.link_of_joint[name] = joint->child_link_name;
  for (const auto& j : model_joints)
    if (!l.link_of_joint.count(j)) l.link_of_joint[j] = l.root_link;
  std::set<std::string> carrying;
  for (const auto& [joint, link] : l.link_of_joint) carrying.insert(link);
  std::function<void(const urdf::LinkConstSharedPtr&)> visit = [&](const urdf::LinkConstSharedPtr& link) {
    if (carrying.count(link->name)) l.links.push_back(link->name);
    for (const auto& child : link->child_links) visit(child);
  };
  visit(model.getRoot());
  return l;
}

visualization_msgs::MarkerArray diagnosis_markers(const rcfd_msgs::Diagnosis& d, const MarkerLayout& layout,
                                                  std::vector<std::string>* unknown) {
  std::set<std::string> red_links;  // links with a flagged channel
  for (const auto& c : d.channels) {
    JointChannel jc;
    const auto it = JointChannel::parse(c.name, jc) ? layout.link_of_joint.find(jc.joint) : layout.link_of_joint.end();
    if (it == layout.link_of_joint.end()) {
      if (unknown) unknown->push_back(c.name);
      continue;
    }
    if (c.corrupted) red_links.insert(it->second);
  }
  visualization_msgs::MarkerArray out;
  for (size_t i = 0; i < layout.links.size(); ++i) {
    visualization_msgs::Marker m;
    m.header.stamp = d.header.stamp;
    m.header.frame_id = layout.links[i];
    m.ns = "joints";
    m.id = static_cast<int>(i);
    m.type = visualization_msgs::Marker::SPHERE;
    m.action = visualization_msgs::Marker::ADD;
    m.pose.orientation.w = 1;
    m.scale.x = m.scale.y = m.scale.z = 0.12;
    m.frame_locked = true;
    const bool red = red_links.count(layout.links[i]) > 0;
    m.color.r = red ? 0.95f : 0.1f;
    m.color.g = red ? 0.1f : 0.8f;
    m.color.b = red ? 0.1f : 0.2f;
    m.color.a = red ? 1.0f : 0.6f;
    out.markers.push_back(m);
  }
  visualization_msgs::Marker t;
  t.header.stamp = d.header.stamp;
  t.header.frame_id = layout.root_link;
  t.ns = "flagged";
  t.id = 0;
  t.type = visualization_msgs::Marker::TEXT_VIEW_FACING;
  t.action = visualization_msgs::Marker::ADD;
  t.pose.orientation.w = 1;
  t.pose.position.z = 0.7;
  t.scale.z = 0.07;
  t.color.r = t.color.g = t.color.b = t.color.a = 1.0f;
  t.frame_locked = true;
  std::string text;
  for (const auto& c : d.channels)
    if (c.corrupted) {
      char b[160];
      std::snprintf(b, sizeof b, "%s%s %.2f -> %.2f", text.empty() ? "" : "\n", c.name.c_str(), c.observed, c.repaired);
      text += b;
    }
  if (d.fallback) text = "safe command\n" + text;
  t.text = text.empty() ? "no channel flagged" : text;
  out.markers.push_back(t);
  return out;
}

DiagnosisMarkers::DiagnosisMarkers(ros::NodeHandle nh, ros::NodeHandle pnh) : nh_(nh), pnh_(pnh) {
  std::string robot = "hopper", urdf_xml;
  pnh_.param("robot", robot, robot);
  pnh_.param("odom_frame", odom_frame_, odom_frame_);
  pnh_.param("ghost_prefix", ghost_prefix_, ghost_prefix_);
  env_ = std::make_unique<rcfd::MujocoEnv>(robot);
  if (!nh_.getParam("robot_description", urdf_xml))
    throw std::invalid_argument("parameter " + nh_.resolveName("robot_description") +
                                " is not set: load the URDF of `rcfd urdf --robot " + robot + "`");
  try {
    layout_ = MarkerLayout::make(urdf_xml, env_->joint_names());
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(nh_.resolveName("robot_description") + ": " + e.what());
  }
  root_body_ = mj_name2id(env_->model(), mjOBJ_BODY, layout_.root_link.c_str());
  tf_.emplace();
  markers_pub_ = nh_.advertise<visualization_msgs::MarkerArray>("rcfd/diagnosis_markers", 100);
  ghost_pub_ = nh_.advertise<sensor_msgs::JointState>("rcfd/repaired_joint_states", 100);
  truth_sub_ = nh_.subscribe("joint_states_truth", 1000, &DiagnosisMarkers::on_truth, this);
  diag_sub_ = nh_.subscribe("rcfd/diagnosis", 1000, &DiagnosisMarkers::on_diagnosis, this);
}

void DiagnosisMarkers::on_truth(const sensor_msgs::JointState::ConstPtr& js) {
  std::lock_guard<std::mutex> lock(mu_);
  truth_.push_back(js);
  if (truth_.size() > kTruthKept) truth_.pop_front();
}

void DiagnosisMarkers::on_diagnosis(const rcfd_msgs::Diagnosis::ConstPtr& d) {
  std::vector<std::string> unknown;
  markers_pub_.publish(diagnosis_markers(*d, layout_, &unknown));
  if (!unknown.empty())
    ROS_WARN_THROTTLE(10, "diagnosis_markers: channel '%s' names a joint that robot_description and the %s model lack",
                      unknown.front().c_str(), env_->name().c_str());
  sensor_msgs::JointState::ConstPtr truth;
  {
    std::lock_guard<std::mutex> lock(mu_);
    const auto it = std::find_if(truth_.rbegin(), truth_.rend(),
                                 [&](const auto& js) { return js->header.stamp == d->header.stamp; });
    if (it != truth_.rend()) truth = *it;
  }
  if (!truth) return;  // the ghost needs the truth of the same state (the markers do not)
  sensor_msgs::JointState ghost = *truth;
  if (ghost.velocity.size() != ghost.name.size()) ghost.velocity.assign(ghost.name.size(), 0.0);
  if (ghost.position.size() != ghost.name.size()) return;
  for (const auto& c : d->channels) {
    JointChannel jc;
    if (!JointChannel::parse(c.name, jc) || !std::isfinite(c.repaired)) continue;
    const long j = joint_index(ghost, jc.joint);
    if (j < 0) continue;
    (jc.position ? ghost.position : ghost.velocity)[static_cast<size_t>(j)] = c.repaired;
  }
  ghost_pub_.publish(ghost);
  // the ghost's floating base: MuJoCo's kinematics of the ghost's joint positions
  const mjModel* m = env_->model();
  mjData* data = env_->data();
  for (int j = 0; j < m->njnt; ++j) {
    if (m->jnt_type[j] != mjJNT_HINGE && m->jnt_type[j] != mjJNT_SLIDE) continue;
    const long k = joint_index(ghost, mj_id2name(m, mjOBJ_JOINT, j));
    if (k >= 0) data->qpos[m->jnt_qposadr[j]] = ghost.position[static_cast<size_t>(k)];
  }
  mj_kinematics(m, data);
  if (root_body_ < 0) return;
  tf_->sendTransform(body_transform(data, root_body_, d->header.stamp, odom_frame_, ghost_prefix_ + layout_.root_link));
}

}  // namespace rcfd_ros
