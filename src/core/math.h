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

inline double cross2(const Vec2 &a, const Vec2 &b) {
  return a.x * b.y - a.y * b.x;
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
