<?xml version="1.0"?>
<package format="2">
  <name>rcfd_core</name>
  <version>0.1.0</version>
  <description>ROS-free core of rcfd: autodiff engine, layers, optimisers, model bundles, MuJoCo
    environments, datasets, corruption and offline RL algorithms (RCFD, IQL, RIQL, CQL, BC, EDAC).</description>
  <maintainer email="maintainers@rcfd.dev">rcfd maintainers</maintainer>
  <license>BSD-3-Clause</license>
  <buildtool_depend>catkin</buildtool_depend>
  <build_depend>eigen</build_depend>
  <build_depend>nlohmann-json-dev</build_depend>
  <depend>mujoco</depend>
  <depend>zlib</depend>
  <test_depend>gtest</test_depend>
</package>
