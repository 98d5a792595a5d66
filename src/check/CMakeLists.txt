hrad_add_library(hrad_check
  SOURCES check.cpp sight.cpp
  DEPS hrad_scene hrad_mesh
  PRIVATE_DEPS nlohmann_json::nlohmann_json TBB::tbb)
