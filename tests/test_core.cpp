// Core utilities: the low-discrepancy sequences the visibility samples are drawn from.
#include <doctest/doctest.h>

#include "core/random.h"

#include <set>
#include <utility>

using namespace hrad;

TEST_CASE("radicalInverse2 and sobol2 form a (0,2)-sequence") {
  // Every block of 2^m consecutive points, starting at a multiple of 2^m, puts exactly one
  // point in each elementary interval [a 2^-j, (a + 1) 2^-j) x [b 2^-(m-j), (b + 1) 2^-(m-j)).
  // Indices run past the table of first values, and scrambles (XOR of the same bits in every
  // point) keep the property.
  for (uint32_t scramble : {0u, 0x9e3779b9u})
    for (int m = 1; m <= 7; ++m) {
      const uint32_t block = 1u << m;
      for (uint32_t start : {0u, block, 64u - (64u % block), 1000u * block})
        for (int j = 0; j <= m; ++j) {
          std::set<std::pair<uint32_t, uint32_t>> cells;
          for (uint32_t i = start; i < start + block; ++i) {
            const double u = radicalInverse2(i, scramble), v = sobol2(i, scramble ^ 0x5bd1e995u);
            REQUIRE(u >= 0.0);
            REQUIRE(u < 1.0);
            REQUIRE(v >= 0.0);
            REQUIRE(v < 1.0);
            cells.insert({uint32_t(u * double(1u << j)), uint32_t(v * double(1u << (m - j)))});
          }
          CHECK(cells.size() == block);
        }
    }
}

TEST_CASE("the tables of first values match the generators, across the tables' end") {
  for (uint32_t i = 0; i < 600; ++i) {
    CHECK(sobol2(i) == double(sobol2Bits(i)) * 0x1.0p-32);
    CHECK(radicalInverse2(i, 0x9e3779b9u) == double(reverseBits(i) ^ 0x9e3779b9u) * 0x1.0p-32);
  }
  // The radical inverse: 1/2, 1/4, 3/4, then 1/8 ...; bit reversal of the top bit and of all
  CHECK(radicalInverse2(1) == 0.5);
  CHECK(radicalInverse2(2) == 0.25);
  CHECK(radicalInverse2(3) == 0.75);
  CHECK(radicalInverse2(4) == 0.125);
  CHECK(reverseBits(0x80000000u) == 1u);
  CHECK(reverseBits(0x12345678u) == 0x1e6a2c48u);
  // Sobol's second dimension in index (not Gray-code) order: direction numbers 1/2, 3/4, 5/8
  const double expected[8] = {0.0, 0.5, 0.75, 0.25, 0.625, 0.125, 0.375, 0.875};
  for (uint32_t i = 0; i < 8; ++i) CHECK(sobol2(i) == expected[i]);
}
