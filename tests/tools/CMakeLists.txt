# fogrig-make-capture: writes a synthetic raw gyro capture with known corruption, and prints the
# counters a correct parser must report. Used by the decode tests and the demo.
add_executable(fogrig-make-capture make_capture.cpp)
target_link_libraries(fogrig-make-capture PRIVATE fogrig::protocols CLI11::CLI11 fogrig::warnings)
set_target_properties(fogrig-make-capture PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

# fogrig-make-run: records a synthetic run (following a plan) through the run store, for the
# store commands' tests and the crash (SIGKILL) test.
add_executable(fogrig-make-run make_run.cpp)
target_link_libraries(fogrig-make-run PRIVATE fogrig::rig fogrig::version CLI11::CLI11 fogrig::warnings)
set_target_properties(fogrig-make-run PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

# fogrig-live-demo: a web monitor fed by a synthetic live run, for the browser test and the
# monitor's CPU benchmark (scripts/bench-monitor).
add_executable(fogrig-live-demo live_demo.cpp)
target_link_libraries(fogrig-live-demo PRIVATE fogrig::rig CLI11::CLI11 fogrig::warnings)
set_target_properties(fogrig-live-demo PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
