fogrig_add_tests(fogrig_protocols_tests LABEL unit
  SOURCES crc_test.cpp kvh_frame_test.cpp kvh_parser_test.cpp kvh_commands_test.cpp
          turntable_map_test.cpp turntable_codec_test.cpp modbus_adu_test.cpp
          described_frame_test.cpp described_commands_test.cpp described_table_test.cpp
  LIBS fogrig::protocols fogrig::devices)
