# Warning flags and sanitizers shared by every hrad target through hrad_options.
find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

add_library(hrad_options INTERFACE)
target_compile_options(hrad_options INTERFACE -Wall -Wextra -Wpedantic $<$<CXX_COMPILER_ID:GNU>:-Wshadow=local> -Wno-unused-parameter)
# hrad reads neither errno nor floating-point exception flags: without them the compiler may
# vectorise loops with square roots and guarded divisions (the form-factor kernels). Results
# are the same IEEE operations either way. No multiply-add contraction: the functions built for
# wider vector units too (HRAD_VECTOR_CLONES) then round exactly as the baseline build, and a
# solve gives the same bits on every machine.
target_compile_options(hrad_options INTERFACE -fno-math-errno -fno-trapping-math
                                              $<$<CXX_COMPILER_ID:GNU>:-ffp-contract=off>)
if(HRAD_WERROR)
  target_compile_options(hrad_options INTERFACE -Werror)
endif()
if(HRAD_SANITIZE)
  # GCC's flow analysis reports false maybe-uninitialized warnings inside CGAL and the standard
  # library once sanitizer instrumentation is inlined; the release build keeps the warning.
  target_compile_options(hrad_options INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer
                                                -fno-sanitize-recover=undefined
                                                $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>)
  target_link_options(hrad_options INTERFACE -fsanitize=address,undefined)
endif()

# hrad_add_library(name SOURCES ... DEPS ...): one library target of one layer.
function(hrad_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(${name} STATIC ${ARG_SOURCES})
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR})
  target_link_libraries(${name} PUBLIC hrad_options ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
endfunction()
