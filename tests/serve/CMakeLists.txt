# serve/: the web monitor. API and wire tests against a fogrig-make-run database; the real-browser
# test (headless Chromium + playwright-core, label integration) is registered below.
fogrig_add_tests(fogrig_serve_tests LABEL integration
  SOURCES api_test.cpp monitor_test.cpp
  LIBS fogrig::rig nlohmann_json::nlohmann_json Boost::headers
  DEPENDS fogrig-make-run)
target_include_directories(fogrig_serve_tests PRIVATE ${PROJECT_SOURCE_DIR}/rig)
# The monitor's limits under load and abuse (issue 15 §4): a big database made once per suite,
# `fogrig serve` and `fogrig run --mock --monitor` as children.
fogrig_add_tests(fogrig_serve_limits_tests LABEL integration TIMEOUT 240
  SOURCES monitor_limits_test.cpp
  LIBS fogrig::rig nlohmann_json::nlohmann_json Boost::headers
  DEPENDS fogrig-make-run fogrig fogrig-mock)

get_property(fogrig_web_dir GLOBAL PROPERTY FOGRIG_WEB_DIR)
if(FOGRIG_WEB)
  find_program(FOGRIG_CHROMIUM NAMES chromium chromium-browser)
  if(FOGRIG_CHROMIUM)
    add_test(NAME serve.browser
      COMMAND ${FOGRIG_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/browser_test.mjs
              --bin ${PROJECT_BINARY_DIR}/bin --modules ${fogrig_web_dir}/node_modules
              --chromium ${FOGRIG_CHROMIUM} --source ${PROJECT_SOURCE_DIR}
              --artifacts ${PROJECT_BINARY_DIR}/artifacts)
    set_tests_properties(serve.browser PROPERTIES LABELS integration TIMEOUT 180)
  else()
    # Registered anyway, as a failing test: a test dependency that is missing must fail the
    # suite (and CI), not leave it green with one test fewer.
    message(WARNING "chromium not found: the monitor's browser test (serve.browser) will fail "
                    "(scripts/setup test installs chromium; then re-run cmake)")
    add_test(NAME serve.browser COMMAND sh -c "echo 'serve.browser: chromium was not found when \
cmake ran: install it (scripts/setup test) and re-run cmake' >&2; exit 1")
    set_tests_properties(serve.browser PROPERTIES LABELS integration)
  endif()
endif()
