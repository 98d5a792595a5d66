# image: the only module that includes OpenEXR (and stb).
hrad_add_library(hrad_image
  SOURCES image.cpp exr.cpp png.cpp falsecolor.cpp texture_file.cpp
  DEPS hrad_core
  PRIVATE_DEPS OpenEXR::OpenEXR ${STB_LIBRARY})
target_include_directories(hrad_image PRIVATE ${STB_INCLUDE_DIR}/stb)
