cmake_minimum_required(VERSION 3.16)
project(rcfd_core CXX)

find_package(catkin REQUIRED)
include(${CMAKE_CURRENT_SOURCE_DIR}/cmake/rcfd_flags.cmake)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.2 REQUIRED)
find_package(ZLIB REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(mujoco 2.2 REQUIRED)
find_package(yaml-cpp REQUIRED)

# what a package that finds rcfd_core must compile with (cmake/rcfd_core-abi.cmake.in), with this
# build's choice of RCFD_NATIVE filled in
configure_file(cmake/rcfd_core-abi.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/rcfd_core-abi.cmake @ONLY)

catkin_package(
  INCLUDE_DIRS include
  LIBRARIES rcfd_core
  CFG_EXTRAS rcfd_flags.cmake ${CMAKE_CURRENT_BINARY_DIR}/rcfd_core-abi.cmake
  DEPENDS EIGEN3 ZLIB)

# the built-in robots' specs and MJCF models, compiled into the library (config/robots/*.yaml and
# config/mjcf/*.xml stay the source of truth)
set(RCFD_CONFIG_SRC_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../../config)
set(RCFD_GEN_DIR ${CMAKE_CURRENT_BINARY_DIR}/generated)
set(RCFD_EMBED_HEADER ${RCFD_GEN_DIR}/rcfd_embedded_config.h)
set(RCFD_EMBEDDED)
foreach(robot hopper walker2d halfcheetah)
  list(APPEND RCFD_EMBEDDED ${RCFD_CONFIG_SRC_DIR}/robots/${robot}.yaml ${RCFD_CONFIG_SRC_DIR}/mjcf/${robot}.xml)
endforeach()
add_custom_command(OUTPUT ${RCFD_EMBED_HEADER}
  COMMAND ${CMAKE_COMMAND} -DCONFIG_DIR=${RCFD_CONFIG_SRC_DIR} -DOUT=${RCFD_EMBED_HEADER} -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_config.cmake
  DEPENDS ${RCFD_EMBEDDED} ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_config.cmake
  COMMENT "Embedding the built-in robot specs and models")

add_library(rcfd_core
  # autodiff: the tape, its ops and the matrix-product kernels
  src/autodiff/tape.cpp
  src/autodiff/tape_shape_ops.cpp
  src/autodiff/tape_backward.cpp
  src/autodiff/gemm.cpp
  src/autodiff/gemm_f32.cpp
  # nn, optim: layers and optimisers on the tape
  src/nn/layers.cpp
  src/nn/transformer.cpp
  src/optim/optim.cpp
  # data: datasets, corruption, model bundles
  src/data/bundle.cpp
  src/data/policy_bundle.cpp
  src/data/dataset.cpp
  src/data/corrupt.cpp
  # env: the MuJoCo robots and the evaluation loop
  src/env/robot_spec.cpp
  src/env/env.cpp
  src/env/eval.cpp
  src/env/urdf.cpp
  # algorithms: offline and online RL
  src/algorithms/iql.cpp
  src/algorithms/dt.cpp
  src/algorithms/offline.cpp
  src/algorithms/bc.cpp
  src/algorithms/sac.cpp
  src/algorithms/soft_actor.cpp
  src/algorithms/soft_critics.cpp
  src/algorithms/edac.cpp
  src/algorithms/cql.cpp
  # rcfd: the paper's method (CausalVAE, perturbation, GCAN, runtime)
  src/rcfd/dag.cpp
  src/rcfd/gcan.cpp
  src/rcfd/episode_index.cpp
  src/rcfd/transition_graph.cpp
  src/rcfd/robust_stats.cpp
  src/rcfd/calibration.cpp
  src/rcfd/action_check.cpp
  src/rcfd/gcan_training.cpp
  src/rcfd/repair.cpp
  src/rcfd/repair_metrics.cpp
  src/rcfd/joint.cpp
  src/rcfd/rcfd.cpp
  src/rcfd/runtime.cpp
  # serving: policies loaded from bundles
  src/serving/policy.cpp
  src/serving/onnx.cpp
  # pipeline: training and collection runs
  src/pipeline/collect.cpp
  src/pipeline/registry.cpp
  src/pipeline/rcfd_stage.cpp
  src/pipeline/train_config.cpp
  src/pipeline/train.cpp
  # analysis: metrics and benchmarks
  src/analysis/analysis.cpp
  src/analysis/bench.cpp
  ${RCFD_EMBED_HEADER})
target_include_directories(rcfd_core PUBLIC include PRIVATE ${RCFD_GEN_DIR})
target_link_libraries(rcfd_core PUBLIC Eigen3::Eigen OpenMP::OpenMP_CXX PRIVATE nlohmann_json::nlohmann_json ZLIB::ZLIB mujoco::mujoco yaml-cpp)
rcfd_apply_flags(rcfd_core)

install(TARGETS rcfd_core ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})
install(DIRECTORY include/rcfd_core/ DESTINATION ${CATKIN_PACKAGE_INCLUDE_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  set(RCFD_TEST_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../../test/rcfd_core)
  # one gtest binary per module: test/rcfd_core/<layer>/test_<module>.cpp
  foreach(t autodiff/tape_grad autodiff/seed autodiff/gemm autodiff/no_alloc nn/layers optim/optim data/bundle data/corrupt env/env env/robot_spec
            algorithms/iql algorithms/sac algorithms/edac algorithms/cql algorithms/dt rcfd/causal_vae rcfd/dag rcfd/gcan rcfd/joint rcfd/episode_index
            rcfd/runtime serving/policy pipeline/train pipeline/collect analysis/analysis)
    get_filename_component(dir ${t} DIRECTORY)
    get_filename_component(name ${t} NAME)
    catkin_add_gtest(test_core_${name} ${RCFD_TEST_DIR}/${dir}/test_${name}.cpp)
    target_include_directories(test_core_${name} PRIVATE ${RCFD_TEST_DIR}/support)
    target_link_libraries(test_core_${name} rcfd_core gtest_main)
    rcfd_apply_flags(test_core_${name})
  endforeach()
  target_compile_definitions(test_core_train PRIVATE RCFD_CONFIG_DIR="${CMAKE_CURRENT_SOURCE_DIR}/../../config")
  target_link_libraries(test_core_train yaml-cpp)
  target_compile_definitions(test_core_robot_spec PRIVATE RCFD_CONFIG_DIR="${CMAKE_CURRENT_SOURCE_DIR}/../../config")
  target_link_libraries(test_core_robot_spec mujoco::mujoco)
  # rcfd_core used by another package: its test builds test/rcfd_core/package/dependent against the devel space
  catkin_add_gtest(test_core_dependent ${RCFD_TEST_DIR}/package/test_dependent.cpp)
  target_link_libraries(test_core_dependent gtest_main)
  target_compile_definitions(test_core_dependent PRIVATE RCFD_DEPENDENT_DIR="${RCFD_TEST_DIR}/package/dependent"
    RCFD_DEVEL_DIR="${CATKIN_DEVEL_PREFIX}" RCFD_SHIPPED_BUNDLE="${CMAKE_CURRENT_SOURCE_DIR}/../../bags/hopper-rcfd.rcfd")
  add_dependencies(test_core_dependent rcfd_core)
  target_compile_definitions(test_core_policy PRIVATE RCFD_SHIPPED_BUNDLE="${CMAKE_CURRENT_SOURCE_DIR}/../../bags/hopper-rcfd.rcfd")
endif()
