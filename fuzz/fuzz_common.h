// Shared by the scene readers' libFuzzer targets: a private temp directory holding a fixed
// OBJ/MTL pair and an OBJ naming fuzz.mtl, and loadScene on the fuzzed bytes written to a file
// there. Only hrad::Error may escape loadScene;
// anything else (another exception, a crash, a sanitizer report) is a finding.
#pragma once

#include "scene/scene.h"

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

namespace hrad_fuzz {

// Files a fuzzed input may refer to: `mtllib a.mtl`, `usemtl light`, {"file": "a.obj"},
// {"uri": "a.bin"}.
// Removed when the fuzzer exits normally.
struct FixtureDir {
  std::string path;
  FixtureDir() {
    path = (std::filesystem::temp_directory_path() / "hrad-fuzz-XXXXXX").string();
    if (!mkdtemp(path.data())) std::abort();
    std::ofstream(path + "/a.mtl") << "newmtl white\nKd 0.5 0.5 0.5\nKs 0.1\n"
                                      "newmtl light\nKd 0.5\nKe 10 10 10\n";
    std::ofstream(path + "/a.obj") << "mtllib a.mtl\nusemtl light\nv 0 0 0\nv 1 0 0\nv 1 1 0\n"
                                      "v 0 1 0.5\nf 1 2 3 4\nusemtl white\nf -1 -2 -3\n";
    // A glTF buffer (fuzz_gltf): a lamp square (y = 2) and a floor square (y = 0), 4 float3
    // positions each, then their uint16 indices
    {
      const float p[24] = {-1,    0, -1,    -1,   0, 1,     1,    0, 1,    1,     0, -1,
                           -0.2f, 2, -0.2f, 0.2f, 2, -0.2f, 0.2f, 2, 0.2f, -0.2f, 2, 0.2f};
      const uint16_t i[6] = {0, 1, 2, 0, 2, 3};
      std::ofstream bin(path + "/a.bin", std::ios::binary);
      bin.write(reinterpret_cast<const char *>(p), sizeof p);
      bin.write(reinterpret_cast<const char *>(i), sizeof i);
    }
    // The OBJ whose MTL is fuzzed (fuzz_mtl): the materials of the bundled scenes' MTL files
    std::ofstream(path + "/m.obj")
        << "mtllib fuzz.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\n"
           "usemtl light\nf 1 2 3 4\nusemtl white\nf 1 5 6 2\nusemtl red\nf 4 3 6 5\n"
           "usemtl green\nf 1 4 5\nusemtl emitter\nf 2 3 6\nusemtl floor\nf 1 3 5\n";
  }
  ~FixtureDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
};

inline const std::string &fixtureDir() {
  static const FixtureDir dir;
  return dir.path;
}

// The fuzzed bytes as file `name` of the fixture, then the scene file `sceneFile` of the fixture
// (by default that file) loaded
inline void loadBytes(const uint8_t *data, size_t size, const char *name,
                      const char *sceneFile = nullptr) {
  const std::string path = fixtureDir() + "/" + name;
  {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char *>(data), static_cast<std::streamsize>(size));
  }
  try {
    hrad::Scene scene = hrad::loadScene(sceneFile ? fixtureDir() + "/" + sceneFile : path);
    (void)scene.totalArea();
    (void)scene.emittedPower();
  } catch (const hrad::Error &) {
    // Expected for malformed input.
  }
}

}  // namespace hrad_fuzz
