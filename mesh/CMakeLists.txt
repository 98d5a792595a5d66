# mesh: the only module that includes CGAL.
hrad_add_library(hrad_mesh
  SOURCES polygon2d.cpp intersect3d.cpp
  DEPS hrad_core
  PRIVATE_DEPS CGAL::CGAL)
