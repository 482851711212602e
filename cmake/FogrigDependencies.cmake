# The libraries fogrig builds against, each with the Debian 12 package that provides it (the
# lists in scripts/packages-*.txt, installed by scripts/setup). Every one is looked for before any
# is required, so a configure on a machine that lacks several names all of them, by package, in
# one error instead of stopping at the first find_package.
#
# FOGRIG_BUILD_BENCHMARKS is AUTO by default: the benchmarks are built when Google Benchmark is
# found and left out (with a status line) when it is not. ON requires it (the release preset,
# which builds them for BENCHMARKS.md), OFF never looks for it.
set(fogrig_missing "")
macro(fogrig_need debian_package found_var)
  if(NOT ${found_var})
    list(APPEND fogrig_missing ${debian_package})
  endif()
endmacro()

find_package(PkgConfig QUIET)
fogrig_need(pkg-config PKG_CONFIG_FOUND)
if(PKG_CONFIG_FOUND)
  pkg_check_modules(MODBUS QUIET IMPORTED_TARGET libmodbus)
  pkg_check_modules(SERIALPORT QUIET IMPORTED_TARGET libserialport)
endif()
fogrig_need(libmodbus-dev MODBUS_FOUND)
fogrig_need(libserialport-dev SERIALPORT_FOUND)
find_package(Threads REQUIRED)  # the C library's own pthreads
find_package(Boost 1.74 QUIET)
fogrig_need(libboost-dev Boost_FOUND)
find_package(Eigen3 3.4 QUIET NO_MODULE)
fogrig_need(libeigen3-dev Eigen3_FOUND)
find_package(SQLite3 QUIET)
fogrig_need(libsqlite3-dev SQLite3_FOUND)
find_package(SQLiteCpp QUIET)
fogrig_need(libsqlitecpp-dev SQLiteCpp_FOUND)
find_package(CLI11 2.1 QUIET)
fogrig_need(libcli11-dev CLI11_FOUND)
find_package(tomlplusplus 3.3 QUIET)
fogrig_need(libtomlplusplus-dev tomlplusplus_FOUND)
find_package(nlohmann_json 3.11 QUIET)
fogrig_need(nlohmann-json3-dev nlohmann_json_FOUND)
find_package(spdlog 1.10 QUIET)
fogrig_need(libspdlog-dev spdlog_FOUND)

if(FOGRIG_BUILD_TESTS)
  find_package(GTest 1.12 QUIET)
  fogrig_need(libgtest-dev GTest_FOUND)
  if(GTest_FOUND AND NOT TARGET GTest::gmock)
    list(APPEND fogrig_missing libgmock-dev)
  endif()
endif()

string(TOUPPER "${FOGRIG_BUILD_BENCHMARKS}" fogrig_bench_mode)
set(FOGRIG_HAVE_BENCHMARKS OFF)
if(fogrig_bench_mode STREQUAL "AUTO")
  find_package(benchmark QUIET)
  if(benchmark_FOUND)
    set(FOGRIG_HAVE_BENCHMARKS ON)
  else()
    message(STATUS "fogrig: Google Benchmark not found (Debian: libbenchmark-dev), the "
                   "benchmarks are not built (FOGRIG_BUILD_BENCHMARKS=AUTO)")
  endif()
elseif(FOGRIG_BUILD_BENCHMARKS)  # ON, TRUE, 1, ...: asked for, so required
  find_package(benchmark QUIET)
  fogrig_need(libbenchmark-dev benchmark_FOUND)
  set(FOGRIG_HAVE_BENCHMARKS ON)
endif()

if(fogrig_missing)
  list(JOIN fogrig_missing " " fogrig_missing_text)
  message(FATAL_ERROR "fogrig needs these Debian packages, missing or unusable here: "
                      "${fogrig_missing_text}\n(`scripts/setup build` installs them; "
                      "`scripts/setup --check build` says which check fails)")
endif()
