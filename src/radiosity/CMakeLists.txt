hrad_add_library(hrad_radiosity
  SOURCES formfactor.cpp oracle.cpp solver.cpp probe.cpp
  DEPS hrad_hierarchy hrad_visibility TBB::tbb)
