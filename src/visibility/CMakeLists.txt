# visibility: the only module that includes Embree.
hrad_add_library(hrad_visibility
  SOURCES visibility.cpp shaft.cpp
  DEPS hrad_scene hrad_mesh
  PRIVATE_DEPS embree)
