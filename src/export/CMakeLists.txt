hrad_add_library(hrad_export
  SOURCES diagnostics.cpp leaf_mesh.cpp ply.cpp gltf.cpp links.cpp summary.cpp views.cpp
  DEPS hrad_radiosity hrad_check hrad_render hrad_image TBB::tbb
  PRIVATE_DEPS hrad_gltf nlohmann_json::nlohmann_json)
