// Comparisons of solver outputs shared by the light-group tests.
#pragma once

#include "radiosity/solver.h"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace hrad::test {

// |a - b| relative to b per channel, with a floor of 1e-6 of `scale` for (nearly) black values
inline double worstRelative(const std::vector<RGB> &a, const std::vector<RGB> &b, double scale) {
  REQUIRE(a.size() == b.size());
  double worst = 0.0;
  for (size_t i = 0; i < a.size(); ++i)
    for (int c = 0; c < 3; ++c)
      worst =
          std::max(worst, std::abs(a[i][c] - b[i][c]) / std::max(std::abs(b[i][c]), 1e-6 * scale));
  return worst;
}

// The irradiance of every leaf, in the hierarchy's order
inline std::vector<RGB> leafIrradiances(const Solver &s) {
  std::vector<RGB> out;
  for (uint32_t id : s.hierarchy().leaves()) out.push_back(s.irradiance(id));
  return out;
}

}  // namespace hrad::test
