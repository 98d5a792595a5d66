// Form factors: the closed-form kernel, and element-to-element form factors from the solver's
// links, against Howell's catalog.
#include <doctest/doctest.h>

#include "radiosity/formfactor.h"
#include "radiosity/solver.h"
#include "test_util.h"

#include <cmath>

using namespace hrad;
using V = glm::dvec3;

namespace {

std::vector<Vec3> rectangle(V o, V u, V v) {
  return {o, o + u, o + u + v, o + v};
}

// Area-weighted sum of the form factors out of every leaf of `patches`: F(union -> all sources).
double formFactorOut(const Solver &s, const std::vector<uint32_t> &patches) {
  const Hierarchy &h = s.hierarchy();
  double num = 0.0, area = 0.0;
  for (uint32_t p : patches) {
    std::vector<uint32_t> leaves;
    h.leavesOf(p, leaves);
    for (uint32_t id : leaves) num += h[id].area * s.formFactorSum(id);
    area += h[p].area;
  }
  return num / area;
}

SolverOptions fine() {
  SolverOptions o;
  o.eps = 1e-5;
  o.minArea = 1e-5;
  return o;
}

}  // namespace

TEST_CASE("point to rectangle matches Howell B-3") {
  for (double c : {0.1, 1.0, 3.7})
    for (double a : {0.5, 1.0, 2.0}) {
      double b = 1.3;
      auto poly = rectangle(V(0, 0, c), V(0, b, 0), V(a, 0, 0));  // faces down (-z)
      double f = pointToPolygon(V(0.0), V(0, 0, 1), poly, V(0, 0, -1));
      CHECK(test::relDiff(f, closedform::pointToRectangleCorner(a, b, c)) < 1e-12);
    }
}

TEST_CASE("point behind a source or a source behind the point gives zero") {
  auto poly = rectangle(V(0, 0, 1), V(0, 1, 0), V(1, 0, 0));                 // faces -z
  CHECK(pointToPolygon(V(0, 0, 2), V(0, 0, -1), poly, V(0, 0, -1)) == 0.0);  // behind the source
  CHECK(pointToPolygon(V(0.0), V(0, 0, -1), poly, V(0, 0, -1)) == 0.0);      // facing away
}

TEST_CASE("a source straddling the tangent plane counts only its part above") {
  // A vertical rectangle x in [1,2], z in [-1, 1] facing -x, seen from the origin (normal +z)
  auto full = rectangle(V(1, -0.5, -1), V(0, 1, 0), V(0, 0, 2));
  auto upper = rectangle(V(1, -0.5, 0), V(0, 1, 0), V(0, 0, 1));
  for (auto &p : full) p.x = 1.0;
  double a = pointToPolygon(V(0.0), V(0, 0, 1), full, V(-1, 0, 0));
  double b = pointToPolygon(V(0.0), V(0, 0, 1), upper, V(-1, 0, 0));
  CHECK(a > 0.0);
  CHECK(test::relDiff(a, b) < 1e-12);
}

TEST_CASE("kernels at many points of a plane match the point-by-point kernel") {
  // Points of a tilted receiver plane against sources in front of it, straddling it, behind
  // some of the points, and an outline of two polygons; the batched kernel clips once
  test::Uniform uniform(7);
  const V n = glm::normalize(V(0.3, -0.2, 1.0));
  const V t1 = glm::normalize(glm::cross(n, V(1, 0, 0))), t2 = glm::cross(n, t1);
  const V o(5.0, -3.0, 2.0);  // away from the origin, as scene coordinates are
  auto onPlane = [&](double a, double b) { return o + a * t1 + b * t2; };
  const V s = glm::normalize(V(0.1, 0.2, -1.0));
  const V s1 = glm::normalize(glm::cross(s, V(0, 1, 0))), s2 = glm::cross(s, s1);
  auto quad = [&](V c, double w) {
    return std::vector<Vec3>{c - w * s1 - w * s2, c - w * s1 + w * s2, c + w * s1 + w * s2,
                             c + w * s1 - w * s2};
  };
  const std::vector<std::vector<std::vector<Vec3>>> sources = {
      {quad(o + 2.0 * n, 0.7)},                                     // in front of the plane
      {quad(o + 0.2 * n + 0.3 * t1, 1.5)},                          // straddles it
      {quad(o + 0.5 * n + 1.0 * t1, 0.4), quad(o + 3.0 * n, 0.2)},  // two polygons
      {quad(o + 0.3 * n + 0.2 * t2, 2.0)},  // some points lie behind its plane
  };
  for (size_t count : {size_t(1), size_t(5), size_t(10), kMaxPlanePoints}) {
    std::vector<Vec3> points;
    for (size_t k = 0; k < count; ++k)
      points.push_back(onPlane(4.0 * uniform() - 2.0, 4.0 * uniform() - 2.0));
    for (const auto &src : sources) {
      double out[kMaxPlanePoints];
      planePointsToPolygons(points, n, src, s, out);
      int inFront = 0, behind = 0;
      for (size_t k = 0; k < count; ++k) {
        const double expected = pointToPolygons(points[k], n, src, s);
        CHECK(std::abs(out[k] - expected) <= 1e-13 + 1e-12 * expected);
        (expected > 0.0 ? inFront : behind)++;
      }
      if (count == kMaxPlanePoints) CHECK(inFront > 0);
    }
  }
  // The source behind some points: those get zero, the others do not
  std::vector<Vec3> two = {onPlane(0.0, 3.0), onPlane(0.0, -3.0)};
  double out[2];
  planePointsToPolygons(two, n, sources[3], s, out);
  CHECK(std::abs(out[0] - pointToPolygons(two[0], n, sources[3], s)) < 1e-13);
  CHECK(std::abs(out[1] - pointToPolygons(two[1], n, sources[3], s)) < 1e-13);
  CHECK(((out[0] == 0.0) != (out[1] == 0.0)));
}

TEST_CASE("Howell closed forms are self-consistent") {
  // Unit squares at unit distance: the classic 0.1998
  CHECK(test::relDiff(closedform::parallelRectangles(1, 1, 1), 0.19982) < 1e-4);
  // Perpendicular unit squares sharing an edge: 0.20004
  CHECK(test::relDiff(closedform::perpendicularRectangles(1, 1, 1), 0.20004) < 1e-4);
  // Reciprocity of the perpendicular formula
  CHECK(test::relDiff(2.0 * closedform::perpendicularRectangles(2, 1, 1),
                      1.0 * closedform::perpendicularRectangles(1, 2, 1)) < 1e-12);
}

TEST_CASE("parallel squares: element form factors sum to Howell C-11") {
  test::ObjBuilder b;
  b.material("light", V(0.0), V(1.0));
  b.material("white", V(0.5));
  b.rect("white", V(0, 0, 0), V(1, 0, 0), V(0, 1, 0));  // receiver, faces +z
  b.rect("light", V(0, 0, 1), V(0, 1, 0), V(1, 0, 0));  // source at z=1, faces -z
  Scene scene = loadScene(b.write("parallel"));
  Solver s(scene, fine());
  s.solve();
  CHECK(test::relDiff(formFactorOut(s, {0}), closedform::parallelRectangles(1, 1, 1)) < 2e-3);
  // Irradiance on the receiver equals E F (the source does not reflect)
  std::vector<uint32_t> leaves;
  s.hierarchy().leavesOf(0, leaves);
  double power = 0.0;
  for (uint32_t id : leaves) power += s.hierarchy()[id].area * s.irradiance(id).r;
  CHECK(test::relDiff(power, kPi * closedform::parallelRectangles(1, 1, 1)) < 2e-3);
}

TEST_CASE("perpendicular squares sharing an edge: Howell C-14 and reciprocity") {
  test::ObjBuilder b;
  b.material("light", V(0.5), V(1.0));
  b.material("white", V(0.5), V(0.0));
  b.rect("white", V(0, 0, 0), V(0, 0, 1), V(2, 0, 0));  // floor 2 (x) by 1 (z), faces +y
  b.rect("light", V(0, 0, 0), V(0, 1, 0), V(0, 0, 1));  // wall x=0, 1 by 1, faces +x
  Scene scene = loadScene(b.write("perpendicular"));
  Solver s(scene, fine());
  s.solve();
  double F01 = formFactorOut(s, {0});  // floor (w=2) -> wall (h=1), common edge l=1
  double F10 = formFactorOut(s, {1});
  CHECK(test::relDiff(F01, closedform::perpendicularRectangles(2, 1, 1)) < 3e-3);
  CHECK(test::relDiff(F10, closedform::perpendicularRectangles(1, 2, 1)) < 3e-3);
  CHECK(test::relDiff(2.0 * F01, 1.0 * F10) < 5e-3);
}

TEST_CASE("coaxial disks: Howell C-41") {
  test::ObjBuilder b;
  b.material("light", V(0.0), V(1.0));
  b.material("white", V(0.5));
  const int n = 256;
  const double r1 = 0.5, r2 = 1.0, d = 1.0;
  std::vector<V> lower, upper;
  for (int i = 0; i < n; ++i) {
    double t = 2.0 * kPi * i / n;
    lower.push_back(V(r1 * std::cos(t), r1 * std::sin(t), 0.0));  // CCW from +z
    upper.push_back(V(r2 * std::cos(-t), r2 * std::sin(-t), d));  // CCW from -z
  }
  b.polygon("white", lower);
  b.polygon("light", upper);
  Scene scene = loadScene(b.write("disks"));
  Solver s(scene, fine());
  s.solve();
  // The polygons' areas differ from the disks' by (1 - sin(2 pi/n) n / 2 pi) ~ 1e-4
  CHECK(test::relDiff(formFactorOut(s, {0}), closedform::coaxialDisks(r1, r2, d)) < 3e-3);
}

TEST_CASE("form factors out of each face of a closed cube sum to one") {
  test::ObjBuilder b;
  b.material("wall", V(0.5), V(1.0 / kPi));
  test::addClosedBox(b, "wall", 1.0, 1);
  Scene scene = loadScene(b.write("cube"));
  Solver s(scene, fine());
  s.solve();
  for (uint32_t p = 0; p < 6; ++p) CHECK(test::relDiff(formFactorOut(s, {p}), 1.0) < 3e-3);
}

TEST_CASE("atan2Upper agrees with std::atan2 over the upper half-plane") {
  test::Uniform uniform(99);
  double worst = 0.0;
  for (int i = 0; i < 200000; ++i) {
    // Magnitudes over 40 decades, both signs of x, angles near every reduction boundary
    double r = std::pow(10.0, 40.0 * uniform() - 20.0);
    double t = kPi * uniform();
    if (i % 4 == 1) t = kPi / 8.0 * double(1 + i % 7) + 1e-12 * (uniform() - 0.5);
    double y = r * std::sin(t), x = r * std::cos(t);
    if (!(y > 0.0)) continue;
    double expected = std::atan2(y, x);
    worst = std::max(worst, std::abs(atan2Upper(y, x) - expected) / expected);
  }
  CHECK(worst < 1e-15);
  CHECK(atan2Upper(0.0, 1.0) == 0.0);
  CHECK(atan2Upper(0.0, -1.0) == kPi);
  CHECK(atan2Upper(1.0, 0.0) == doctest::Approx(0.5 * kPi).epsilon(1e-16));
  CHECK(atan2Upper(1.0, 1.0) == doctest::Approx(0.25 * kPi).epsilon(1e-16));
  CHECK(atan2Upper(1.0, -1.0) == doctest::Approx(0.75 * kPi).epsilon(1e-16));
}
