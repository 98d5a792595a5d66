#include "radiosity/formfactor.h"

#include "core/error.h"

#include <cmath>

namespace hrad {

namespace {

// Sutherland-Hodgman clip of `poly` to the open half-space dot(v - x, n) > 0, vertices written
// relative to x into `out` (room for 2 * poly.size()); returns their count.
size_t clipToHalfSpace(const Vec3 &x, const Vec3 &n, std::span<const Vec3> poly, Vec3 *out) {
  const size_t count = poly.size();
  size_t m = 0;
  for (size_t i = 0; i < count; ++i) {
    Vec3 a = poly[i] - x, b = poly[i + 1 < count ? i + 1 : 0] - x;
    double da = glm::dot(a, n), db = glm::dot(b, n);
    if (da > 0.0) out[m++] = a;
    if ((da > 0.0) != (db > 0.0)) {
      double t = da / (da - db);
      out[m++] = a + t * (b - a);
    }
  }
  return m;
}

// Room for a clipped polygon of `count` vertices: on the stack for the usual few
struct ClipBuffer {
  Vec3 local[32];
  Vec3 *get(size_t count) {
    if (2 * count <= 32) return local;
    // Declared past the common case, whose calls then skip the thread-local's guard
    thread_local std::vector<Vec3> big;
    big.resize(2 * count);
    return big.data();
  }
};

}  // namespace

double pointToPolygon(const Vec3 &x, const Vec3 &n, std::span<const Vec3> poly,
                      const Vec3 &polyNormal) {
  if (poly.size() < 3) return 0.0;
  // The receiving point must be in front of the source
  if (glm::dot(x - poly[0], polyNormal) <= 0.0) return 0.0;

  // Clip the polygon to the half-space in front of the tangent plane at x, working with
  // vertices relative to x.
  ClipBuffer buffer;
  Vec3 *clipped = buffer.get(poly.size());
  const size_t m = clipToHalfSpace(x, n, poly, clipped);
  if (m < 3) return 0.0;

  // Lambert's contour integral
  double sum = 0.0;
  for (size_t i = 0; i < m; ++i) {
    const Vec3 &a = clipped[i];
    const Vec3 &b = clipped[i + 1 < m ? i + 1 : 0];
    Vec3 c = glm::cross(a, b);
    double cl = glm::length(c);
    if (!(cl > 0.0)) continue;
    double angle = atan2Upper(cl, glm::dot(a, b));
    sum += angle * glm::dot(c, n) / cl;
  }
  double f = std::abs(sum) / (2.0 * kPi);
  return std::min(f, 1.0);
}

// Built for AVX2 and the baseline (core/math.h: HRAD_VECTOR_CLONES): the loop over the points
// runs four wide
HRAD_VECTOR_CLONES void planePointsToPolygons(std::span<const Vec3> points, const Vec3 &n,
                                              const std::vector<std::vector<Vec3>> &polys,
                                              const Vec3 &polyNormal, double *out) {
  const size_t np = points.size();
  HRAD_CHECK(np <= kMaxPlanePoints);
  if (np == 0) return;
  // Points relative to the first one, in separate arrays for the vectorised loop
  const Vec3 &x0 = points[0];
  double px[kMaxPlanePoints], py[kMaxPlanePoints], pz[kMaxPlanePoints];
  double sum[kMaxPlanePoints];
  bool front[kMaxPlanePoints];
  for (size_t k = 0; k < np; ++k) {
    const Vec3 d = points[k] - x0;
    px[k] = d.x, py[k] = d.y, pz[k] = d.z;
    out[k] = 0.0;
  }
  // The normal in locals: read through the reference, it would keep the loop from vectorising
  const double nx = n.x, ny = n.y, nz = n.z;
  ClipBuffer buffer;
  for (const auto &poly : polys) {
    if (poly.size() < 3) continue;
    Vec3 *clipped = buffer.get(poly.size());
    const size_t m = clipToHalfSpace(x0, n, poly, clipped);
    if (m < 3) continue;
    bool any = false;
    for (size_t k = 0; k < np; ++k) {
      front[k] = glm::dot(points[k] - poly[0], polyNormal) > 0.0;
      any = any || front[k];
      sum[k] = 0.0;
    }
    if (!any) continue;
    for (size_t i = 0; i < m; ++i) {
      // The edge's ends in locals too
      const Vec3 A = clipped[i], B = clipped[i + 1 < m ? i + 1 : 0];
      for (size_t k = 0; k < np; ++k) {
        const double ax = A.x - px[k], ay = A.y - py[k], az = A.z - pz[k];
        const double bx = B.x - px[k], by = B.y - py[k], bz = B.z - pz[k];
        const double cx = ay * bz - az * by, cy = az * bx - ax * bz, cz = ax * by - ay * bx;
        const double cl = std::sqrt(cx * cx + cy * cy + cz * cz);
        // One division for the angle's argument and for 1 / cl
        const AtanArgument arg = atanArgument(cl, ax * bx + ay * by + az * bz);
        const double inv = 1.0 / (arg.den * cl);
        const double angle = atanReduced(arg, arg.num * cl * inv);
        const double term = angle * (cx * nx + cy * ny + cz * nz) * (arg.den * inv);
        sum[k] += cl > 0.0 ? term : 0.0;
      }
    }
    for (size_t k = 0; k < np; ++k)
      out[k] += front[k] ? std::min(std::abs(sum[k]) / (2.0 * kPi), 1.0) : 0.0;
  }
}

namespace closedform {

double parallelRectangles(double a, double b, double c) {
  double X = a / c, Y = b / c;
  double X2 = X * X, Y2 = Y * Y;
  double t1 = std::log(std::sqrt((1 + X2) * (1 + Y2) / (1 + X2 + Y2)));
  double t2 = X * std::sqrt(1 + Y2) * std::atan(X / std::sqrt(1 + Y2));
  double t3 = Y * std::sqrt(1 + X2) * std::atan(Y / std::sqrt(1 + X2));
  double t4 = X * std::atan(X) + Y * std::atan(Y);
  return 2.0 / (kPi * X * Y) * (t1 + t2 + t3 - t4);
}

double perpendicularRectangles(double w, double h, double l) {
  double H = h / l, W = w / l;
  double H2 = H * H, W2 = W * W;
  double t1 = W * std::atan(1 / W) + H * std::atan(1 / H) -
              std::sqrt(H2 + W2) * std::atan(1 / std::sqrt(H2 + W2));
  double a = (1 + W2) * (1 + H2) / (1 + W2 + H2);
  double b = W2 * (1 + W2 + H2) / ((1 + W2) * (W2 + H2));
  double c = H2 * (1 + H2 + W2) / ((1 + H2) * (H2 + W2));
  double t2 = 0.25 * std::log(a * std::pow(b, W2) * std::pow(c, H2));
  return (t1 + t2) / (kPi * W);
}

double coaxialDisks(double r1, double r2, double d) {
  double R1 = r1 / d, R2 = r2 / d;
  double X = 1 + (1 + R2 * R2) / (R1 * R1);
  return 0.5 * (X - std::sqrt(X * X - 4 * (R2 / R1) * (R2 / R1)));
}

double pointToRectangleCorner(double a, double b, double c) {
  double A = a / c, B = b / c;
  return 1.0 / (2.0 * kPi) *
         (A / std::sqrt(1 + A * A) * std::atan(B / std::sqrt(1 + A * A)) +
          B / std::sqrt(1 + B * B) * std::atan(A / std::sqrt(1 + B * B)));
}

}  // namespace closedform

}  // namespace hrad
