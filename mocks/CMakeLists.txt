# fogrig::mocks: the simulated bench (fogrig-mock: a Modbus TCP/RTU rate table and a KVH FOG on a
# pty sharing one physics state), built on protocols/; never links the rig or the real drivers.
add_library(fogrig_mocks
  src/config.cpp
  src/turntable_sim.cpp
  src/gimbal.cpp
  src/fog_model.cpp
  src/bench.cpp
  src/fog_device.cpp
  src/pty_link.cpp
  src/modbus_slave.cpp
  src/modbus_servers.cpp
  src/truth_log.cpp
  src/fog_streamer.cpp
  src/control.cpp
  src/stop_signal.cpp
  src/runner.cpp)
add_library(fogrig::mocks ALIAS fogrig_mocks)
target_include_directories(fogrig_mocks PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(fogrig_mocks
  PUBLIC fogrig::protocols fogrig::driver_api
  PRIVATE fogrig::devices tomlplusplus::tomlplusplus spdlog::spdlog Threads::Threads
          fogrig::warnings)

add_executable(fogrig-mock app/main.cpp)
target_link_libraries(fogrig-mock PRIVATE fogrig::mocks CLI11::CLI11 fogrig::warnings)
set_target_properties(fogrig-mock PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

# The simulator runs in real time (tens of thousands of frames a second at high --speed), also in
# the sanitizer build the tests use: -O1 keeps ASan/UBSan's checks and makes the random number
# generation and the per-frame physics fast enough to keep up on a shared CI machine.
target_compile_options(fogrig_mocks PRIVATE $<$<CONFIG:Debug>:-O1>)
