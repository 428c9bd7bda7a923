// rcfd_ros: policy_node as a nodelet, so the chain can run zero-copy in one nodelet manager.
// Same parameters and topics as the plain node (see rcfd_ros/policy_node.h).
#include "rcfd_ros/policy_node.h"

#include <nodelet/nodelet.h>
#include <pluginlib/class_list_macros.hpp>

#include <memory>

namespace rcfd_ros {

class PolicyNodelet : public nodelet::Nodelet {
 private:
  void onInit() override {
    try {
      node_ = std::make_unique<PolicyNode>(getNodeHandle(), getPrivateNodeHandle());
    } catch (const std::exception& e) {
      NODELET_FATAL("policy nodelet: %s", e.what());
      throw;
    }
  }
  std::unique_ptr<PolicyNode> node_;
};

}  // namespace rcfd_ros

PLUGINLIB_EXPORT_CLASS(rcfd_ros::PolicyNodelet, nodelet::Nodelet)
