cmake_minimum_required(VERSION 3.16)
project(rcfd_ros CXX)

find_package(catkin REQUIRED COMPONENTS rcfd_core rcfd_msgs roscpp rosbag std_msgs std_srvs sensor_msgs rosgraph_msgs diagnostic_updater nodelet pluginlib dynamic_reconfigure tf2_ros urdf visualization_msgs geometry_msgs)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3.2 REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(BZip2 REQUIRED)
find_package(mujoco 2.2 REQUIRED)
find_library(ROSLZ4_LIBRARY roslz4 REQUIRED)

# the nodes' live parameters (dynamic_reconfigure): rcfd_ros/<Name>Config.h in the devel space
generate_dynamic_reconfigure_options(cfg/Policy.cfg cfg/FaultInjector.cfg cfg/Sim.cfg)

catkin_package(CATKIN_DEPENDS rcfd_core rcfd_msgs roscpp rosbag std_msgs std_srvs sensor_msgs rosgraph_msgs diagnostic_updater nodelet pluginlib dynamic_reconfigure tf2_ros urdf visualization_msgs geometry_msgs)

set(RCFD_WORKSPACE_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../..)
get_filename_component(RCFD_WORKSPACE_DIR ${RCFD_WORKSPACE_DIR} ABSOLUTE)

# nodes: a thin class per node (rcfd_nodes), a few-line main each (src/<node>_main.cpp); the
# JointState mapping (joint_state_map.cpp) is in rcfd_ros_io, shared with the bag tools
add_library(rcfd_nodes src/sim_node.cpp src/policy_node.cpp src/fault_injector.cpp src/episode_monitor.cpp
  src/diagnosis_markers.cpp)
target_include_directories(rcfd_nodes PUBLIC include ${CATKIN_DEVEL_PREFIX}/${CATKIN_GLOBAL_INCLUDE_DESTINATION} ${catkin_INCLUDE_DIRS})
target_link_libraries(rcfd_nodes rcfd_ros_io ${catkin_LIBRARIES} nlohmann_json::nlohmann_json mujoco::mujoco)
add_dependencies(rcfd_nodes ${catkin_EXPORTED_TARGETS} ${PROJECT_NAME}_gencfg)
rcfd_apply_flags(rcfd_nodes)
foreach(node sim_node policy_node fault_injector_node episode_monitor diagnosis_markers)
  add_executable(${node} src/${node}_main.cpp)
  target_link_libraries(${node} rcfd_nodes ${catkin_LIBRARIES})
  rcfd_apply_flags(${node})
endforeach()
# sim_node and policy_node as nodelets (one manager, no TCP); the plain nodes are the same classes
add_library(rcfd_nodelets src/nodelets.cpp)
target_link_libraries(rcfd_nodelets rcfd_nodes ${catkin_LIBRARIES})
rcfd_apply_flags(rcfd_nodelets)
install(FILES nodelet_plugins.xml DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
# the ROS-side benchmarks (bench/ros.sh)
add_executable(ros_bench src/ros_bench.cpp)
target_include_directories(ros_bench PRIVATE include ${catkin_INCLUDE_DIRS})
target_link_libraries(ros_bench rcfd_ros_io ${catkin_LIBRARIES})
add_dependencies(ros_bench ${catkin_EXPORTED_TARGETS})
rcfd_apply_flags(ros_bench)
install(TARGETS rcfd_nodes rcfd_nodelets sim_node policy_node fault_injector_node episode_monitor diagnosis_markers RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})

# the `rcfd` command-line tool
add_library(rcfd_ros_io src/bag_io.cpp src/bag_check.cpp src/transition_assembler.cpp src/joint_state_map.cpp)
target_include_directories(rcfd_ros_io PUBLIC include ${catkin_INCLUDE_DIRS})
target_link_libraries(rcfd_ros_io ${catkin_LIBRARIES} BZip2::BZip2 ${ROSLZ4_LIBRARY})
add_dependencies(rcfd_ros_io ${catkin_EXPORTED_TARGETS})
rcfd_apply_flags(rcfd_ros_io)

# experiment grids (rcfd sweep): specs, ids, the results file, report tables
add_library(rcfd_sweep src/sweep/sweep.cpp)
target_include_directories(rcfd_sweep PUBLIC include ${catkin_INCLUDE_DIRS})
target_link_libraries(rcfd_sweep ${catkin_LIBRARIES} nlohmann_json::nlohmann_json yaml-cpp)
target_compile_definitions(rcfd_sweep PRIVATE RCFD_VERSION="${rcfd_ros_VERSION}")
rcfd_apply_flags(rcfd_sweep)

# one file per subcommand (src/cli/); rospack finds the package's scripts (rcfd analyze --plot)
find_package(rospack REQUIRED)
add_executable(rcfd src/cli/main.cpp src/cli/common.cpp src/cli/bench.cpp src/cli/train.cpp src/cli/eval.cpp
  src/cli/collect.cpp src/cli/corrupt.cpp src/cli/inspect.cpp src/cli/import.cpp src/cli/subsample.cpp src/cli/analyze.cpp
  src/cli/sweep.cpp src/cli/export.cpp src/cli/urdf.cpp src/cli/render.cpp)
target_include_directories(rcfd PRIVATE include ${catkin_INCLUDE_DIRS} ${rospack_INCLUDE_DIRS})
# rcfd render: MuJoCo's renderer on an OSMesa context (headless, no GPU)
find_library(OSMESA_LIBRARY OSMesa REQUIRED)
target_link_libraries(rcfd rcfd_ros_io rcfd_sweep ${catkin_LIBRARIES} ${rospack_LIBRARIES} CLI11::CLI11 nlohmann_json::nlohmann_json
                      mujoco::mujoco ${OSMESA_LIBRARY})
target_compile_definitions(rcfd PRIVATE RCFD_WORKSPACE_DIR="${RCFD_WORKSPACE_DIR}" RCFD_ROS_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
                           RCFD_VERSION="${rcfd_ros_VERSION}")
# the commit the binary is built from (rcfd --version, and every sweep result beside the commit
# of the tree it ran in): rcfd_build_commit.h, checked at every build
add_custom_target(rcfd_build_commit
  COMMAND ${CMAKE_COMMAND} "-DSRC=${CMAKE_CURRENT_SOURCE_DIR}" "-DOUT=${CMAKE_CURRENT_BINARY_DIR}/generated/rcfd_build_commit.h"
          -P "${CMAKE_CURRENT_SOURCE_DIR}/cmake/build_commit.cmake"
  BYPRODUCTS "${CMAKE_CURRENT_BINARY_DIR}/generated/rcfd_build_commit.h"
  VERBATIM)
target_include_directories(rcfd PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
add_dependencies(rcfd ${catkin_EXPORTED_TARGETS} rcfd_build_commit)
rcfd_apply_flags(rcfd)
install(PROGRAMS scripts/plot_tsne.py scripts/plot_sweep.py scripts/plot_trace.py scripts/onnx_run.py DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION}/scripts)

add_executable(transition_recorder src/transition_recorder.cpp src/transition_recorder_main.cpp)
target_include_directories(transition_recorder PRIVATE include ${catkin_INCLUDE_DIRS})
target_link_libraries(transition_recorder rcfd_ros_io ${catkin_LIBRARIES})
add_dependencies(transition_recorder ${catkin_EXPORTED_TARGETS})
rcfd_apply_flags(transition_recorder)

install(TARGETS rcfd rcfd_ros_io rcfd_sweep transition_recorder RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  set(RCFD_TEST_DIR ${RCFD_WORKSPACE_DIR}/test/rcfd_ros)
  catkin_add_gtest(test_ros_cli ${RCFD_TEST_DIR}/test_cli.cpp)
  target_include_directories(test_ros_cli PRIVATE ${catkin_INCLUDE_DIRS})
  target_link_libraries(test_ros_cli ${catkin_LIBRARIES} gtest_main)
  target_compile_definitions(test_ros_cli PRIVATE RCFD_BIN="$<TARGET_FILE:rcfd>" RCFD_CONFIG_DIR="${RCFD_WORKSPACE_DIR}/config"
                             RCFD_SHIPPED_BUNDLE="${RCFD_WORKSPACE_DIR}/bags/hopper-rcfd.rcfd" RCFD_WORKSPACE_DIR="${RCFD_WORKSPACE_DIR}")
  add_dependencies(test_ros_cli rcfd)
  rcfd_apply_flags(test_ros_cli)

  # rostests: a real roscore, the real nodes, a gtest node talking to them.
  find_package(rostest REQUIRED)
  # the fixture bundles, made at build time: a deterministic actor and an RCFD bundle
  add_executable(make_test_policy ${RCFD_TEST_DIR}/make_test_policy.cpp)
  target_include_directories(make_test_policy PRIVATE ${catkin_INCLUDE_DIRS})
  target_link_libraries(make_test_policy ${catkin_LIBRARIES})
  rcfd_apply_flags(make_test_policy)
  set(RCFD_TEST_POLICY ${CMAKE_CURRENT_BINARY_DIR}/test_hopper_policy.rcfd)
  add_custom_command(OUTPUT ${RCFD_TEST_POLICY} COMMAND make_test_policy ${RCFD_TEST_POLICY} hopper DEPENDS make_test_policy)
  add_custom_target(rcfd_test_policy ALL DEPENDS ${RCFD_TEST_POLICY})
  set(RCFD_TEST_RCFD ${CMAKE_CURRENT_BINARY_DIR}/test_hopper_rcfd.rcfd)
  add_custom_command(OUTPUT ${RCFD_TEST_RCFD} COMMAND make_test_policy ${RCFD_TEST_RCFD} hopper rcfd DEPENDS make_test_policy)
  add_custom_target(rcfd_test_rcfd ALL DEPENDS ${RCFD_TEST_RCFD})
  set(RCFD_TEST_DT ${CMAKE_CURRENT_BINARY_DIR}/test_hopper_dt.rcfd)
  add_custom_command(OUTPUT ${RCFD_TEST_DT} COMMAND make_test_policy ${RCFD_TEST_DT} hopper dt DEPENDS make_test_policy)
  add_custom_target(rcfd_test_dt ALL DEPENDS ${RCFD_TEST_DT})
  set(RCFD_PRETRAINED ${RCFD_WORKSPACE_DIR}/bags/hopper-rcfd.rcfd)
  # the nodelet variant: under the sanitizers the (uninstrumented) nodelet host must preload the
  # ASan runtime before our plugin
  set(RCFD_NODELET_ENV "")
  if(RCFD_SANITIZE)
    execute_process(COMMAND ${CMAKE_CXX_COMPILER} -print-file-name=libasan.so OUTPUT_VARIABLE RCFD_LIBASAN
                    OUTPUT_STRIP_TRAILING_WHITESPACE)
    set(RCFD_NODELET_ENV "<env name=\"LD_PRELOAD\" value=\"${RCFD_LIBASAN}\"/>")
  endif()
  # what every rostest may launch or run
  set(RCFD_ROSTEST_DEPENDS rcfd sim_node policy_node fault_injector_node episode_monitor diagnosis_markers transition_recorder rcfd_nodelets
      rcfd_test_policy rcfd_test_rcfd rcfd_test_dt ${catkin_EXPORTED_TARGETS})

  # One entry per rostest: "<name>|<launch file in test/rcfd_ros>|<gtest source>|<roslaunch args>".
  # A .test.in is configured into the build tree first (@RCFD_TEST_POLICY@, @RCFD_TEST_RCFD@, @RCFD_TEST_DT@,
  # @RCFD_PRETRAINED@, @RCFD_NODELET_ENV@, @CMAKE_CURRENT_BINARY_DIR@). With a gtest source the
  # name is its target; without one the launch file runs a test binary of an entry above it (or
  # rostest's hztest) and the name only labels the entry. Args register a launch file again.
  set(RCFD_ROSTESTS
    # sim_node alone, driven through its topics and services
    "test_sim_node|sim_node.test|test_sim_node.cpp|"
    # the same with a /clock tick per four steps (~clock_every)
    "sim_node_clock_every|sim_node.test||clock_every:=4"
    # closed loop sim_node <-> policy_node with the test actor: actions, diagnosis, watchdog, bad inputs
    "test_serve|serve.test.in|test_serve.cpp|"
    # the same loop with an RCFD bundle: the runtime's diagnosis, repair and actions through ROS
    "test_serve_rcfd|serve_rcfd.test.in|test_serve_rcfd.cpp|"
    # the same loop with a Decision Transformer: context, return-to-go counted down by rcfd/reward
    "test_serve_dt|serve_dt.test.in|test_serve_dt.cpp|"
    # fault_injector_node through a real roscore: every fault kind, schedules, ground truth
    "test_fault_injector|fault_injector.test|test_fault_injector.cpp|"
    # live reconfiguration of policy_node, fault_injector_node and sim_node (dynamic_reconfigure)
    "test_reconfigure|reconfigure.test.in|test_reconfigure.cpp|"
    # the robot in rviz, headless: /tf of every link (truth and repaired ghost), the diagnosis markers
    "test_view|view.test.in|test_view.cpp|"
    # every node as a process of its own: a clean exit within a second of SIGINT or SIGTERM
    "test_node_signals|node_signals.test|test_node_signals.cpp|"
    # test_serve's checks with sim_node and policy_node as nodelets in one manager
    "serve_nodelet|serve_nodelet.test.in||"
    # test_serve_dt's checks in one nodelet manager (the state waits for its reward in one thread)
    "serve_dt_nodelet|serve_dt_nodelet.test.in||"
    # transition_recorder live and on `rosbag play` of a raw log, in both sim modes
    "test_recorder|recorder.test.in|test_recorder.cpp|"
    "recorder_realtime|recorder.test.in||mode:=realtime"
    # live faults with the shipped pretrained bundle: detection bound, repair on beats repair off
    "test_live_faults|live_faults.test.in|test_live_faults.cpp|"
    # a stuck sensor (thigh velocity frozen at the fault's onset, for the whole run): caught by the
    # runtime's stuck-channel check (per message recall 0.99; 0.01 before it). The per-channel F1
    # bound is lower: the whole observation is flagged with it (channel precision 0.64). Eight
    # episodes: the shipped policy's are short. Repair brings the faulted channel from 4.6 to
    # 0.07 RMS off the truth, yet the shipped bundle's return is lower with it (211 against 271
    # over five episodes), so no return gain is asked of it
    "live_faults_stuck|live_faults.test.in||episodes:=8 fault:=stuck fault_channel:=thigh_joint/velocity tag:=stuck min_f1:=0.5 return_gain:=false"
    # a biased sensor (thigh velocity +3 std from the 60th message on, about half-way through the
    # first episode, then for good) with ~latch_offsets: the offset is latched at its onset. An
    # episode's first state is not judged (no past), so a bias present from the first message on
    # shows no onset and is not caught
    "live_faults_bias|live_faults.test.in||fault:=bias fault_channel:=thigh_joint/velocity fault_magnitude:=3 fault_start:=60 latch_offsets:=true tag:=bias min_f1:=0.5 return_gain:=true"
    # offline inspection: rosbag play --clock of a JointState log through policy_node
    "test_replay_diagnosis|replay_diagnosis.test.in|test_replay_diagnosis.cpp|"
    # realtime mode: rostest's hztest on rcfd/command and joint_states at Hopper's 125 Hz
    "realtime_hz|realtime_hz.test.in||"
    # a robot that is not built in (the planar arm's URDF and spec): corrupt, train RCFD, serve under faults
    "test_any_robot|any_robot.test|test_any_robot.cpp|")
  set(RCFD_ROSTEST_TARGETS "")
  foreach(entry IN LISTS RCFD_ROSTESTS)
    string(REPLACE "|" ";" fields "${entry}")
    list(GET fields 1 launch)
    list(GET fields 2 source)
    list(GET fields 3 args)
    if(launch MATCHES "^(.*)\\.in$")
      set(launch_file ${CMAKE_CURRENT_BINARY_DIR}/${CMAKE_MATCH_1})
      configure_file(${RCFD_TEST_DIR}/${launch} ${launch_file} @ONLY)
    else()
      set(launch_file ${RCFD_TEST_DIR}/${launch})
    endif()
    separate_arguments(args UNIX_COMMAND "${args}")
    if(source)
      list(GET fields 0 target)
      add_rostest_gtest(${target} ${launch_file} ${RCFD_TEST_DIR}/${source})
      target_include_directories(${target} PRIVATE include ${catkin_INCLUDE_DIRS})
      target_link_libraries(${target} rcfd_nodes rcfd_ros_io ${catkin_LIBRARIES} nlohmann_json::nlohmann_json)
      target_compile_definitions(${target} PRIVATE RCFD_BIN="$<TARGET_FILE:rcfd>")
      add_dependencies(${target} ${RCFD_ROSTEST_DEPENDS})
      rcfd_apply_flags(${target})
      list(APPEND RCFD_ROSTEST_TARGETS ${target})
      if(args)
        add_rostest(${launch_file} ARGS ${args} DEPENDENCIES ${target})
      endif()
    else()
      add_rostest(${launch_file} ARGS ${args} DEPENDENCIES ${RCFD_ROSTEST_DEPENDS} ${RCFD_ROSTEST_TARGETS})
    endif()
  endforeach()

  target_compile_definitions(test_node_signals PRIVATE RCFD_SIM_NODE="$<TARGET_FILE:sim_node>"
    RCFD_POLICY_NODE="$<TARGET_FILE:policy_node>" RCFD_FAULT_NODE="$<TARGET_FILE:fault_injector_node>"
    RCFD_MONITOR_NODE="$<TARGET_FILE:episode_monitor>" RCFD_RECORDER_NODE="$<TARGET_FILE:transition_recorder>"
    RCFD_TEST_POLICY="${RCFD_TEST_POLICY}" RCFD_BARE_NODE="$<TARGET_FILE:ros_bench>"
    RCFD_MARKERS_NODE="$<TARGET_FILE:diagnosis_markers>" RCFD_HOPPER_URDF="${RCFD_WORKSPACE_DIR}/config/urdf/hopper.urdf")
  add_dependencies(test_node_signals ros_bench)
  target_compile_definitions(test_any_robot PRIVATE RCFD_NODE_DIR="$<TARGET_FILE_DIR:sim_node>"
    RCFD_WORKSPACE_DIR="${RCFD_WORKSPACE_DIR}" RCFD_SHIPPED_BUNDLE="${RCFD_WORKSPACE_DIR}/bags/hopper-rcfd.rcfd")
  catkin_add_gtest(test_ros_inline_queue ${RCFD_TEST_DIR}/test_inline_queue.cpp)
  target_include_directories(test_ros_inline_queue PRIVATE include ${catkin_INCLUDE_DIRS})
  target_link_libraries(test_ros_inline_queue ${catkin_LIBRARIES} gtest_main)
  rcfd_apply_flags(test_ros_inline_queue)
  catkin_add_gtest(test_ros_joint_state_map ${RCFD_TEST_DIR}/test_joint_state_map.cpp)
  target_link_libraries(test_ros_joint_state_map rcfd_ros_io ${catkin_LIBRARIES} gtest_main)
  rcfd_apply_flags(test_ros_joint_state_map)
  catkin_add_gtest(test_ros_sweep ${RCFD_TEST_DIR}/test_sweep.cpp)
  target_link_libraries(test_ros_sweep rcfd_sweep ${catkin_LIBRARIES} gtest_main)
  target_compile_definitions(test_ros_sweep PRIVATE RCFD_CONFIG_DIR="${RCFD_WORKSPACE_DIR}/config")
  rcfd_apply_flags(test_ros_sweep)
  # rcfd sweep as a user runs it: GNU parallel, a stop at any moment, a single-node Slurm cluster
  catkin_add_gtest(test_ros_sweep_cli ${RCFD_TEST_DIR}/test_sweep_cli.cpp TIMEOUT 600)
  target_link_libraries(test_ros_sweep_cli ${catkin_LIBRARIES} gtest_main)
  target_compile_definitions(test_ros_sweep_cli PRIVATE RCFD_BIN="$<TARGET_FILE:rcfd>" RCFD_WORKSPACE_DIR="${RCFD_WORKSPACE_DIR}"
                             RCFD_SLURM_SCRIPT="${RCFD_TEST_DIR}/slurm_local.sh")
  add_dependencies(test_ros_sweep_cli rcfd)
  rcfd_apply_flags(test_ros_sweep_cli)
  # the URDFs against the MuJoCo models, and the diagnosis markers' layout on them
  catkin_add_gtest(test_ros_urdf ${RCFD_TEST_DIR}/test_urdf.cpp)
  target_link_libraries(test_ros_urdf rcfd_nodes ${catkin_LIBRARIES} mujoco::mujoco gtest_main)
  target_compile_definitions(test_ros_urdf PRIVATE RCFD_CONFIG_DIR="${RCFD_WORKSPACE_DIR}/config")
  rcfd_apply_flags(test_ros_urdf)
  catkin_add_gtest(test_ros_bag_io ${RCFD_TEST_DIR}/test_bag_io.cpp)
  target_link_libraries(test_ros_bag_io rcfd_ros_io ${catkin_LIBRARIES} gtest_main)
  target_compile_definitions(test_ros_bag_io PRIVATE RCFD_CONFIG_DIR="${RCFD_WORKSPACE_DIR}/config")
  rcfd_apply_flags(test_ros_bag_io)
  # the fuzz targets (test/fuzz): their smoke run over the seeds, the regression inputs and fixed
  # mutations; the coverage-guided, sanitized run is make fuzz (test/fuzz/CMakeLists.txt, clang)
  set(RCFD_FUZZ_DIR ${RCFD_WORKSPACE_DIR}/test/fuzz)
  set(RCFD_FUZZ_PATHS RCFD_CONFIG_DIR="${RCFD_WORKSPACE_DIR}/config" RCFD_SHIPPED_BUNDLE="${RCFD_WORKSPACE_DIR}/bags/hopper-rcfd.rcfd")
  catkin_add_gtest(test_ros_fuzz_smoke ${RCFD_FUZZ_DIR}/test_fuzz_smoke.cpp ${RCFD_FUZZ_DIR}/fuzz_targets.cpp)
  target_include_directories(test_ros_fuzz_smoke PRIVATE include ${catkin_INCLUDE_DIRS})
  target_link_libraries(test_ros_fuzz_smoke rcfd_ros_io ${catkin_LIBRARIES} nlohmann_json::nlohmann_json gtest_main)
  target_compile_definitions(test_ros_fuzz_smoke PRIVATE ${RCFD_FUZZ_PATHS} RCFD_FUZZ_DIR="${RCFD_FUZZ_DIR}")
  rcfd_apply_flags(test_ros_fuzz_smoke)
  # writes the seed corpus: fuzz_corpus test/fuzz/corpus
  add_executable(fuzz_corpus ${RCFD_FUZZ_DIR}/make_corpus.cpp)
  target_include_directories(fuzz_corpus PRIVATE include ${catkin_INCLUDE_DIRS})
  target_link_libraries(fuzz_corpus rcfd_ros_io ${catkin_LIBRARIES})
  target_compile_definitions(fuzz_corpus PRIVATE ${RCFD_FUZZ_PATHS})
  rcfd_apply_flags(fuzz_corpus)
endif()
