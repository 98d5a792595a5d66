// libFuzzer target: arbitrary bytes as the MTL file an OBJ names (mtllib fuzz.mtl, with usemtl of
// light, white, red,
// green, emitter and floor, the names of the bundled scenes' materials).
#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  hrad_fuzz::loadBytes(data, size, "fuzz.mtl", "m.obj");
  return 0;
}
