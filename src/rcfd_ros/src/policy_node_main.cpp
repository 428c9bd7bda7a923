// policy_node: serves a model bundle on joint_states -> rcfd/command (see rcfd_ros/policy_node.h).
#include "rcfd_ros/inline_callback_queue.h"
#include "rcfd_ros/node_main.h"
#include "rcfd_ros/policy_node.h"

int main(int argc, char** argv) {
  return rcfd_ros::node_main(argc, argv, "policy_node", [] {
    // input callbacks in roscpp's network thread: two thread handoffs fewer per state (inline_callback_queue.h)
    rcfd_ros::InlineCallbackQueue input_queue;
    rcfd_ros::PolicyNode node(ros::NodeHandle(), ros::NodeHandle("~"), &input_queue);
    ros::spin();
  });
}
