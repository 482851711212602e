# fogrig::protocols: pure byte/register codecs (KVH gyro frames and commands, the turntable
# register map, Modbus framing, CRCs; and the description-driven codecs of any described table
# map or frame format, built on fogrig::device_model). No I/O, no Asio, no clock.
add_library(fogrig_protocols
  src/crc.cpp
  src/kvh_frame.cpp
  src/kvh_parser.cpp
  src/kvh_commands.cpp
  src/turntable_map.cpp
  src/turntable_codec.cpp
  src/modbus_adu.cpp
  src/described_frame.cpp
  src/described_commands.cpp
  src/described_table.cpp)
add_library(fogrig::protocols ALIAS fogrig_protocols)
target_include_directories(fogrig_protocols PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(fogrig_protocols PUBLIC fogrig::device_model PRIVATE fogrig::warnings)

if(FOGRIG_BUILD_FUZZERS AND CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  foreach(f kvh_frame_parser kvh_command_parser)
    add_executable(fuzz_${f} fuzz/fuzz_${f}.cpp)
    target_link_libraries(fuzz_${f} PRIVATE fogrig::protocols fogrig::warnings)
    target_link_options(fuzz_${f} PRIVATE -fsanitize=fuzzer)
    set_target_properties(fuzz_${f} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
  endforeach()
endif()
