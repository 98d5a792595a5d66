# mesh: the only module that includes CGAL.
hrad_add_library(hrad_mesh
  SOURCES polygon2d.cpp intersect3d.cpp
  DEPS hrad_core
  PRIVATE_DEPS CGAL::CGAL TBB::tbb)
# CGAL's Arrangement iterators (used by Boolean_set_operations_2) downcast in a way UBSan's vptr
# check rejects although the objects have the derived type (CGAL issues #5241, #9140).
# Source-file options come after the target's -fsanitize flags, so this one takes effect.
if(HRAD_SANITIZE)
  set_source_files_properties(polygon2d.cpp intersect3d.cpp PROPERTIES COMPILE_OPTIONS -fno-sanitize=vptr)
endif()
