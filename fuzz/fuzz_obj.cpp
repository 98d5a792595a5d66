// libFuzzer target: arbitrary bytes as an OBJ file (which may name the fixture's a.mtl).
#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  hrad_fuzz::loadBytes(data, size, "fuzz.obj");
  return 0;
}
