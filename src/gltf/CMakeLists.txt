# gltf: the glTF 2.0 writer of hrad_export and hrad_bake, a layer of its own so that neither links
# the other.
hrad_add_library(hrad_gltf
  SOURCES gltf.cpp
  DEPS hrad_core nlohmann_json::nlohmann_json)
