<?xml version="1.0"?>
<package format="2">
  <name>rcfd_msgs</name>
  <version>0.1.0</version>
  <description>Messages of rcfd: transition logs, dataset descriptions, corruption records,
    per-channel diagnoses, episode statistics and injected faults.</description>
  <maintainer email="maintainers@rcfd.dev">rcfd maintainers</maintainer>
  <license>BSD-3-Clause</license>
  <buildtool_depend>catkin</buildtool_depend>
  <build_depend>message_generation</build_depend>
  <depend>std_msgs</depend>
  <exec_depend>message_runtime</exec_depend>
</package>
