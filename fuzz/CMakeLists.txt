# libFuzzer targets for the scene and photometric file readers and for saved solutions
# (HRAD_FUZZ=ON, clang only):
#   CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DHRAD_FUZZ=ON -DHRAD_TESTS=OFF -DHRAD_BENCH=OFF
#   cmake --build build-fuzz --target hrad_fuzz_targets
#   mkdir -p build-fuzz/corpus-fuzz_obj   # new inputs go to the first directory, not the seeds
#   build-fuzz/fuzz_obj -max_total_time=20 build-fuzz/corpus-fuzz_obj fuzz/corpus/fuzz_obj
# Seeds for target T live in fuzz/corpus/T and, made at build time from the bundled scenes, in
# build-fuzz/seeds/T (what scripts/test.sh --ci passes). fuzz_solution needs no seed: it solves
# bundled and generated scenes at start-up and its inputs are edits of their solutions; its
# stored seeds are past findings (replayed at every run), and it finds more with long inputs from
# the start: -len_control=0 -max_len=512 (as scripts/test.sh runs it).
# Every hrad library the targets reach gets coverage instrumentation and ASan/UBSan; the targets
# link libFuzzer's main.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "HRAD_FUZZ=ON needs clang: configure with CXX=clang++")
endif()

# No vptr checks: CGAL's arrangement iterators (clipping, in the solution target) downcast list
# nodes to the faces that derive from them, which clang's check reports at every use
set(HRAD_FUZZ_FLAGS -fsanitize=address,undefined -fno-sanitize=vptr -fno-sanitize-recover=undefined
                    -fno-omit-frame-pointer -g)
foreach(lib hrad_core hrad_light hrad_mesh hrad_scene hrad_hierarchy hrad_visibility
            hrad_radiosity hrad_image hrad_render)
  target_compile_options(${lib} PRIVATE -fsanitize=fuzzer-no-link ${HRAD_FUZZ_FLAGS})
endforeach()

add_custom_target(hrad_fuzz_targets)
foreach(target fuzz_obj fuzz_mtl fuzz_json fuzz_gltf fuzz_photometry fuzz_solution)
  add_executable(${target} ${target}.cpp)
  if(target STREQUAL "fuzz_photometry")
    target_link_libraries(${target} PRIVATE hrad_light)
  elseif(target STREQUAL "fuzz_solution")
    target_link_libraries(${target} PRIVATE hrad_render)
    target_compile_definitions(${target} PRIVATE HRAD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  else()
    target_link_libraries(${target} PRIVATE hrad_scene)
  endif()
  target_compile_options(${target} PRIVATE -fsanitize=fuzzer ${HRAD_FUZZ_FLAGS})
  target_link_options(${target} PRIVATE -fsanitize=fuzzer ${HRAD_FUZZ_FLAGS})
  add_dependencies(hrad_fuzz_targets ${target})
endforeach()

# fuzz_mtl's seeds: the bundled scenes' MTL files
file(GLOB HRAD_SCENE_MTL ${PROJECT_SOURCE_DIR}/scenes/*/*.mtl)
set(HRAD_MTL_SEEDS ${CMAKE_BINARY_DIR}/seeds/fuzz_mtl)
add_custom_command(OUTPUT ${HRAD_MTL_SEEDS}/.stamp
                   COMMAND ${CMAKE_COMMAND} -E make_directory ${HRAD_MTL_SEEDS}
                   COMMAND ${CMAKE_COMMAND} -E copy ${HRAD_SCENE_MTL} ${HRAD_MTL_SEEDS}
                   COMMAND ${CMAKE_COMMAND} -E touch ${HRAD_MTL_SEEDS}/.stamp
                   DEPENDS ${HRAD_SCENE_MTL}
                   COMMENT "fuzz_mtl seeds from the bundled scenes")
add_custom_target(fuzz_mtl_seeds DEPENDS ${HRAD_MTL_SEEDS}/.stamp)
add_dependencies(hrad_fuzz_targets fuzz_mtl_seeds)
