# scripts/: the setup script's checks (scripts/setup --check on lists made by the test).
add_test(NAME scripts.setup_check
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/setup_check_test.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(scripts.setup_check PROPERTIES LABELS unit TIMEOUT 60)
