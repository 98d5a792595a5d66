hrad_add_library(hrad_core
  SOURCES error.cpp log.cpp stats.cpp atomic_file.cpp cancel.cpp csv.cpp box_tree.cpp
  DEPS glm::glm TBB::tbb)
