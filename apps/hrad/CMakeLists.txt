add_executable(hrad main.cpp cmd_check.cpp cmd_solve.cpp cmd_render.cpp cmd_relight.cpp cmd_mesh.cpp cmd_bake.cpp solve_args.cpp camera_args.cpp outputs.cpp probe_grid.cpp)
target_link_libraries(hrad PRIVATE hrad_check hrad_radiosity hrad_render hrad_export hrad_bake CLI11::CLI11
                                   nlohmann_json::nlohmann_json)
