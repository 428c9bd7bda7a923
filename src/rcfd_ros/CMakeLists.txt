cmake_minimum_required(VERSION 3.16)
project(rcfd_ros CXX)

find_package(catkin REQUIRED COMPONENTS rcfd_core rcfd_msgs roscpp rosbag std_msgs sensor_msgs diagnostic_updater)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3.2 REQUIRED)

catkin_package(CATKIN_DEPENDS rcfd_core rcfd_msgs roscpp rosbag std_msgs sensor_msgs diagnostic_updater)

set(RCFD_WORKSPACE_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../..)
get_filename_component(RCFD_WORKSPACE_DIR ${RCFD_WORKSPACE_DIR} ABSOLUTE)

# the `rcfd` command-line tool
add_library(rcfd_ros_io src/bag_io.cpp)
target_include_directories(rcfd_ros_io PUBLIC include ${catkin_INCLUDE_DIRS})
target_link_libraries(rcfd_ros_io ${catkin_LIBRARIES})
add_dependencies(rcfd_ros_io ${catkin_EXPORTED_TARGETS})
rcfd_apply_flags(rcfd_ros_io)

add_executable(rcfd src/rcfd_cli.cpp)
target_include_directories(rcfd PRIVATE include ${catkin_INCLUDE_DIRS})
target_link_libraries(rcfd rcfd_ros_io ${catkin_LIBRARIES} CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_definitions(rcfd PRIVATE RCFD_WORKSPACE_DIR="${RCFD_WORKSPACE_DIR}")
add_dependencies(rcfd ${catkin_EXPORTED_TARGETS})
rcfd_apply_flags(rcfd)

install(TARGETS rcfd rcfd_ros_io RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  set(RCFD_TEST_DIR ${RCFD_WORKSPACE_DIR}/test/rcfd_ros)
  catkin_add_gtest(test_ros_cli ${RCFD_TEST_DIR}/test_cli.cpp)
  target_include_directories(test_ros_cli PRIVATE ${catkin_INCLUDE_DIRS})
  target_link_libraries(test_ros_cli ${catkin_LIBRARIES} gtest_main)
  target_compile_definitions(test_ros_cli PRIVATE RCFD_BIN="$<TARGET_FILE:rcfd>" RCFD_CONFIG_DIR="${RCFD_WORKSPACE_DIR}/config")
  add_dependencies(test_ros_cli rcfd)
  rcfd_apply_flags(test_ros_cli)

  catkin_add_gtest(test_ros_bag_io ${RCFD_TEST_DIR}/test_bag_io.cpp)
  target_link_libraries(test_ros_bag_io rcfd_ros_io ${catkin_LIBRARIES} gtest_main)
  rcfd_apply_flags(test_ros_bag_io)
endif()
