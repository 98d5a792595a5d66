hrad_add_library(hrad_radiosity
  SOURCES formfactor.cpp oracle.cpp cluster.cpp cluster_links.cpp refine.cpp gather.cpp energy.cpp
          importance.cpp
          solver.cpp direct.cpp direct_solve.cpp probe.cpp shooting.cpp exact.cpp solution_file.cpp
          light_groups.cpp
  DEPS hrad_hierarchy hrad_visibility TBB::tbb
  PRIVATE_DEPS Eigen3::Eigen)
