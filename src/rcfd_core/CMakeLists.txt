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

catkin_package(
  INCLUDE_DIRS include
  LIBRARIES rcfd_core
  CFG_EXTRAS rcfd_flags.cmake
  DEPENDS EIGEN3 ZLIB)

# the MJCF robot models, compiled into the library (config/mjcf/*.xml stay the source of truth)
set(RCFD_MJCF_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../../config/mjcf)
set(RCFD_GEN_DIR ${CMAKE_CURRENT_BINARY_DIR}/generated)
set(RCFD_MJCF_HEADER ${RCFD_GEN_DIR}/rcfd_mjcf_models.h)
add_custom_command(OUTPUT ${RCFD_MJCF_HEADER}
  COMMAND ${CMAKE_COMMAND} -DMJCF_DIR=${RCFD_MJCF_DIR} -DOUT=${RCFD_MJCF_HEADER} -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_mjcf.cmake
  DEPENDS ${RCFD_MJCF_DIR}/hopper.xml ${RCFD_MJCF_DIR}/walker2d.xml ${RCFD_MJCF_DIR}/halfcheetah.xml
          ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_mjcf.cmake
  COMMENT "Embedding MJCF robot models")

add_library(rcfd_core
  src/tape.cpp
  src/gemm.cpp
  src/layers.cpp
  src/optim.cpp
  src/bundle.cpp
  src/iql.cpp
  src/bench.cpp
  src/env.cpp
  src/eval.cpp
  src/dataset.cpp
  src/sac.cpp
  src/soft_actor.cpp
  src/collect.cpp
  src/offline.cpp
  src/train.cpp
  src/policy.cpp
  src/edac.cpp
  src/cql.cpp
  src/corrupt.cpp
  src/gcan.cpp
  src/rcfd.cpp
  src/analysis.cpp
  src/runtime.cpp
  ${RCFD_MJCF_HEADER})
target_include_directories(rcfd_core PUBLIC include PRIVATE ${RCFD_GEN_DIR})
target_link_libraries(rcfd_core PUBLIC Eigen3::Eigen OpenMP::OpenMP_CXX PRIVATE nlohmann_json::nlohmann_json ZLIB::ZLIB mujoco::mujoco yaml-cpp)
rcfd_apply_flags(rcfd_core)

install(TARGETS rcfd_core ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})
install(DIRECTORY include/rcfd_core/ DESTINATION ${CATKIN_PACKAGE_INCLUDE_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  set(RCFD_TEST_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../../test/rcfd_core)
  foreach(t tape_grad gemm layers optim bundle iql env sac train edac cql corrupt rcfd)
    catkin_add_gtest(test_core_${t} ${RCFD_TEST_DIR}/test_${t}.cpp)
    target_link_libraries(test_core_${t} rcfd_core gtest_main)
    rcfd_apply_flags(test_core_${t})
  endforeach()
  # the no-allocation proof counts malloc calls itself
  catkin_add_gtest(test_core_no_alloc ${RCFD_TEST_DIR}/test_no_alloc.cpp)
  target_link_libraries(test_core_no_alloc rcfd_core gtest_main)
  rcfd_apply_flags(test_core_no_alloc)
endif()
