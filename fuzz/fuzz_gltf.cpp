// libFuzzer target: arbitrary bytes as a glTF file: a .glb when they start with its magic, else
// a .gltf (which may name the fixture's a.bin as a buffer).
#include "fuzz_common.h"

#include <cstring>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  const bool binary = size >= 4 && std::memcmp(data, "glTF", 4) == 0;
  hrad_fuzz::loadBytes(data, size, binary ? "fuzz.glb" : "fuzz.gltf");
  return 0;
}
