cmake_minimum_required(VERSION 3.25)
project(granlab VERSION 0.1.0 LANGUAGES CXX)

# Release by default: the DEM core is only useful optimised.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(GRANLAB_CORE_ONLY "Build only the DEM core, its tests and benchmark (no gRPC/SQLite)" OFF)
option(GRANLAB_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(GRANLAB_NATIVE "Optimise for this machine's CPU (-march=native)" OFF)
option(GRANLAB_FUZZ "Build the libFuzzer targets (tests/fuzz) with ASan+UBSan; needs clang++" OFF)

add_compile_options(-Wall -Wextra -Wpedantic)
# sqrt may then compile to one instruction instead of a call that sets errno
# for negative arguments; nothing here reads errno after math, and results
# are unchanged (sqrt is correctly rounded either way).
add_compile_options(-fno-math-errno)
# `#pragma omp simd` marks loops whose iterations are independent (the force
# loop's first pass); no OpenMP runtime, no threads. Contraction into FMA is
# off so a kernel gives the same bits whichever ISA it was compiled for.
add_compile_options(-fopenmp-simd -ffp-contract=off)
# Rebuilds of several checkouts (worktrees, CI legs) reuse objects when ccache
# is installed; without it nothing changes.
find_program(GRANLAB_CCACHE ccache)
if(GRANLAB_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${GRANLAB_CCACHE})
endif()
if(GRANLAB_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(GRANLAB_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "GRANLAB_FUZZ needs clang: -DCMAKE_CXX_COMPILER=clang++ (deploy/setup.sh fuzz does it)")
  endif()
  # Everything instrumented for coverage and sanitizers; only the fuzz
  # targets link libFuzzer's main (tests/CMakeLists.txt).
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(GRANLAB_NATIVE)
  add_compile_options(-march=native)
endif()

# Provenance: the code version stored with every result is written at every
# build (common/version.cmake).

find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.11 CONFIG REQUIRED)
find_package(OpenSSL REQUIRED)
find_package(CLI11 CONFIG REQUIRED)

enable_testing()
find_package(GTest REQUIRED)
include(GoogleTest)

if(NOT GRANLAB_CORE_ONLY)
  find_package(Protobuf REQUIRED)          # module mode: Debian 12 ships no protobuf CMake config
  find_package(gRPC CONFIG REQUIRED)
  find_package(SQLite3 REQUIRED)
  find_package(spdlog CONFIG REQUIRED)
endif()

add_subdirectory(common)
add_subdirectory(dem)
add_subdirectory(worker)
if(NOT GRANLAB_CORE_ONLY)
  add_subdirectory(proto)
  add_subdirectory(rpc)
  foreach(dir server client)
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
      add_subdirectory(${dir})
    endif()
  endforeach()
  add_subdirectory(python)  # the Python client: stubs, package copy, pytest (label python)
endif()
add_subdirectory(tests)
