cmake_minimum_required(VERSION 3.25)
project(hrad VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "" FORCE)
endif()

option(HRAD_WERROR "Treat warnings as errors" OFF)
option(HRAD_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(HRAD_TESTS "Build the doctest suite" ON)
option(HRAD_FUZZ "Build libFuzzer targets (needs clang)" OFF)
option(HRAD_BENCH "Build benchmarks" ON)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(HradOptions)

find_package(glm CONFIG REQUIRED)
find_package(TBB CONFIG REQUIRED)
find_package(nlohmann_json CONFIG REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(Eigen3 CONFIG REQUIRED)
find_package(CGAL CONFIG REQUIRED)
find_package(embree 3 CONFIG REQUIRED)
find_package(OpenEXR CONFIG REQUIRED)
find_library(STB_LIBRARY NAMES stb REQUIRED)
find_path(STB_INCLUDE_DIR NAMES stb/stb_image_write.h REQUIRED)

# Executables land at the top of the build tree: build/hrad.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})

# Layers, each linking only the layers below it:
#   core -> light (photometric files, luminaires, sun and sky) -> scene
#   core -> image (OpenEXR, stb: image files, texture decoding)
#   core -> mesh (CGAL) -> scene (+ image) -> check
#   scene + mesh -> hierarchy -> visibility (Embree) -> radiosity -> render (+ image)
#   -> export (+ check) -> apps
#   core -> gltf (nlohmann-json): the one glTF writer of export and bake
add_subdirectory(src/core)
add_subdirectory(src/light)
add_subdirectory(src/image)
add_subdirectory(mesh)
add_subdirectory(src/scene)
add_subdirectory(src/check)
add_subdirectory(hierarchy)
add_subdirectory(src/visibility)
add_subdirectory(src/radiosity)
add_subdirectory(src/render)
add_subdirectory(src/gltf)
add_subdirectory(src/export)
add_subdirectory(src/bake)
add_subdirectory(apps/hrad)

if(HRAD_TESTS)
  enable_testing()
  find_package(doctest CONFIG REQUIRED)
  add_subdirectory(tests)
endif()
if(HRAD_BENCH)
  add_subdirectory(bench)
endif()
if(HRAD_FUZZ)
  add_subdirectory(fuzz)
endif()
