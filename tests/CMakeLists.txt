include(GoogleTest)

# Test support shared by the suites: child processes, temp dirs.
add_library(fogrig_test_support STATIC support/process.cpp)
target_include_directories(fogrig_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_compile_definitions(fogrig_test_support PRIVATE FOGRIG_BIN_DIR="${PROJECT_BINARY_DIR}/bin")
target_link_libraries(fogrig_test_support PUBLIC GTest::gtest PRIVATE fogrig::warnings)

# One precompiled header for every test program (REUSE_FROM below): GoogleTest, nlohmann/json and
# the standard headers the suites use are parsed once per build instead of in each of ~80 test
# files (gtest alone is ~2 s of each file's compile in the dev build, nlohmann ~3 s).
# The definitions here are the ones every suite has; the suites' others (Boost's, toml++'s,
# SQLite's) do not appear in these headers, so GCC accepts the header for all (-Winvalid-pch,
# an error under FOGRIG_WERROR, would say otherwise).
add_library(fogrig_test_pch OBJECT support/pch.cpp)
target_link_libraries(fogrig_test_pch PRIVATE GTest::gtest nlohmann_json::nlohmann_json
                                              fogrig::warnings)
target_compile_definitions(fogrig_test_pch PRIVATE FOGRIG_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                                   FOGRIG_BIN_DIR="${PROJECT_BINARY_DIR}/bin")
target_precompile_headers(fogrig_test_pch PRIVATE
  <gtest/gtest.h> <nlohmann/json.hpp>
  <algorithm> <chrono> <cmath> <cstdint> <filesystem> <fstream> <map> <memory> <optional>
  <sstream> <string> <string_view> <thread> <vector>)

# fogrig_add_tests(<target> LABEL <unit|integration> SOURCES ... LIBS ... [TIMEOUT s])
# One executable per folder and label; every TEST becomes a ctest test with that label.
function(fogrig_add_tests target)
  cmake_parse_arguments(T "" "LABEL;TIMEOUT" "SOURCES;LIBS;DEPENDS" ${ARGN})
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 60)
  endif()
  add_executable(${target} ${T_SOURCES})
  target_link_libraries(${target} PRIVATE ${T_LIBS} fogrig_test_support GTest::gtest_main GTest::gmock
                                          fogrig::warnings)
  target_compile_definitions(${target} PRIVATE FOGRIG_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                               FOGRIG_BIN_DIR="${PROJECT_BINARY_DIR}/bin")
  target_precompile_headers(${target} REUSE_FROM fogrig_test_pch)
  if(T_DEPENDS)
    add_dependencies(${target} ${T_DEPENDS})
  endif()
  gtest_discover_tests(${target}
    PROPERTIES LABELS ${T_LABEL} TIMEOUT ${T_TIMEOUT}
    DISCOVERY_TIMEOUT 30)
endfunction()

add_subdirectory(devices)
add_subdirectory(protocols)
add_subdirectory(filters)
add_subdirectory(drivers)
add_subdirectory(rig)
add_subdirectory(mocks)
add_subdirectory(serve)
add_subdirectory(fuzz)
add_subdirectory(scripts)
