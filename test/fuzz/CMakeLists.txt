# The libFuzzer build of the fuzz targets (make fuzz): clang, AddressSanitizer and
# UndefinedBehaviorSanitizer over rcfd_core and the bag readers of rcfd_ros, compiled here from
# their sources with coverage instrumentation; one binary fuzz_<target> per target. Needs the
# catkin build first (make build) for rcfd_msgs' generated headers in devel/include.
#   cmake -S test/fuzz -B build-fuzz -DCMAKE_CXX_COMPILER=clang++ -DRCFD_DEVEL_DIR=$PWD/devel
cmake_minimum_required(VERSION 3.16)
project(rcfd_fuzz CXX)

if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "test/fuzz needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE None)
endif()
set(RCFD_DEVEL_DIR "" CACHE PATH "the catkin devel space (rcfd_msgs' headers)")
if(NOT EXISTS ${RCFD_DEVEL_DIR}/include/rcfd_msgs/Transition.h)
  message(FATAL_ERROR "no rcfd_msgs headers in RCFD_DEVEL_DIR='${RCFD_DEVEL_DIR}': run make build first")
endif()

set(ROOT ${CMAKE_CURRENT_SOURCE_DIR}/../..)
get_filename_component(ROOT ${ROOT} ABSOLUTE)
find_package(catkin REQUIRED COMPONENTS roscpp rosbag std_msgs sensor_msgs)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.2 REQUIRED)
find_package(ZLIB REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(mujoco 2.2 REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(BZip2 REQUIRED)
find_library(ROSLZ4_LIBRARY roslz4 REQUIRED)

set(GEN_DIR ${CMAKE_CURRENT_BINARY_DIR}/generated)
set(EMBEDDED)
foreach(robot hopper walker2d halfcheetah)
  list(APPEND EMBEDDED ${ROOT}/config/robots/${robot}.yaml ${ROOT}/config/mjcf/${robot}.xml)
endforeach()
add_custom_command(OUTPUT ${GEN_DIR}/rcfd_embedded_config.h
  COMMAND ${CMAKE_COMMAND} -DCONFIG_DIR=${ROOT}/config -DOUT=${GEN_DIR}/rcfd_embedded_config.h
          -P ${ROOT}/src/rcfd_core/cmake/embed_config.cmake
  DEPENDS ${EMBEDDED} ${ROOT}/src/rcfd_core/cmake/embed_config.cmake)

set(SANITIZE -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
# Instrumented (coverage and sanitizers): the readers and what they call on outside input (bundles,
# datasets, the robot models, configs, the serving path, the RCFD runtime, the bag readers).
# The learning code behind the registry (autodiff, layers, optimisers, algorithms, the RCFD
# training stages, analysis) is linked, not fuzzed: plain -O2, which keeps the build short.
set(READERS data/bundle data/policy_bundle data/dataset data/corrupt env/robot_spec env/env serving/policy rcfd/runtime
    pipeline/train_config pipeline/registry)
set(FUZZED ${ROOT}/src/rcfd_ros/src/bag_io.cpp ${ROOT}/src/rcfd_ros/src/bag_check.cpp
  ${ROOT}/src/rcfd_ros/src/transition_assembler.cpp ${ROOT}/src/rcfd_ros/src/joint_state_map.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_targets.cpp)
foreach(r ${READERS})
  list(APPEND FUZZED ${ROOT}/src/rcfd_core/src/${r}.cpp)
endforeach()
file(GLOB CORE_SOURCES ${ROOT}/src/rcfd_core/src/*/*.cpp)
set(LINKED ${CORE_SOURCES})
list(REMOVE_ITEM LINKED ${FUZZED})

add_library(rcfd_fuzz_linked STATIC ${LINKED} ${GEN_DIR}/rcfd_embedded_config.h)
add_library(rcfd_fuzz_lib STATIC ${FUZZED} ${GEN_DIR}/rcfd_embedded_config.h)
foreach(lib rcfd_fuzz_linked rcfd_fuzz_lib)
  target_include_directories(${lib} PUBLIC ${ROOT}/src/rcfd_core/include ${ROOT}/src/rcfd_ros/include
    ${RCFD_DEVEL_DIR}/include ${catkin_INCLUDE_DIRS} PRIVATE ${GEN_DIR})
  target_compile_definitions(${lib} PUBLIC EIGEN_STACK_ALLOCATION_LIMIT=2097152
    PRIVATE RCFD_CONFIG_DIR="${ROOT}/config" RCFD_SHIPPED_BUNDLE="${ROOT}/bags/hopper-rcfd.rcfd")
  target_compile_options(${lib} PRIVATE -march=native -w)
endforeach()
target_compile_options(rcfd_fuzz_linked PRIVATE -O2 -g0)
target_compile_options(rcfd_fuzz_lib PRIVATE -O1 -gline-tables-only ${SANITIZE} -fsanitize=fuzzer-no-link)
target_link_libraries(rcfd_fuzz_linked PUBLIC ${catkin_LIBRARIES} Eigen3::Eigen OpenMP::OpenMP_CXX
  nlohmann_json::nlohmann_json ZLIB::ZLIB mujoco::mujoco yaml-cpp BZip2::BZip2 ${ROSLZ4_LIBRARY})
target_link_libraries(rcfd_fuzz_lib PUBLIC rcfd_fuzz_linked)
# the two libraries call each other: link the pair twice
target_link_libraries(rcfd_fuzz_linked PUBLIC rcfd_fuzz_lib)

foreach(t transition_bag raw_log bundle config joint_state)
  add_executable(fuzz_${t} fuzz_main.cpp)
  target_compile_definitions(fuzz_${t} PRIVATE RCFD_FUZZ_TARGET="${t}")
  target_compile_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(fuzz_${t} rcfd_fuzz_lib)
  target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer ${SANITIZE})
endforeach()
