# Warnings live on an INTERFACE target linked PRIVATE by every fogrig target, so third-party
# headers (pulled in as -isystem by their imported targets) are not held to our flags.
add_library(fogrig_warnings INTERFACE)
add_library(fogrig::warnings ALIAS fogrig_warnings)
target_compile_options(fogrig_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Woverloaded-virtual
  -Wimplicit-fallthrough -Wcast-qual -Wformat=2 -Wundef
  $<$<BOOL:${FOGRIG_WERROR}>:-Werror>)
# The optimised build must be as silent as the debug one: CI builds it with FOGRIG_WERROR=ON
# (scripts/test, stage `make`). GCC 12's false positives are avoided in the code, never hidden by
# flags or pragmas: -Wrestrict from a literal chosen by a ternary and prefixed to a string,
# `(c ? "" : ", ") + s` (GCC PR105329; write `out.append(c ? "" : ", ").append(s)`), and
# -Warray-bounds from growing a one-element std::vector with insert (reserve first, as rtu_adu).

# Sanitizers must be applied to every translation unit and every link (a static library built
# without ASan inside an ASan executable gives false negatives; UBSan needs its runtime at link),
# so they are directory-wide options from here down, not per-target flags.
if(FOGRIG_SANITIZE)
  list(JOIN FOGRIG_SANITIZE "," _fogrig_san)
  add_compile_options(-fsanitize=${_fogrig_san} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${_fogrig_san})
  message(STATUS "fogrig: sanitizers ${_fogrig_san}")
endif()

# libFuzzer needs coverage instrumentation in the code under test (the libraries), not only in
# the fuzz target that links -fsanitize=fuzzer.
if(FOGRIG_BUILD_FUZZERS AND CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
