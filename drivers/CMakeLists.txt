# fogrig::driver_api: the device interfaces (Turntable, Gyroscope), units, error codes and
# endpoints shared by the real drivers, the mocks' in-process fakes and the rig. Header-only; its
# types speak the register map and frame vocabulary of fogrig::protocols (fault and reject codes,
# telemetry blocks, parsed gyro samples), so it carries that dependency. It also holds the checks
# of user input that `fogrig` and `fogrig-mock` share (input_checks.hpp: numbers as text,
# documents as regular files of bounded size), because it is all the two have in common.
add_library(fogrig_driver_api INTERFACE)
add_library(fogrig::driver_api ALIAS fogrig_driver_api)
target_include_directories(fogrig_driver_api INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(fogrig_driver_api INTERFACE fogrig::protocols Boost::headers Threads::Threads)

# fogrig::drivers: the real devices (libmodbus turntable, libserialport/termios gyro) on Asio.
# Only the `fogrig` executable (and the driver tests) link this.
add_library(fogrig_drivers
  src/serial_ports.cpp
  src/serial_error.cpp
  src/serial_open.cpp
  src/serial_gyroscope.cpp
  src/gyro_decoder.cpp
  src/rate_meter.cpp
  src/modbus_error.cpp
  src/modbus_wire.cpp
  src/modbus_turntable.cpp)
add_library(fogrig::drivers ALIAS fogrig_drivers)
target_include_directories(fogrig_drivers PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(fogrig_drivers
  PUBLIC fogrig::driver_api
  PRIVATE fogrig::protocols fogrig::devices PkgConfig::MODBUS PkgConfig::SERIALPORT fogrig::warnings)
