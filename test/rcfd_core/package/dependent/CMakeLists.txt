# A user's package that depends on rcfd_core the usual catkin way (no rcfd flags of its own): built
# and run by test_dependent.cpp against the devel space.
cmake_minimum_required(VERSION 3.16)
project(rcfd_dependent_check CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(catkin REQUIRED COMPONENTS rcfd_core)
include_directories(${catkin_INCLUDE_DIRS})
add_executable(dependent main.cpp)
target_link_libraries(dependent ${catkin_LIBRARIES})
