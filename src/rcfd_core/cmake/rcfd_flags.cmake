# Compiler flags shared by every rcfd target (also exported to rcfd_ros through CFG_EXTRAS).
# Chosen by measurement on the 2-core AVX-512 build machine (docs/engine.md, docs/results/engine-speed.md):
#  -O3 -march=native: Eigen sgemm 256^3 goes from 25 GFLOP/s (SSE2 default) to 93 GFLOP/s;
#  OpenMP on both cores: 231 GFLOP/s, on par with OpenBLAS (223), so no BLAS dependency.
# RCFD_ARCH picks the instruction set: native (the build machine's CPU, the default), x86-64-v3
# (AVX2 and FMA: the code an AVX2-only machine runs, built and timed on any newer one), x86-64-v4
# (AVX-512), or any other -march value; RCFD_NATIVE=OFF builds portable x86-64 binaries (slower).
# The bf16 kernels choose themselves at run time whatever the build. RCFD_SANITIZE=ON adds
# ASan+UBSan; RCFD_WERROR=ON makes warnings errors (CI).
option(RCFD_NATIVE "optimise for a CPU (-march=RCFD_ARCH)" ON)
set(RCFD_ARCH "native" CACHE STRING "-march of every rcfd target: native, x86-64-v3 (AVX2+FMA), x86-64-v4 (AVX-512)")
option(RCFD_SANITIZE "build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(RCFD_WERROR "treat compiler warnings as errors (the CI build: make test with CI=true)" OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

function(rcfd_apply_flags target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wno-unused-parameter -Wno-maybe-uninitialized)
  if(RCFD_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  # Eigen's GEMM blocks live on the stack up to this size, so products do not call malloc
  target_compile_definitions(${target} PUBLIC EIGEN_STACK_ALLOCATION_LIMIT=2097152)
  if(CMAKE_BUILD_TYPE STREQUAL "Release")
    target_compile_options(${target} PRIVATE -O3)
  endif()
  if(RCFD_NATIVE)
    target_compile_options(${target} PRIVATE -march=${RCFD_ARCH})
  endif()
  if(RCFD_SANITIZE)
    target_compile_options(${target} PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
    target_link_options(${target} PRIVATE -fsanitize=address,undefined)
  endif()
endfunction()
