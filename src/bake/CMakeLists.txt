hrad_add_library(hrad_bake SOURCES atlas.cpp bake.cpp output.cpp view.cpp DEPS hrad_render
                     hrad_radiosity hrad_image TBB::tbb PRIVATE_DEPS hrad_gltf
                     nlohmann_json::nlohmann_json)
