# fogrig::rig: the application. plan/ (TOML plans, validation), run/ (runner, interlocks, live
# filters), store/ (SQLite run store), serve/ (HTTP/WebSocket monitor), cli/ (the subcommands).
# Sees only fogrig::driver_api; rig/app/main.cpp (the `fogrig` executable) links the real drivers.
add_library(fogrig_rig
  cli/register.cpp
  cli/gyro_options.cpp
  cli/cmd_ports.cpp
  cli/cmd_decode.cpp
  cli/cmd_selfcheck.cpp
  cli/cmd_filter.cpp
  cli/series_input.cpp
  cli/cmd_allan.cpp
  cli/cmd_calibrate.cpp
  cli/cmd_replicate.cpp
  cli/cmd_table.cpp
  cli/cmd_gyro.cpp)
add_library(fogrig::rig ALIAS fogrig_rig)
target_include_directories(fogrig_rig PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                       PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(fogrig_rig
  PUBLIC fogrig::driver_api fogrig::protocols fogrig::filters fogrig::devices CLI11::CLI11
  PRIVATE nlohmann_json::nlohmann_json fogrig::warnings)

add_executable(fogrig app/main.cpp)
target_link_libraries(fogrig PRIVATE fogrig::rig fogrig::drivers fogrig::version fogrig::warnings)
set_target_properties(fogrig PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

# plan/ (experiment plans: TOML loading, checks, timeline) and store/ (the SQLite run store).
target_sources(fogrig_rig PRIVATE
  plan/plan.cpp
  plan/plan_loader.cpp
  plan/steps/common.cpp
  plan/steps/registry.cpp
  plan/steps/rate.cpp
  plan/steps/position.cpp
  plan/steps/sine.cpp
  plan/steps/rest.cpp
  plan/steps/dwell.cpp
  plan/steps/wait.cpp
  plan/steps/ladder.cpp
  plan/steps/repeat.cpp
  plan/expand.cpp
  plan/checks/kinematics.cpp
  plan/checks/devices.cpp
  plan/checks/filters.cpp
  plan/timeline.cpp
  store/schema.cpp
  store/database.cpp
  store/runs.cpp
  store/samples.cpp
  store/export.cpp
  store/liveness.cpp
  store/run_recorder.cpp
  store/recorder_write.cpp
  store/recorder_checkpointer.cpp
  store/logical_run.cpp
  cli/store_options.cpp
  cli/cmd_plan.cpp
  cli/cmd_devices.cpp
  cli/cmd_runs.cpp
  cli/cmd_show.cpp
  cli/cmd_export.cpp
  cli/cmd_recover.cpp
  cli/cmd_migrate.cpp)
target_link_libraries(fogrig_rig PRIVATE tomlplusplus::tomlplusplus SQLiteCpp SQLite::SQLite3
                                         nlohmann_json::nlohmann_json)

if(FOGRIG_BUILD_FUZZERS AND CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  add_executable(fuzz_plan_loader fuzz/fuzz_plan_loader.cpp)
  target_link_libraries(fuzz_plan_loader PRIVATE fogrig::rig fogrig::warnings)
  target_link_options(fuzz_plan_loader PRIVATE -fsanitize=fuzzer)
  set_target_properties(fuzz_plan_loader PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
  add_executable(fuzz_http_request fuzz/fuzz_http_request.cpp)
  target_link_libraries(fuzz_http_request PRIVATE fogrig::rig fogrig::warnings)
  target_link_options(fuzz_http_request PRIVATE -fsanitize=fuzzer)
  set_target_properties(fuzz_http_request PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
endif()

# analysis/: analyses of stored runs (Allan, segment metrics, calibration, refilter); the JSON is
# what the CLI's --json prints and the monitor serves (run_analysis.hpp).
target_sources(fogrig_rig PRIVATE
  analysis/run_data.cpp
  analysis/allan_run.cpp
  analysis/segments_run.cpp
  analysis/calibration_run.cpp
  analysis/refilter.cpp
  cli/run_analysis_cli.cpp
  cli/cmd_segments.cpp
  cli/cmd_refilter.cpp)
target_link_libraries(fogrig_rig PUBLIC nlohmann_json::nlohmann_json)
# run/ (the runner: state machine, interlocks, live filters, terminal progress) and `fogrig run`.
target_sources(fogrig_rig PRIVATE
  run/runner.cpp
  run/filter_pipeline.cpp
  run/progress_sink.cpp
  cli/mock_bench.cpp
  cli/cmd_run.cpp)
target_link_libraries(fogrig_rig PRIVATE fogrig::version)

# serve/: the web monitor, `fogrig serve` and `fogrig report` (issue 8).
include(serve/serve.cmake)

# cli/: every subcommand includes CLI11, whose header-only code is ~14 s of each file's compile
# in the dev build (ASan + UBSan); built as two unity batches instead of 25 files, that is ~5
# CPU-minutes less per clean build. Each file still compiles on its own: shared helpers are in
# cli_util.hpp, not copied into anonymous namespaces (where a batch would see them twice).
get_target_property(fogrig_rig_sources fogrig_rig SOURCES)
set(fogrig_cli_i 0)
foreach(src IN LISTS fogrig_rig_sources)
  if(src MATCHES "^cli/.*\\.cpp$")
    math(EXPR fogrig_cli_g "${fogrig_cli_i} % 2")
    set_source_files_properties(${src} PROPERTIES UNITY_GROUP cli${fogrig_cli_g})
    math(EXPR fogrig_cli_i "${fogrig_cli_i} + 1")
  endif()
endforeach()
set_target_properties(fogrig_rig PROPERTIES UNITY_BUILD ON UNITY_BUILD_MODE GROUP)
