// rcfd_ros: sim_node and policy_node as nodelets, so the closed loop can run in one nodelet
// manager without TCP (intra-process publications). Same parameters and topics as the plain nodes
// (rcfd_ros/sim_node.h, rcfd_ros/policy_node.h); the plain nodes are thin wrappers of the same
// classes. Their input callbacks run in the delivering thread (InlineCallbackQueue, falling back
// to the manager's queue): in lockstep sim_node's state, the policy's answer and the next step
// run in one thread, without a hand-off to the manager's workers (outbox.h).
#include <nodelet/nodelet.h>

#include <memory>
#include <pluginlib/class_list_macros.hpp>

#include "rcfd_ros/inline_callback_queue.h"
#include "rcfd_ros/policy_node.h"
#include "rcfd_ros/sim_node.h"

namespace rcfd_ros {

class PolicyNodelet : public nodelet::Nodelet {
 private:
  void onInit() override {
    try {
      queue_ = std::make_unique<InlineCallbackQueue>(getNodeHandle().getCallbackQueue());
      node_ = std::make_unique<PolicyNode>(getNodeHandle(), getPrivateNodeHandle(), queue_.get());
    } catch (const std::exception& e) {
      NODELET_FATAL("policy nodelet: %s", e.what());
      throw;
    }
  }
  std::unique_ptr<InlineCallbackQueue> queue_;  // outlives node_'s subscriptions
  std::unique_ptr<PolicyNode> node_;
};

class SimNodelet : public nodelet::Nodelet {
 private:
  void onInit() override {
    try {
      queue_ = std::make_unique<InlineCallbackQueue>(getNodeHandle().getCallbackQueue());
      node_ = std::make_unique<SimNode>(getNodeHandle(), getPrivateNodeHandle(), queue_.get());
      node_->start();
    } catch (const std::exception& e) {
      NODELET_FATAL("sim nodelet: %s", e.what());
      throw;
    }
  }
  std::unique_ptr<InlineCallbackQueue> queue_;  // outlives node_'s subscriptions
  std::unique_ptr<SimNode> node_;
};

}  // namespace rcfd_ros

PLUGINLIB_EXPORT_CLASS(rcfd_ros::PolicyNodelet, nodelet::Nodelet)
PLUGINLIB_EXPORT_CLASS(rcfd_ros::SimNodelet, nodelet::Nodelet)
