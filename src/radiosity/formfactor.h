// Form factors.
//
// pointToPolygon() is the closed-form differential-area-to-polygon form factor (Lambert's contour
// integral): F = 1/(2 pi) * sum_i angle(r_i, r_i+1) * n . unit(r_i x r_i+1), with r_i the polygon
// vertices relative to the receiving point. The polygon is first clipped to the half-space in
// front of the receiver's tangent plane, so sources that straddle it are handled; a receiving
// point behind the source's plane gets 0 (sources emit and reflect from their front only).
// Element-to-element form factors integrate it over the receiver by quadrature and multiply by
// the visibility fraction (see oracle.h).
#pragma once

#include "core/math.h"

#include <span>
#include <vector>

namespace hrad {

// Form factor from a differential area at x with unit normal n to the polygon `poly` (CCW seen
// from its front, whose unit normal is polyNormal). Dimensionless, in [0, 1].
double pointToPolygon(const Vec3 &x, const Vec3 &n, std::span<const Vec3> poly,
                      const Vec3 &polyNormal);

// pointToPolygon summed over the outline polygons of one element (Hierarchy::polygons3D).
inline double pointToPolygons(const Vec3 &x, const Vec3 &n,
                              const std::vector<std::vector<Vec3>> &polys, const Vec3 &polyNormal) {
  double f = 0.0;
  for (const auto &poly : polys) f += pointToPolygon(x, n, poly, polyNormal);
  return f;
}

// pointToPolygons at several points of one plane (normal n) at once: out[k] for points[k]. The
// polygons are clipped once, against the plane through points[0] (the others lie on it up to
// round-off), and the contour integral runs over the points innermost, which the compiler
// vectorises. At most kMaxPlanePoints points.
constexpr size_t kMaxPlanePoints = 16;
void planePointsToPolygons(std::span<const Vec3> points, const Vec3 &n,
                           const std::vector<std::vector<Vec3>> &polys, const Vec3 &polyNormal,
                           double *out);

// The point-to-point kernel cos(theta_x) cos(theta_y) / r^2 (without 1/pi), 0 when either point
// faces away: the weight of a visibility sample at y, so that the visible fraction
// sum(w V) / sum(w) times the closed-form unoccluded factor is the occluded form factor.
inline double kernelWeight(const Vec3 &x, const Vec3 &nx, const Vec3 &y, const Vec3 &ny) {
  Vec3 d = y - x;
  double r2 = glm::dot(d, d);
  double cx = glm::dot(d, nx), cy = -glm::dot(d, ny);
  if (!(cx > 0.0 && cy > 0.0 && r2 > 0.0)) return 0.0;
  return cx * cy / (r2 * r2);
}

// Closed forms for tests and benchmarks (Howell's catalog).
namespace closedform {
// Two directly opposed parallel rectangles a x b at distance c (Howell C-11).
double parallelRectangles(double a, double b, double c);
// Two rectangles sharing an edge of length l, at 90 degrees, widths w (receiver) and h (Howell
// C-14): from the w x l rectangle to the h x l rectangle.
double perpendicularRectangles(double w, double h, double l);
// Coaxial parallel disks of radii r1 (from) and r2 (to) at distance d (Howell C-41).
double coaxialDisks(double r1, double r2, double d);
// Differential area to a parallel rectangle a x b with one corner on the normal through the
// point, at distance c (Howell B-3).
double pointToRectangleCorner(double a, double b, double c);
}  // namespace closedform

}  // namespace hrad
