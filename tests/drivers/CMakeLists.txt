# The drivers against tier-3 loopbacks (STYLE.md §3.9): an in-process libmodbus TCP slave on
# 127.0.0.1 and ptys / socketpairs fed by the test; plus an independent Modbus peer (pymodbus).
fogrig_add_tests(fogrig_drivers_tests LABEL unit
  SOURCES test_table.cpp modbus_turntable_test.cpp modbus_error_test.cpp serial_gyroscope_test.cpp
          rate_check_test.cpp described_confirm_test.cpp host_port_test.cpp
  LIBS fogrig::drivers fogrig::protocols fogrig::devices PkgConfig::MODBUS)
target_include_directories(fogrig_drivers_tests PRIVATE ${PROJECT_SOURCE_DIR}/drivers/src)

# Out-of-process peers and the manual tools: the pymodbus server, `fogrig table` against the
# loopback table, `fogrig gyro stream` on a pty, and everything against fogrig-mock.
fogrig_add_tests(fogrig_drivers_integration_tests LABEL integration TIMEOUT 120
  SOURCES test_table.cpp pymodbus_peer_test.cpp cli_tools_test.cpp mock_bench_test.cpp
  LIBS fogrig::drivers fogrig::protocols fogrig::devices PkgConfig::MODBUS
  DEPENDS fogrig fogrig-mock)

# The real bench (rig preset): read-only checks, skipped unless FOGRIG_GYRO_PORT /
# FOGRIG_TURNTABLE_PORT are set.
if(FOGRIG_HARDWARE_TESTS)
  fogrig_add_tests(fogrig_drivers_hardware_tests LABEL hardware TIMEOUT 120
    SOURCES hardware_test.cpp
    LIBS fogrig::drivers)
endif()
