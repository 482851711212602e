# The linker. GNU ld spends most of a debug build's link writing the sanitized executables'
# debug info (bin/fogrig is ~330 MB in the dev build): linking it took 16 s wall with ld.bfd and
# 7 s with lld (Debian 12 package `lld`, installed by scripts/setup). With 26 executables that is
# minutes of a clean build on 2 cores, so lld is used when the compiler can link with it;
# -DFOGRIG_LLD=OFF keeps the system default.
option(FOGRIG_LLD "Link with lld when it is available" ON)
if(FOGRIG_LLD)
  include(CheckLinkerFlag)
  check_linker_flag(CXX -fuse-ld=lld FOGRIG_HAVE_LLD)
  if(FOGRIG_HAVE_LLD)
    add_link_options(-fuse-ld=lld)
  else()
    message(STATUS "fogrig: lld not found, linking with the default linker")
  endif()
endif()
