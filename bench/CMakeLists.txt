# Benchmarks: built with the project, never run by ctest. See docs/benchmarks.md.
add_executable(bench_solver bench_solver.cpp)
target_link_libraries(bench_solver PRIVATE hrad_radiosity embree TBB::tbb)
target_compile_definitions(bench_solver PRIVATE HRAD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_executable(bench_relight bench_relight.cpp)
target_link_libraries(bench_relight PRIVATE hrad_radiosity)
target_compile_definitions(bench_relight PRIVATE HRAD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_executable(bench_load bench_load.cpp)
target_link_libraries(bench_load PRIVATE hrad_scene TBB::tbb)
