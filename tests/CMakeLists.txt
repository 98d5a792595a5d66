# One doctest executable per module; each TEST_CASE becomes a ctest test.
include(${doctest_DIR}/doctest.cmake)

function(hrad_add_test name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE doctest::doctest ${ARGN})
  target_compile_definitions(${name} PRIVATE DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
                             HRAD_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             HRAD_BINARY_DIR="${PROJECT_BINARY_DIR}")
  doctest_discover_tests(${name} WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
endfunction()

hrad_add_test(test_core hrad_core)
hrad_add_test(test_mesh hrad_mesh)
hrad_add_test(test_scene hrad_scene)
hrad_add_test(test_check hrad_check)
hrad_add_test(test_formfactor hrad_radiosity)
hrad_add_test(test_solver hrad_radiosity)
hrad_add_test(test_shaft hrad_radiosity)
hrad_add_test(test_refinement hrad_radiosity)
hrad_add_test(test_extremes hrad_radiosity)
hrad_add_test(test_cluster hrad_radiosity)
hrad_add_test(test_render hrad_render)
hrad_add_test(test_toolbox hrad_radiosity)
find_package(assimp CONFIG REQUIRED)
hrad_add_test(test_export hrad_export assimp::assimp nlohmann_json::nlohmann_json)
hrad_add_test(test_bake hrad_bake assimp::assimp nlohmann_json::nlohmann_json)
hrad_add_test(test_cli hrad_core)
add_dependencies(test_cli hrad)
