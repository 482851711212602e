cmake_minimum_required(VERSION 3.25)
project(fogrig VERSION 0.1.0 DESCRIPTION "FOG calibration rig controller" LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

# A plain `cmake -S . -B build` (no preset, no build type) builds optimised binaries: an empty
# CMAKE_BUILD_TYPE means no -O at all with single-config generators (Make, Ninja).
get_property(fogrig_multi_config GLOBAL PROPERTY GENERATOR_IS_MULTI_CONFIG)
if(NOT fogrig_multi_config AND NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Debug, Release, RelWithDebInfo or MinSizeRel" FORCE)
  message(STATUS "fogrig: no CMAKE_BUILD_TYPE given, building Release")
endif()

option(FOGRIG_BUILD_TESTS "Build the GoogleTest suites" ${PROJECT_IS_TOP_LEVEL})
set(FOGRIG_BUILD_BENCHMARKS AUTO CACHE STRING
    "Build the benchmark programs: AUTO (when Google Benchmark is found), ON (required), OFF")
set_property(CACHE FOGRIG_BUILD_BENCHMARKS PROPERTY STRINGS AUTO ON OFF)
option(FOGRIG_BUILD_FUZZERS "Build the libFuzzer targets (clang only)" OFF)
option(FOGRIG_HARDWARE_TESTS "Register tests that need a real table and gyro" OFF)
option(FOGRIG_WERROR "Treat warnings as errors" OFF)
set(FOGRIG_SANITIZE "" CACHE STRING "Sanitizers, a list: address;undefined")

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(FogrigWarnings)   # fogrig::warnings, and the sanitizers (directory-wide, see there)
include(FogrigVersion)    # fogrig::version: version + git revision, regenerated at build time
include(FogrigLinker)     # lld when available (link time of the debug build)

include(FogrigDependencies)  # every library, with the Debian package that provides it

add_subdirectory(devices)     # device descriptions: model, loader, shipped files (docs/devices.md)
add_subdirectory(protocols)
add_subdirectory(filters)
add_subdirectory(drivers)
add_subdirectory(mocks)
add_subdirectory(rig)
add_subdirectory(tests/tools)   # capture generator: used by the tests and the demo

if(FOGRIG_HAVE_BENCHMARKS)
  add_subdirectory(tests/bench)   # Google Benchmark programs (run from the release preset)
endif()

if(FOGRIG_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
