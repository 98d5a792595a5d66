#include "radiosity/formfactor.h"

#include <cmath>

namespace hrad {

double pointToPolygon(const Vec3 &x, const Vec3 &n, std::span<const Vec3> poly,
                      const Vec3 &polyNormal) {
  if (poly.size() < 3) return 0.0;
  // The receiving point must be in front of the source
  if (glm::dot(x - poly[0], polyNormal) <= 0.0) return 0.0;

  // Clip the polygon to the half-space in front of the tangent plane at x (Sutherland-Hodgman),
  // working with vertices relative to x.
  const size_t count = poly.size();
  Vec3 local[32];
  thread_local std::vector<Vec3> big;
  Vec3 *clipped = local;
  if (2 * count > 32) {
    big.resize(2 * count);
    clipped = big.data();
  }
  size_t m = 0;
  for (size_t i = 0; i < count; ++i) {
    Vec3 a = poly[i] - x, b = poly[i + 1 < count ? i + 1 : 0] - x;
    double da = glm::dot(a, n), db = glm::dot(b, n);
    if (da > 0.0) clipped[m++] = a;
    if ((da > 0.0) != (db > 0.0)) {
      double t = da / (da - db);
      clipped[m++] = a + t * (b - a);
    }
  }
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
