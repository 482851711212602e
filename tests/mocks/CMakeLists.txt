# The mock bench: its parts in process (unit), and the real fogrig-mock binary driven over Modbus
# TCP/RTU and its FOG pty (integration).
fogrig_add_tests(fogrig_mocks_tests LABEL unit
  SOURCES turntable_sim_test.cpp fog_model_test.cpp fog_device_test.cpp bench_test.cpp
          modbus_slave_test.cpp config_test.cpp control_test.cpp described_image_test.cpp
  LIBS fogrig::mocks fogrig::filters fogrig::devices)

fogrig_add_tests(fogrig_mocks_integration_tests LABEL integration TIMEOUT 120
  SOURCES mock_client.cpp mock_modbus_test.cpp mock_fog_test.cpp mock_cli_test.cpp
          mock_independent_test.cpp
  LIBS fogrig::protocols fogrig::filters PkgConfig::MODBUS Threads::Threads
  DEPENDS fogrig-mock)
