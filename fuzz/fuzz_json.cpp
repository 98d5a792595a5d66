// libFuzzer target: arbitrary bytes as a JSON scene file (which may name the fixture's a.obj).
#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  hrad_fuzz::loadBytes(data, size, "fuzz.json");
  return 0;
}
