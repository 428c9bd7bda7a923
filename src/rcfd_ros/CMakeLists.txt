cmake_minimum_required(VERSION 3.16)
project(rcfd_ros CXX)

find_package(catkin REQUIRED COMPONENTS rcfd_core rcfd_msgs roscpp rosbag std_msgs std_srvs sensor_msgs rosgraph_msgs diagnostic_updater nodelet pluginlib)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3.2 REQUIRED)

catkin_package(CATKIN_DEPENDS rcfd_core rcfd_msgs roscpp rosbag std_msgs std_srvs sensor_msgs rosgraph_msgs diagnostic_updater nodelet pluginlib)

set(RCFD_WORKSPACE_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../..)
get_filename_component(RCFD_WORKSPACE_DIR ${RCFD_WORKSPACE_DIR} ABSOLUTE)

# nodes: a thin class per node, a few-line main
add_library(rcfd_nodes src/sim_node.cpp src/policy_node.cpp src/fault_injector.cpp src/episode_monitor.cpp)
target_include_directories(rcfd_nodes PUBLIC include ${catkin_INCLUDE_DIRS})
target_link_libraries(rcfd_nodes ${catkin_LIBRARIES} nlohmann_json::nlohmann_json)
add_dependencies(rcfd_nodes ${catkin_EXPORTED_TARGETS})
rcfd_apply_flags(rcfd_nodes)
add_executable(sim_node src/sim_node_main.cpp)
target_link_libraries(sim_node rcfd_nodes ${catkin_LIBRARIES})
rcfd_apply_flags(sim_node)
add_executable(policy_node src/policy_node_main.cpp)
target_link_libraries(policy_node rcfd_nodes ${catkin_LIBRARIES})
rcfd_apply_flags(policy_node)
# sim_node and policy_node as nodelets (one manager, no TCP); the plain nodes are the same classes
add_library(rcfd_nodelets src/nodelets.cpp)
target_link_libraries(rcfd_nodelets rcfd_nodes ${catkin_LIBRARIES})
rcfd_apply_flags(rcfd_nodelets)
install(FILES nodelet_plugins.xml DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
add_executable(fault_injector_node src/fault_injector_main.cpp)
target_link_libraries(fault_injector_node rcfd_nodes ${catkin_LIBRARIES})
rcfd_apply_flags(fault_injector_node)
add_executable(episode_monitor src/episode_monitor_main.cpp)
target_link_libraries(episode_monitor rcfd_nodes ${catkin_LIBRARIES})
rcfd_apply_flags(episode_monitor)
# the ROS-side benchmarks (bench/ros.sh)
add_executable(ros_bench src/ros_bench.cpp)
target_include_directories(ros_bench PRIVATE include ${catkin_INCLUDE_DIRS})
target_link_libraries(ros_bench ${catkin_LIBRARIES})
add_dependencies(ros_bench ${catkin_EXPORTED_TARGETS})
rcfd_apply_flags(ros_bench)
install(TARGETS rcfd_nodes rcfd_nodelets sim_node policy_node fault_injector_node episode_monitor RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})

# the `rcfd` command-line tool
add_library(rcfd_ros_io src/bag_io.cpp src/transition_assembler.cpp)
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

add_executable(transition_recorder src/transition_recorder.cpp src/transition_recorder_main.cpp)
target_include_directories(transition_recorder PRIVATE include ${catkin_INCLUDE_DIRS})
target_link_libraries(transition_recorder rcfd_ros_io ${catkin_LIBRARIES})
add_dependencies(transition_recorder ${catkin_EXPORTED_TARGETS})
rcfd_apply_flags(transition_recorder)

install(TARGETS rcfd rcfd_ros_io transition_recorder RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  set(RCFD_TEST_DIR ${RCFD_WORKSPACE_DIR}/test/rcfd_ros)
  catkin_add_gtest(test_ros_cli ${RCFD_TEST_DIR}/test_cli.cpp)
  target_include_directories(test_ros_cli PRIVATE ${catkin_INCLUDE_DIRS})
  target_link_libraries(test_ros_cli ${catkin_LIBRARIES} gtest_main)
  target_compile_definitions(test_ros_cli PRIVATE RCFD_BIN="$<TARGET_FILE:rcfd>" RCFD_CONFIG_DIR="${RCFD_WORKSPACE_DIR}/config"
                             RCFD_SHIPPED_BUNDLE="${RCFD_WORKSPACE_DIR}/bags/hopper-rcfd.rcfd" RCFD_WORKSPACE_DIR="${RCFD_WORKSPACE_DIR}")
  add_dependencies(test_ros_cli rcfd)
  rcfd_apply_flags(test_ros_cli)

  # rostests: a real roscore, the real node, a gtest node talking to it
  find_package(rostest REQUIRED)
  add_rostest_gtest(test_sim_node ${RCFD_WORKSPACE_DIR}/test/rcfd_ros/sim_node.test ${RCFD_TEST_DIR}/test_sim_node.cpp)
  target_include_directories(test_sim_node PRIVATE ${catkin_INCLUDE_DIRS})
  target_link_libraries(test_sim_node ${catkin_LIBRARIES})
  add_dependencies(test_sim_node sim_node ${catkin_EXPORTED_TARGETS})
  rcfd_apply_flags(test_sim_node)

  # closed loop sim_node <-> policy_node with a fixture bundle made at build time
  add_executable(make_test_policy ${RCFD_TEST_DIR}/make_test_policy.cpp)
  target_include_directories(make_test_policy PRIVATE ${catkin_INCLUDE_DIRS})
  target_link_libraries(make_test_policy ${catkin_LIBRARIES})
  rcfd_apply_flags(make_test_policy)
  set(RCFD_TEST_POLICY ${CMAKE_CURRENT_BINARY_DIR}/test_hopper_policy.rcfd)
  add_custom_command(OUTPUT ${RCFD_TEST_POLICY} COMMAND make_test_policy ${RCFD_TEST_POLICY} hopper DEPENDS make_test_policy)
  add_custom_target(rcfd_test_policy ALL DEPENDS ${RCFD_TEST_POLICY})
  configure_file(${RCFD_WORKSPACE_DIR}/test/rcfd_ros/serve.test.in ${CMAKE_CURRENT_BINARY_DIR}/serve.test @ONLY)
  add_rostest_gtest(test_serve ${CMAKE_CURRENT_BINARY_DIR}/serve.test ${RCFD_TEST_DIR}/test_serve.cpp)
  target_include_directories(test_serve PRIVATE ${catkin_INCLUDE_DIRS})
  target_link_libraries(test_serve ${catkin_LIBRARIES})
  target_compile_definitions(test_serve PRIVATE RCFD_BIN="$<TARGET_FILE:rcfd>")
  target_link_libraries(test_serve nlohmann_json::nlohmann_json)
  add_dependencies(test_serve rcfd sim_node policy_node rcfd_test_policy ${catkin_EXPORTED_TARGETS})
  rcfd_apply_flags(test_serve)

  # the same loop with an RCFD bundle: the runtime's diagnosis, repair and actions through ROS
  set(RCFD_TEST_RCFD ${CMAKE_CURRENT_BINARY_DIR}/test_hopper_rcfd.rcfd)
  add_custom_command(OUTPUT ${RCFD_TEST_RCFD} COMMAND make_test_policy ${RCFD_TEST_RCFD} hopper rcfd DEPENDS make_test_policy)
  add_custom_target(rcfd_test_rcfd ALL DEPENDS ${RCFD_TEST_RCFD})
  configure_file(${RCFD_WORKSPACE_DIR}/test/rcfd_ros/serve_rcfd.test.in ${CMAKE_CURRENT_BINARY_DIR}/serve_rcfd.test @ONLY)
  add_rostest_gtest(test_serve_rcfd ${CMAKE_CURRENT_BINARY_DIR}/serve_rcfd.test ${RCFD_TEST_DIR}/test_serve_rcfd.cpp)
  target_include_directories(test_serve_rcfd PRIVATE ${catkin_INCLUDE_DIRS})
  target_link_libraries(test_serve_rcfd ${catkin_LIBRARIES})
  target_compile_definitions(test_serve_rcfd PRIVATE RCFD_BIN="$<TARGET_FILE:rcfd>")
  target_link_libraries(test_serve_rcfd nlohmann_json::nlohmann_json)
  add_dependencies(test_serve_rcfd rcfd sim_node policy_node rcfd_test_rcfd ${catkin_EXPORTED_TARGETS})
  rcfd_apply_flags(test_serve_rcfd)

  # fault_injector_node through a real roscore: every fault kind, schedules, ground truth
  add_rostest_gtest(test_fault_injector ${RCFD_WORKSPACE_DIR}/test/rcfd_ros/fault_injector.test ${RCFD_TEST_DIR}/test_fault_injector.cpp)
  target_include_directories(test_fault_injector PRIVATE include ${catkin_INCLUDE_DIRS})
  target_link_libraries(test_fault_injector rcfd_nodes ${catkin_LIBRARIES})
  add_dependencies(test_fault_injector fault_injector_node ${catkin_EXPORTED_TARGETS})
  rcfd_apply_flags(test_fault_injector)

  # the same closed-loop checks with policy_node loaded as a nodelet; under the sanitizers the
  # (uninstrumented) nodelet host must preload the ASan runtime before our plugin
  set(RCFD_NODELET_ENV "")
  if(RCFD_SANITIZE)
    execute_process(COMMAND ${CMAKE_CXX_COMPILER} -print-file-name=libasan.so OUTPUT_VARIABLE RCFD_LIBASAN
                    OUTPUT_STRIP_TRAILING_WHITESPACE)
    set(RCFD_NODELET_ENV "<env name=\"LD_PRELOAD\" value=\"${RCFD_LIBASAN}\"/>")
  endif()
  configure_file(${RCFD_WORKSPACE_DIR}/test/rcfd_ros/serve_nodelet.test.in ${CMAKE_CURRENT_BINARY_DIR}/serve_nodelet.test @ONLY)
  add_rostest(${CMAKE_CURRENT_BINARY_DIR}/serve_nodelet.test DEPENDENCIES test_serve rcfd_nodelets)

  # transition_recorder live and on `rosbag play` of a raw log, in both sim modes
  configure_file(${RCFD_WORKSPACE_DIR}/test/rcfd_ros/recorder.test.in ${CMAKE_CURRENT_BINARY_DIR}/recorder.test @ONLY)
  add_rostest_gtest(test_recorder ${CMAKE_CURRENT_BINARY_DIR}/recorder.test ${RCFD_TEST_DIR}/test_recorder.cpp)
  target_include_directories(test_recorder PRIVATE include ${catkin_INCLUDE_DIRS})
  target_link_libraries(test_recorder rcfd_ros_io ${catkin_LIBRARIES})
  add_dependencies(test_recorder sim_node policy_node transition_recorder rcfd_test_policy ${catkin_EXPORTED_TARGETS})
  rcfd_apply_flags(test_recorder)
  add_rostest(${CMAKE_CURRENT_BINARY_DIR}/recorder.test ARGS mode:=realtime DEPENDENCIES test_recorder)

  # live faults with the shipped pretrained bundle: detection bound, repair on beats repair off
  set(RCFD_PRETRAINED ${RCFD_WORKSPACE_DIR}/bags/hopper-rcfd.rcfd)
  configure_file(${RCFD_WORKSPACE_DIR}/test/rcfd_ros/live_faults.test.in ${CMAKE_CURRENT_BINARY_DIR}/live_faults.test @ONLY)
  add_rostest_gtest(test_live_faults ${CMAKE_CURRENT_BINARY_DIR}/live_faults.test ${RCFD_TEST_DIR}/test_live_faults.cpp)
  target_include_directories(test_live_faults PRIVATE ${catkin_INCLUDE_DIRS})
  target_link_libraries(test_live_faults ${catkin_LIBRARIES} nlohmann_json::nlohmann_json)
  add_dependencies(test_live_faults sim_node policy_node fault_injector_node episode_monitor ${catkin_EXPORTED_TARGETS})
  rcfd_apply_flags(test_live_faults)
  # a stuck sensor (thigh velocity frozen at the fault's onset, for the whole run): caught by the
  # runtime's stuck-channel check (per message recall 0.99; 0.01 before it). The per-channel F1
  # bound is lower: the whole observation is flagged with it (channel precision 0.46)
  add_rostest(${CMAKE_CURRENT_BINARY_DIR}/live_faults.test ARGS fault:=stuck fault_channel:=thigh_joint/velocity tag:=stuck min_f1:=0.5 return_gain:=true
              DEPENDENCIES test_live_faults)
  # a biased sensor (thigh velocity +3 std from 0.5 s of message time on, mid-way through the
  # first episode, then for good) with ~latch_offsets: the offset is latched at its onset. An
  # episode's first state is not judged (no past), so a bias present from the first message on
  # shows no onset and is not caught
  add_rostest(${CMAKE_CURRENT_BINARY_DIR}/live_faults.test ARGS fault:=bias fault_channel:=thigh_joint/velocity fault_magnitude:=3
              fault_start:=0.5 latch_offsets:=true tag:=bias min_f1:=0.5 return_gain:=true DEPENDENCIES test_live_faults)

  # offline inspection: rosbag play --clock of a JointState log through policy_node
  configure_file(${RCFD_WORKSPACE_DIR}/test/rcfd_ros/replay_diagnosis.test.in ${CMAKE_CURRENT_BINARY_DIR}/replay_diagnosis.test @ONLY)
  add_rostest_gtest(test_replay_diagnosis ${CMAKE_CURRENT_BINARY_DIR}/replay_diagnosis.test ${RCFD_TEST_DIR}/test_replay_diagnosis.cpp)
  target_include_directories(test_replay_diagnosis PRIVATE ${catkin_INCLUDE_DIRS})
  target_link_libraries(test_replay_diagnosis ${catkin_LIBRARIES})
  add_dependencies(test_replay_diagnosis policy_node rcfd_test_rcfd ${catkin_EXPORTED_TARGETS})
  rcfd_apply_flags(test_replay_diagnosis)

  # realtime mode: rostest's hztest on rcfd/command and joint_states at Hopper's 125 Hz
  configure_file(${RCFD_WORKSPACE_DIR}/test/rcfd_ros/realtime_hz.test.in ${CMAKE_CURRENT_BINARY_DIR}/realtime_hz.test @ONLY)
  add_rostest(${CMAKE_CURRENT_BINARY_DIR}/realtime_hz.test DEPENDENCIES sim_node policy_node rcfd_test_rcfd)

  catkin_add_gtest(test_ros_inline_queue ${RCFD_TEST_DIR}/test_inline_queue.cpp)
  target_include_directories(test_ros_inline_queue PRIVATE include ${catkin_INCLUDE_DIRS})
  target_link_libraries(test_ros_inline_queue ${catkin_LIBRARIES} gtest_main)
  rcfd_apply_flags(test_ros_inline_queue)
  catkin_add_gtest(test_ros_bag_io ${RCFD_TEST_DIR}/test_bag_io.cpp)
  target_link_libraries(test_ros_bag_io rcfd_ros_io ${catkin_LIBRARIES} gtest_main)
  rcfd_apply_flags(test_ros_bag_io)
endif()
