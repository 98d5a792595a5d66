hrad_add_library(hrad_scene
  SOURCES scene.cpp obj_reader.cpp json_scene.cpp patches.cpp contacts.cpp textures.cpp texturing.cpp
          gltf_reader.cpp gltf_scene.cpp
  DEPS hrad_core hrad_light hrad_mesh hrad_image
  PRIVATE_DEPS nlohmann_json::nlohmann_json TBB::tbb)
