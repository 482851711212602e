# devices/: the description loader (every shipped description, and the errors a lab's own file
# gets), unit; the `fogrig devices` commands, and a frame format and a table map described in
# the tests and served by independent peers (a Python frame writer, pymodbus), integration.
fogrig_add_tests(fogrig_devices_tests LABEL unit
  SOURCES description_loader_test.cpp table_map_errors_test.cpp frame_format_errors_test.cpp
  LIBS fogrig::devices)

fogrig_add_tests(fogrig_devices_integration_tests LABEL integration
  SOURCES frame_writer_test.cpp table_peer_test.cpp cli_devices_test.cpp
  LIBS fogrig::devices fogrig::protocols PkgConfig::MODBUS
  DEPENDS fogrig)
