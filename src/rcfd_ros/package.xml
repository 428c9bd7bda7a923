<?xml version="1.0"?>
<package format="2">
  <name>rcfd_ros</name>
  <version>0.1.0</version>
  <description>ROS 1 side of rcfd: nodes (sim_node, policy_node, fault_injector_node,
    transition_recorder), rosbag I/O and the rcfd command-line tool.</description>
  <maintainer email="maintainers@rcfd.dev">rcfd maintainers</maintainer>
  <license>BSD-3-Clause</license>
  <buildtool_depend>catkin</buildtool_depend>
  <depend>rcfd_core</depend>
  <depend>rcfd_msgs</depend>
  <depend>roscpp</depend>
  <depend>rosbag</depend>
  <depend>std_msgs</depend>
  <depend>std_srvs</depend>
  <depend>rosgraph_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>diagnostic_updater</depend>
  <depend>nodelet</depend>
  <depend>pluginlib</depend>
  <depend>dynamic_reconfigure</depend>
  <depend>rospack</depend>
  <depend>tf2_ros</depend>
  <depend>urdf</depend>
  <depend>visualization_msgs</depend>
  <depend>geometry_msgs</depend>
  <exec_depend>robot_state_publisher</exec_depend>
  <build_depend>cli11</build_depend>
  <build_depend>nlohmann-json-dev</build_depend>
  <test_depend>rostest</test_depend>
  <test_depend>gtest</test_depend>
  <export>
    <nodelet plugin="${prefix}/nodelet_plugins.xml"/>
  </export>
</package>
