# hierarchy: element quadtrees and links. No Embree, no CGAL (geometry comes from hrad_mesh).
hrad_add_library(hrad_hierarchy
  SOURCES hierarchy.cpp
  DEPS hrad_scene hrad_mesh)
