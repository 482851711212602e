# serve/: the web monitor (HTTP + WebSocket on Beast, the JSON API, reports) and its page:
# monitor.cpp (the Monitor and its LiveSink side), live_data (buckets, the hand-off, live JSON),
# server.cpp (acceptor, Host check, broadcast), http_session.cpp, ws_session.cpp, api*.cpp.
# Included from rig/CMakeLists.txt (not add_subdirectory) so the generated assets.cpp is built
# by the fogrig_rig target of that directory.
#
# The page (serve/web: plain JS + uPlot from npm) is built here: `npm ci` from the committed
# lockfile into the build dir, then esbuild bundles it into one HTML file with JS and CSS
# inlined, which is embedded in the binary (no files served from disk, nothing fetched at run
# time). FOGRIG_WEB=OFF builds without npm: the API works, the page is a placeholder and
# `fogrig report` refuses.
option(FOGRIG_WEB "Build the monitor's web page (needs node and npm)" ON)
set(fogrig_web_src ${CMAKE_CURRENT_LIST_DIR}/web)
set(fogrig_web_dir ${CMAKE_CURRENT_BINARY_DIR}/web)
set(fogrig_page ${fogrig_web_dir}/dist/index.html)
set_property(GLOBAL PROPERTY FOGRIG_WEB_DIR ${fogrig_web_dir})

if(FOGRIG_WEB)
  find_program(FOGRIG_NODE node)
  find_program(FOGRIG_NPM npm)
  if(NOT FOGRIG_NODE OR NOT FOGRIG_NPM)
    message(FATAL_ERROR
      "FOGRIG_WEB=ON needs node and npm to build the monitor page (Debian: `scripts/setup build` "
      "installs nodejs and npm), or configure with -DFOGRIG_WEB=OFF to build without the page.")
  endif()
  set(fogrig_npm_stamp ${fogrig_web_dir}/node_modules/.package-lock.json)
  # npm_ci.cmake makes the folder and runs npm in it (no WORKING_DIRECTORY here: Make would cd
  # into it before anything created it), and names -DFOGRIG_WEB=OFF when the registry is out
  # of reach.
  add_custom_command(OUTPUT ${fogrig_npm_stamp}
    COMMAND ${CMAKE_COMMAND} -DNPM=${FOGRIG_NPM} -DSRC=${fogrig_web_src} -DDIR=${fogrig_web_dir}
            -P ${CMAKE_CURRENT_LIST_DIR}/npm_ci.cmake
    DEPENDS ${fogrig_web_src}/package.json ${fogrig_web_src}/package-lock.json
            ${CMAKE_CURRENT_LIST_DIR}/npm_ci.cmake
    COMMENT "npm ci (monitor page dependencies, from package-lock.json)")
  file(GLOB fogrig_web_sources CONFIGURE_DEPENDS ${fogrig_web_src}/src/*)
  add_custom_command(OUTPUT ${fogrig_page}
    COMMAND ${FOGRIG_NODE} ${fogrig_web_src}/build.mjs --src ${fogrig_web_src}/src
            --modules ${fogrig_web_dir}/node_modules --out ${fogrig_page}
    DEPENDS ${fogrig_web_sources} ${fogrig_web_src}/build.mjs ${fogrig_npm_stamp}
    COMMENT "Building the monitor page (esbuild)")
  set(fogrig_have_page true)
else()
  file(WRITE ${fogrig_page}.in
    "<!doctype html><html><head><meta charset=\"utf-8\"><title>fogrig monitor</title></head>"
    "<body><p>fogrig was built without the web page (FOGRIG_WEB=OFF). The JSON API is at "
    "<code>/api/runs</code>.</p><!--FOGRIG_DATA--></body></html>\n")
  configure_file(${fogrig_page}.in ${fogrig_page} COPYONLY)
  set(fogrig_have_page false)
endif()

add_custom_command(OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/serve_assets.cpp
  COMMAND ${CMAKE_COMMAND} -DINPUT=${fogrig_page} -DOUTPUT=${CMAKE_CURRENT_BINARY_DIR}/serve_assets.cpp
          -DHAVE_PAGE=${fogrig_have_page} -P ${CMAKE_CURRENT_LIST_DIR}/embed.cmake
  DEPENDS ${fogrig_page} ${CMAKE_CURRENT_LIST_DIR}/embed.cmake
  COMMENT "Embedding the monitor page")

target_sources(fogrig_rig PRIVATE
  serve/api.cpp
  serve/api_pool.cpp
  serve/live_data.cpp
  serve/server.cpp
  serve/http_session.cpp
  serve/ws_session.cpp
  serve/monitor.cpp
  serve/report.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/serve_assets.cpp)
set_source_files_properties(${CMAKE_CURRENT_BINARY_DIR}/serve_assets.cpp PROPERTIES
  INCLUDE_DIRECTORIES ${CMAKE_CURRENT_LIST_DIR})
# The four Beast files (acceptor, HTTP and WebSocket sessions, the monitor) instantiate the same
# Asio and Beast machinery: ~145 s of compile in the dev build one by one, 89 s as one unity batch.
# Each still compiles on its own; they keep their helpers out of anonymous namespaces.
set_source_files_properties(serve/server.cpp serve/http_session.cpp serve/ws_session.cpp
                            serve/monitor.cpp PROPERTIES UNITY_GROUP beast)
set_target_properties(fogrig_rig PROPERTIES UNITY_BUILD ON UNITY_BUILD_MODE GROUP)
target_link_libraries(fogrig_rig PRIVATE Threads::Threads)
