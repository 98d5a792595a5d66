// Deterministic hashing and low-discrepancy sequences.
//
// Sample positions are derived from element ids and sample indices only, never from a global
// generator, so a run gives the same results for any thread count and any visiting order.
#pragma once

#include <array>
#include <cstdint>

namespace hrad {

inline uint64_t mixBits(uint64_t v) {
  v ^= v >> 31;
  v *= 0x7fb5d329728ea185ull;
  v ^= v >> 27;
  v *= 0x81dadef4bc2dd44dull;
  v ^= v >> 33;
  return v;
}

inline uint64_t hashIds(uint64_t a, uint64_t b = 0, uint64_t c = 0) {
  return mixBits(a * 0x9e3779b97f4a7c15ull ^ mixBits(b + 0x632be59bd9b4e019ull) ^
                 mixBits(c * 0xd6e8feb86659fd93ull + 1));
}

// A uniform double in [0, 1) from a 64-bit hash.
inline double hashToUnit(uint64_t h) {
  return double(h >> 11) * 0x1.0p-53;
}

// The base-2 radical inverse's bits (van der Corput): i with its 32 bits reversed.
constexpr uint32_t reverseBits(uint32_t i) {
  i = (i << 16) | (i >> 16);
  i = ((i & 0x00ff00ffu) << 8) | ((i & 0xff00ff00u) >> 8);
  i = ((i & 0x0f0f0f0fu) << 4) | ((i & 0xf0f0f0f0u) >> 4);
  i = ((i & 0x33333333u) << 2) | ((i & 0xccccccccu) >> 2);
  i = ((i & 0x55555555u) << 1) | ((i & 0xaaaaaaaau) >> 1);
  return i;
}

// Sobol's second dimension, unscrambled, as 32 bits.
constexpr uint32_t sobol2Bits(uint32_t i) {
  uint32_t v = 1u << 31, r = 0;
  for (; i; i >>= 1, v ^= v >> 1)
    if (i & 1) r ^= v;
  return r;
}

namespace detail {
// Both sequences' first values, looked up: visibility samples use indices below 256, and
// computing them costs more than the rest of drawing a sample (the bit reversal's dozen
// dependent operations, Sobol's data-dependent branches)
template <uint32_t (*F)(uint32_t)>
constexpr std::array<uint32_t, 256> bitsTable() {
  std::array<uint32_t, 256> t{};
  for (uint32_t i = 0; i < t.size(); ++i) t[i] = F(i);
  return t;
}
inline constexpr std::array<uint32_t, 256> kReverseTable = bitsTable<reverseBits>();
inline constexpr std::array<uint32_t, 256> kSobol2Table = bitsTable<sobol2Bits>();

// 32 bits as a fraction of 2^32: double(b) * 2^-32, exactly (both steps are exact), through a
// signed conversion, which vector units have
inline double bitsToUnit(uint32_t b) {
  return (double(int32_t(b ^ 0x80000000u)) + 2147483648.0) * 0x1.0p-32;
}
}  // namespace detail

// The indices whose values are looked up. The *Small functions take only those, without the
// branch to the generators: loops over them vectorise.
inline constexpr uint32_t kSmallIndices = uint32_t(detail::kReverseTable.size());

// Base-2 radical inverse (van der Corput) with a scramble: the first coordinate of a
// (0,2)-sequence.
inline double radicalInverse2Small(uint32_t i, uint32_t scramble = 0) {
  return detail::bitsToUnit(detail::kReverseTable[i] ^ scramble);
}
inline double radicalInverse2(uint32_t i, uint32_t scramble = 0) {
  return i < kSmallIndices ? radicalInverse2Small(i, scramble)
                           : detail::bitsToUnit(reverseBits(i) ^ scramble);
}

// Sobol's second dimension (with a scramble): with radicalInverse2, a (0,2)-sequence in [0,1)^2.
inline double sobol2Small(uint32_t i, uint32_t scramble = 0) {
  return detail::bitsToUnit(detail::kSobol2Table[i] ^ scramble);
}
inline double sobol2(uint32_t i, uint32_t scramble = 0) {
  return i < kSmallIndices ? sobol2Small(i, scramble)
                           : detail::bitsToUnit(sobol2Bits(i) ^ scramble);
}

}  // namespace hrad
