# `npm ci` of the monitor page's dependencies into the build tree (cmake -P, from serve.cmake).
# -DNPM=/usr/bin/npm -DSRC=rig/serve/web -DDIR=<build>/rig/web
#
# A script rather than COMMANDs of the custom command: it makes DIR itself before npm runs in it
# (Make enters a custom command's WORKING_DIRECTORY before its first COMMAND, so that folder must
# exist already; only Ninja creates it), and when npm fails it says why in one line, naming
# -DFOGRIG_WEB=OFF. Nothing is checked beforehand: a build that can reach the registry pays
# nothing for the diagnosis.
file(MAKE_DIRECTORY "${DIR}")
file(COPY "${SRC}/package.json" "${SRC}/package-lock.json" DESTINATION "${DIR}")
execute_process(COMMAND "${NPM}" ci --no-audit --no-fund --loglevel=error
                WORKING_DIRECTORY "${DIR}"
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(out)
  message("${out}")
endif()
if(rc EQUAL 0)
  return()
endif()
message("${err}")
set(off "To build without the monitor's web page (the JSON API still works, `fogrig report` "
        "refuses), configure with -DFOGRIG_WEB=OFF.")
string(JOIN "" off ${off})
if(err MATCHES "ECONNREFUSED|ENOTFOUND|ETIMEDOUT|EAI_AGAIN|ECONNRESET|ENETUNREACH|EHOSTUNREACH|FetchError|network")
  execute_process(COMMAND "${NPM}" config get registry OUTPUT_VARIABLE registry
                  OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  message(FATAL_ERROR "npm ci could not reach the npm registry (${registry}) to fetch the "
                      "monitor page's packages (rig/serve/web/package-lock.json). ${off}")
endif()
message(FATAL_ERROR "npm ci failed (exit ${rc}) in ${DIR}; see the npm errors above. ${off}")
