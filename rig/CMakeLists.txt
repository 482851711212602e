# fogrig::rig: the application. plan/ (TOML plans, validation), run/ (runner, interlocks, live
# filters), store/ (SQLite run store), analysis/ (analyses and views of stored runs), serve/
# (HTTP/WebSocket monitor), session/ (a run's setup: database, resume, mock bench, devices,
# monitor). Sees only fogrig::driver_api. The subcommands (cli/) and rig/app/main.cpp are the
# `fogrig` executable, which alone links the real drivers and CLI11.
add_library(fogrig_rig)
add_library(fogrig::rig ALIAS fogrig_rig)
target_include_directories(fogrig_rig PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                       PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(fogrig_rig
  PUBLIC fogrig::driver_api fogrig::protocols fogrig::filters fogrig::devices
  PRIVATE nlohmann_json::nlohmann_json fogrig::warnings)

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
  plan/checks/table_device.cpp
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
  store/logical_run.cpp)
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
  analysis/run_views.cpp)
target_link_libraries(fogrig_rig PUBLIC nlohmann_json::nlohmann_json)
# run/ (the runner: the step machine and its parts, the Asio shell, live filters, terminal progress).
target_sources(fogrig_rig PRIVATE
  run/runner.cpp
  run/runner_devices.cpp
  run/step_machine.cpp
  run/interlock_supervisor.cpp
  run/sample_gate.cpp
  run/run_recording.cpp
  run/stall_watch.cpp
  run/command_hints.cpp
  run/filter_pipeline.cpp
  run/progress_sink.cpp)
target_link_libraries(fogrig_rig PRIVATE fogrig::version)

# session/: a run's setup around the runner (session.hpp): what `fogrig run` and the tests use.
target_sources(fogrig_rig PRIVATE
  session/session.cpp
  session/mock_bench.cpp)

# serve/: the web monitor, `fogrig serve` and `fogrig report` (issue 8).
include(serve/serve.cmake)

# cli/ and app/: the `fogrig` executable, its subcommands (thin: parse, call the library, print).
# CLI11 is the executable's alone (PRIVATE); what the subcommands share with the library (the
# JSON forms of stored runs, a run's session) is in the library.
add_executable(fogrig
  app/main.cpp
  cli/register.cpp
  cli/gyro_options.cpp
  cli/device_option.cpp
  cli/cmd_ports.cpp
  cli/cmd_decode.cpp
  cli/cmd_selfcheck.cpp
  cli/cmd_filter.cpp
  cli/series_input.cpp
  cli/cmd_allan.cpp
  cli/cmd_calibrate.cpp
  cli/cmd_replicate.cpp
  cli/cmd_table.cpp
  cli/cmd_gyro.cpp
  cli/store_options.cpp
  cli/cmd_plan.cpp
  cli/cmd_devices.cpp
  cli/cmd_runs.cpp
  cli/cmd_show.cpp
  cli/cmd_export.cpp
  cli/cmd_recover.cpp
  cli/cmd_migrate.cpp
  cli/run_analysis_cli.cpp
  cli/cmd_segments.cpp
  cli/cmd_refilter.cpp
  cli/cmd_run.cpp
  cli/cmd_serve.cpp
  cli/cmd_report.cpp)
target_link_libraries(fogrig PRIVATE fogrig::rig fogrig::drivers fogrig::version CLI11::CLI11
                                     nlohmann_json::nlohmann_json fogrig::warnings)
set_target_properties(fogrig PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

# Every subcommand includes CLI11, whose header-only code is ~14 s of each file's compile in the
# dev build (ASan + UBSan); built as two unity batches instead of 25 files, that is ~5
# CPU-minutes less per clean build. Each file still compiles on its own: shared helpers are in
# cli_util.hpp, not copied into anonymous namespaces (where a batch would see them twice).
get_target_property(fogrig_cli_sources fogrig SOURCES)
set(fogrig_cli_i 0)
foreach(src IN LISTS fogrig_cli_sources)
  if(src MATCHES "^cli/.*\\.cpp$")
    math(EXPR fogrig_cli_g "${fogrig_cli_i} % 2")
    set_source_files_properties(${src} PROPERTIES UNITY_GROUP cli${fogrig_cli_g})
    math(EXPR fogrig_cli_i "${fogrig_cli_i} + 1")
  endif()
endforeach()
set_target_properties(fogrig PROPERTIES UNITY_BUILD ON UNITY_BUILD_MODE GROUP)
