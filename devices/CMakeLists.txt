# devices/: device descriptions (docs/devices.md). Two targets, so that the wire codecs stay
# free of file and TOML code:
# - fogrig::device_model: the description model (table maps, frame formats, units, roles) and
#   the neutral decoded readings. Pure data, no I/O; protocols/ builds its codecs on it.
# - fogrig::devices: loading and checking description files (toml++, FILE:LINE:COLUMN
#   diagnostics through the position-aware TOML reader the plan loader shares), and the shipped
#   descriptions of drivers/descriptions/, embedded in every executable that links it.
add_library(fogrig_device_model
  src/diagnostics.cpp
  src/units.cpp
  src/value_types.cpp
  src/table_map.cpp
  src/frame_format.cpp
  src/readings.cpp)
add_library(fogrig::device_model ALIAS fogrig_device_model)
target_include_directories(fogrig_device_model PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(fogrig_device_model PRIVATE fogrig::warnings)

file(GLOB fogrig_shipped_descriptions CONFIGURE_DEPENDS
  RELATIVE ${PROJECT_SOURCE_DIR}
  ${PROJECT_SOURCE_DIR}/drivers/descriptions/tables/*.toml
  ${PROJECT_SOURCE_DIR}/drivers/descriptions/gyros/*.toml)
list(SORT fogrig_shipped_descriptions)
set(fogrig_shipped_abs "")
foreach(rel IN LISTS fogrig_shipped_descriptions)
  list(APPEND fogrig_shipped_abs ${PROJECT_SOURCE_DIR}/${rel})
endforeach()
# "|" separates the files on the command line (a ";" would end the shell command).
string(REPLACE ";" "|" fogrig_shipped_arg "${fogrig_shipped_descriptions}")
set(fogrig_shipped_cpp ${CMAKE_CURRENT_BINARY_DIR}/shipped_descriptions.cpp)
add_custom_command(OUTPUT ${fogrig_shipped_cpp}
  COMMAND ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR}
          "-DFILES=${fogrig_shipped_arg}" -DOUTPUT=${fogrig_shipped_cpp}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_descriptions.cmake
  DEPENDS ${fogrig_shipped_abs} ${CMAKE_CURRENT_SOURCE_DIR}/embed_descriptions.cmake
  COMMENT "Embedding the shipped device descriptions"
  VERBATIM)

add_library(fogrig_devices
  src/toml_reader.cpp
  src/load_common.cpp
  src/load_table.cpp
  src/load_frame.cpp
  src/description.cpp
  src/summary.cpp
  ${fogrig_shipped_cpp})
add_library(fogrig::devices ALIAS fogrig_devices)
target_include_directories(fogrig_devices PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(fogrig_devices
  PUBLIC fogrig::device_model tomlplusplus::tomlplusplus
  PRIVATE fogrig::warnings)

if(FOGRIG_BUILD_FUZZERS AND CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  foreach(f description_loader described_frame_parser)
    add_executable(fuzz_${f} fuzz/fuzz_${f}.cpp)
    target_link_libraries(fuzz_${f} PRIVATE fogrig::devices fogrig::protocols fogrig::warnings)
    target_link_options(fuzz_${f} PRIVATE -fsanitize=fuzzer)
    set_target_properties(fuzz_${f} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
  endforeach()
endif()
