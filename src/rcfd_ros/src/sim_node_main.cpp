// sim_node: MuJoCo robot on ROS topics (see rcfd_ros/sim_node.h).
#include "rcfd_ros/inline_callback_queue.h"
#include "rcfd_ros/node_main.h"
#include "rcfd_ros/sim_node.h"

int main(int argc, char** argv) {
  return rcfd_ros::node_main(argc, argv, "sim_node", [] {
    // lockstep commands in roscpp's network thread: two thread handoffs fewer per step (inline_callback_queue.h)
    rcfd_ros::InlineCallbackQueue command_queue;
    rcfd_ros::SimNode node(ros::NodeHandle(), ros::NodeHandle("~"), &command_queue);
    node.start();
    ros::spin();
  });
}
