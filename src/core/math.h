// Core math: double-precision vectors from GLM, bounds and small helpers.
//
// Geometry and radiometry are computed in double precision so that scenes from 1e-4 to 1e4 units
// behave the same; only the Embree module converts to float.
#pragma once

#include <glm/glm.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

namespace hrad {

using Vec2 = glm::dvec2;
using Vec3 = glm::dvec3;

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kInvPi = 1.0 / kPi;
inline constexpr uint32_t kInvalidId = 0xffffffffu;

// For the few vectorised loops that dominate a solve: the function is built for AVX2 and for the
// baseline x86-64, and the loader picks one for the machine. AVX2 does not imply FMA and the
// build forbids contraction (-ffp-contract=off, cmake/HradOptions.cmake), so both versions round
// every operation alike and give the same bits. `flatten` inlines what they call into each
// version.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && \
    !defined(__SANITIZE_ADDRESS__)
#define HRAD_VECTOR_CLONES __attribute__((target_clones("avx2", "default"), flatten))
#else
#define HRAD_VECTOR_CLONES
#endif

inline double cross2(const Vec2 &a, const Vec2 &b) {
  return a.x * b.y - a.y * b.x;
}

// atan2(y, x) for y >= 0 (an angle in [0, pi]), about 1.5x faster than std::atan2 and within
// 5e-16 of it relative. The argument is reduced to |u| <= tan(pi/8) with one division, then
// atan(u) = u P(u^2) with P the degree-10 least-squares fit to atan(sqrt z)/sqrt z on Chebyshev
// nodes of [0, tan^2(pi/8)] (fitted in 40-digit arithmetic; 2e-16 relative error). Written
// with selects instead of branches, so that loops calling it vectorise. In two halves for
// callers that fold its division into one of their own: atan2Upper(y, x) is
// atanReduced(a, a.num / a.den) with a = atanArgument(y, x), and a.den > 0 where y > 0.
struct AtanArgument {
  double num, den, base, y, x;
};

inline AtanArgument atanArgument(double y, double x) {
  constexpr double kTanPi8 = 0.41421356237309503;
  const double ax = x < 0.0 ? -x : x;
  // u = y / ax (angle below pi/8), -ax / y (above 3 pi/8) or (y - ax) / (y + ax)
  const bool low = y <= kTanPi8 * ax, high = ax <= kTanPi8 * y;
  return {low    ? y
          : high ? -ax
                 : y - ax,
          low    ? ax
          : high ? y
                 : y + ax,
          low    ? 0.0
          : high ? 0.5 * kPi
                 : 0.25 * kPi,
          y, x};
}

inline double atanReduced(const AtanArgument &a, double u) {
  constexpr double c[11] = {1.0,
                            -0.3333333333332858,
                            0.19999999998882076,
                            -0.14285714182978565,
                            0.11111106255995819,
                            -0.09090774712795827,
                            0.07689975128569665,
                            -0.06640410811535268,
                            0.056892235017660546,
                            -0.043504452574300106,
                            0.021163217481242648};
  const double z = u * u;
  // Estrin's scheme: a shorter chain of dependent operations than Horner's rule, which is
  // what limits vectorised callers
  const double z2 = z * z, z4 = z2 * z2, z8 = z4 * z4;
  const double p = ((c[0] + c[1] * z) + z2 * (c[2] + c[3] * z)) +
                   z4 * ((c[4] + c[5] * z) + z2 * (c[6] + c[7] * z)) +
                   z8 * ((c[8] + c[9] * z) + z2 * c[10]);
  const double phi = a.base + u * p;
  const double angle = a.x < 0.0 ? kPi - phi : phi;
  return a.y > 0.0 ? angle : a.x < 0.0 ? kPi : 0.0;  // y == 0 (and NaN y: 0)
}

inline double atan2Upper(double y, double x) {
  const AtanArgument a = atanArgument(y, x);
  return atanReduced(a, a.num / a.den);
}

inline bool isFinite(const Vec3 &v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

// Axis-aligned box in 3D.
struct Bounds3 {
  Vec3 lo{std::numeric_limits<double>::infinity()};
  Vec3 hi{-std::numeric_limits<double>::infinity()};

  void extend(const Vec3 &p) {
    lo = glm::min(lo, p);
    hi = glm::max(hi, p);
  }
  void extend(const Bounds3 &b) {
    lo = glm::min(lo, b.lo);
    hi = glm::max(hi, b.hi);
  }
  bool empty() const { return lo.x > hi.x; }
  Vec3 center() const { return 0.5 * (lo + hi); }
  Vec3 diagonal() const { return empty() ? Vec3(0.0) : hi - lo; }
  double extent() const { return glm::length(diagonal()); }
  // Half the box's width along direction n: its points p have |n . (p - center())| at most this
  double halfWidth(const Vec3 &n) const {
    const Vec3 h = 0.5 * (hi - lo);
    return std::abs(n.x) * h.x + std::abs(n.y) * h.y + std::abs(n.z) * h.z;
  }
};

// Axis-aligned box in 2D (a quadtree cell in a patch's frame).
struct Bounds2 {
  Vec2 lo{std::numeric_limits<double>::infinity()};
  Vec2 hi{-std::numeric_limits<double>::infinity()};

  void extend(const Vec2 &p) {
    lo = glm::min(lo, p);
    hi = glm::max(hi, p);
  }
  bool empty() const { return lo.x > hi.x; }
  Vec2 center() const { return 0.5 * (lo + hi); }
  Vec2 size() const { return empty() ? Vec2(0.0) : hi - lo; }
  double area() const { return empty() ? 0.0 : (hi.x - lo.x) * (hi.y - lo.y); }
};

}  // namespace hrad
