// RGB radiometric quantities (linear, three channels).
//
// RGB is the same type as Vec3 (isFinite applies). The same type carries reflectance
// (dimensionless), radiance (W sr^-1 m^-2), radiosity and irradiance (W m^-2) and power (W); the
// variable name says which.
#pragma once

#include "core/math.h"

#include <algorithm>
#include <cmath>

namespace hrad {

using RGB = glm::dvec3;

// Rec. 709 luminance weights: a scalar summary of an RGB quantity.
inline double luminance(const RGB &c) {
  return 0.2126 * c.r + 0.7152 * c.g + 0.0722 * c.b;
}
inline double maxComponent(const RGB &c) {
  return std::max({c.r, c.g, c.b});
}
inline double sumComponents(const RGB &c) {
  return c.r + c.g + c.b;
}

}  // namespace hrad
