hrad_add_library(hrad_render
  SOURCES camera.cpp importance.cpp render.cpp smooth.cpp
  DEPS hrad_radiosity hrad_image TBB::tbb)
