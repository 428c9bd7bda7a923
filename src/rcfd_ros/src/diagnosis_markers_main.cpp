// diagnosis_markers: the diagnosis on the robot in rviz (see rcfd_ros/diagnosis_markers.h).
#include "rcfd_ros/diagnosis_markers.h"
#include "rcfd_ros/node_main.h"

int main(int argc, char** argv) {
  return rcfd_ros::node_main(argc, argv, "diagnosis_markers", [] {
    rcfd_ros::DiagnosisMarkers node(ros::NodeHandle(), ros::NodeHandle("~"));
    ros::spin();
  });
}
