fogrig_add_tests(fogrig_cli_integration_tests LABEL integration
  SOURCES cli_decode_test.cpp cli_basic_test.cpp cli_filter_test.cpp cli_analysis_test.cpp
  LIBS fogrig::protocols fogrig::devices nlohmann_json::nlohmann_json
  DEPENDS fogrig fogrig-make-capture)

# plan/ and store/: plans, timeline, run store, recorder (unit); the plan and store commands,
# reading the database without fogrig, and the SIGKILL test (integration).
fogrig_add_tests(fogrig_rig_tests LABEL unit
  SOURCES plan_loader_test.cpp plan_timeline_test.cpp run_store_test.cpp run_recorder_test.cpp
          run_analysis_test.cpp
          runner_test.cpp step_machine_test.cpp
  LIBS fogrig::rig SQLiteCpp)
# The runner's parts (rig/run/*.hpp) are private to the library; their unit tests include them.
target_include_directories(fogrig_rig_tests PRIVATE ${PROJECT_SOURCE_DIR}/rig)
fogrig_add_tests(fogrig_rig_cli_tests LABEL integration TIMEOUT 180
  SOURCES cli_plan_test.cpp cli_store_test.cpp cli_run_analysis_test.cpp cli_bad_input_test.cpp
          cli_strict_input_test.cpp plan_golden_test.cpp
  LIBS SQLiteCpp nlohmann_json::nlohmann_json
  DEPENDS fogrig fogrig-make-run)

# run/: `fogrig run` end to end against fogrig-mock (accelerated), faults and SIGKILL; session/:
# a run's setup (rig::Session) with fake devices and with fogrig-mock.
fogrig_add_tests(fogrig_rig_run_tests LABEL integration TIMEOUT 120
  SOURCES cli_run_test.cpp session_test.cpp cli_table_device_test.cpp
  LIBS fogrig::rig SQLiteCpp nlohmann_json::nlohmann_json
  DEPENDS fogrig fogrig-mock)

# Issue 16: calibration against truth-configured mocks, logical runs, time bases, end to end
# (each case records a 3-minute plan at --speed 20).
fogrig_add_tests(fogrig_rig_calibration_e2e_tests LABEL integration TIMEOUT 300
  SOURCES cli_calibration_e2e_test.cpp
  LIBS fogrig::rig SQLiteCpp nlohmann_json::nlohmann_json
  DEPENDS fogrig fogrig-mock)

# Issue 19: the demo against fogrig-mock with each shipped gyro description (--gyro-device).
fogrig_add_tests(fogrig_rig_gyro_device_tests LABEL integration TIMEOUT 120
  SOURCES cli_run_gyro_devices_test.cpp
  LIBS SQLiteCpp
  DEPENDS fogrig fogrig-mock)
