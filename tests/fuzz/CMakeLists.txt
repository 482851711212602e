# Every fuzz target's corpus (seeds and regression inputs), replayed by the dev build with GCC's
# sanitizers through replay_main.cpp: one ctest test per target, label unit.
set(fogrig_fuzz_targets
  protocols/fuzz/fuzz_kvh_frame_parser.cpp|protocols/fuzz/corpus/kvh_frame_parser|fogrig::protocols
  protocols/fuzz/fuzz_kvh_command_parser.cpp|protocols/fuzz/corpus/kvh_command_parser|fogrig::protocols
  rig/fuzz/fuzz_plan_loader.cpp|rig/fuzz/corpus/plan_loader|fogrig::rig
  rig/fuzz/fuzz_http_request.cpp|rig/fuzz/corpus/http_request|fogrig::rig
  devices/fuzz/fuzz_description_loader.cpp|devices/fuzz/corpus/description_loader|fogrig::devices+fogrig::protocols
  devices/fuzz/fuzz_described_frame_parser.cpp|devices/fuzz/corpus/described_frame_parser|fogrig::devices+fogrig::protocols)
foreach(entry IN LISTS fogrig_fuzz_targets)
  string(REPLACE "|" ";" parts "${entry}")
  list(GET parts 0 src)
  list(GET parts 1 corpus)
  list(GET parts 2 lib)
  string(REPLACE "+" ";" lib "${lib}")   # several libraries: a+b
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name}_replay ${PROJECT_SOURCE_DIR}/${src} replay_main.cpp)
  target_link_libraries(${name}_replay PRIVATE ${lib} fogrig::warnings)
  # The HTTP target includes the monitor's private API header (rig/serve/api.hpp).
  target_include_directories(${name}_replay PRIVATE ${PROJECT_SOURCE_DIR}/rig)
  add_test(NAME FuzzReplay.${name} COMMAND ${name}_replay ${PROJECT_SOURCE_DIR}/${corpus})
  set_tests_properties(FuzzReplay.${name} PROPERTIES LABELS unit TIMEOUT 120)
endforeach()
