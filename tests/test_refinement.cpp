// Adaptive refinement against closed forms: where the mesh refines (shadow boundaries, near
// emitters), what the refined mesh gives there, and that no light leaks through a wall standing
// on an undivided floor. Scenes and their closed forms: scenes/shadow, scenes/light-leak.
#include <doctest/doctest.h>

#include "radiosity/formfactor.h"
#include "radiosity/probe.h"
#include "radiosity/solver.h"
#include "test_util.h"

#include <algorithm>
#include <cmath>

using namespace hrad;
using V = glm::dvec3;

namespace {

uint32_t patchOfObject(const Scene &scene, const std::string &name) {
  for (uint32_t p = 0; p < scene.patches.size(); ++p)
    if (scene.objects[scene.patches[p].object] == name) return p;
  FAIL("no object " << name);
  return kInvalidId;
}

std::vector<uint32_t> leavesOf(const Solver &s, uint32_t patch) {
  std::vector<uint32_t> out;
  s.hierarchy().leavesOf(patch, out);
  return out;
}

// The element's cell corners in 3D (the cell may extend past a clipped patch, never inwards).
void cellRange3D(const Solver &s, uint32_t id, V &lo, V &hi) {
  const Patch &P = s.hierarchy().patchOf(id);
  const Bounds2 &c = s.hierarchy()[id].cell;
  lo = V(1e300), hi = V(-1e300);
  for (Vec2 q : {c.lo, c.hi, Vec2(c.lo.x, c.hi.y), Vec2(c.hi.x, c.lo.y)}) {
    V p = P.to3D(q);
    lo = glm::min(lo, p), hi = glm::max(hi, p);
  }
}

// scenes/shadow: light [-0.5,0.5]^2 at y=3 facing down, occluder [-0.5,0.5]^2 at y=1.5. A light
// point (xl, zl) is hidden from floor point (x, 0, z) iff |x + xl| <= 1 and |z + zl| <= 1.
constexpr double kKe = 10.0;
double rectFF(const V &x, double x0, double x1, double z0, double z1) {
  if (!(x1 > x0 && z1 > z0)) return 0.0;
  std::vector<Vec3> r = {V(x0, 3, z0), V(x1, 3, z0), V(x1, 3, z1), V(x0, 3, z1)};
  return pointToPolygon(x, V(0, 1, 0), r, V(0, -1, 0));
}
double shadowIrradiance(double x, double z) {
  V p(x, 0, z);
  double all = rectFF(p, -0.5, 0.5, -0.5, 0.5);
  double hidden = rectFF(p, std::max(-0.5, -1 - x), std::min(0.5, 1 - x), std::max(-0.5, -1 - z),
                         std::min(0.5, 1 - z));
  return kPi * kKe * (all - hidden);
}
double unshadowedIrradiance(double x, double z) {
  return kPi * kKe * rectFF(V(x, 0, z), -0.5, 0.5, -0.5, 0.5);
}

enum class Zone { Umbra, Penumbra, Lit, Mixed };
// Zone of a floor rectangle [x0,x1] x [z0,z1]: umbra iff |x|,|z| <= 0.5; lit iff |x| or |z| >= 1.5.
Zone zoneOf(double x0, double x1, double z0, double z1) {
  auto maxAbs = [](double a, double b) { return std::max(std::abs(a), std::abs(b)); };
  auto minAbs = [](double a, double b) {
    return a <= 0.0 && b >= 0.0 ? 0.0 : std::min(std::abs(a), std::abs(b));
  };
  if (maxAbs(x0, x1) <= 0.5 && maxAbs(z0, z1) <= 0.5) return Zone::Umbra;
  if (minAbs(x0, x1) >= 1.5 || minAbs(z0, z1) >= 1.5) return Zone::Lit;
  // Penumbra: outside the umbra square and inside the 1.5 square, entirely
  bool outsideUmbra = minAbs(x0, x1) >= 0.5 || minAbs(z0, z1) >= 0.5;
  bool insideLitSquare = maxAbs(x0, x1) <= 1.5 && maxAbs(z0, z1) <= 1.5;
  return outsideUmbra && insideLitSquare ? Zone::Penumbra : Zone::Mixed;
}

struct ShadowSolve {
  Scene scene;
  std::unique_ptr<Solver> solver;
  uint32_t floor;
};
const ShadowSolve &shadowSolve() {
  static const ShadowSolve s = [] {
    ShadowSolve r;
    r.scene = loadScene(test::sourceDir() + "/scenes/shadow/shadow.obj");
    r.solver = std::make_unique<Solver>(r.scene, SolverOptions{});
    r.solver->solve();
    r.floor = patchOfObject(r.scene, "floor");
    return r;
  }();
  return s;
}

}  // namespace

TEST_CASE("shadow: penumbra leaves are at least 4x smaller than lit and umbra leaves") {
  const ShadowSolve &S = shadowSolve();
  const Solver &s = *S.solver;
  double area[3] = {0, 0, 0}, bandArea = 0.0;
  int count[3] = {0, 0, 0}, bandCount = 0;
  for (uint32_t id : leavesOf(s, S.floor)) {
    V lo, hi;
    cellRange3D(s, id, lo, hi);
    Zone z = zoneOf(lo.x, hi.x, lo.z, hi.z);
    if (z == Zone::Mixed) continue;
    area[int(z)] += s.hierarchy()[id].area;
    ++count[int(z)];
    // The lit band within 1 m of the penumbra, where the near-field falloff refines too
    if (z == Zone::Lit && std::max(std::abs(lo.x), std::abs(lo.z)) < 2.5)
      bandArea += s.hierarchy()[id].area, ++bandCount;
  }
  REQUIRE(count[0] > 0);
  REQUIRE(count[1] > 0);
  REQUIRE(count[2] > 0);
  double umbra = area[0] / count[0], penumbra = area[1] / count[1], lit = area[2] / count[2];
  MESSAGE("mean leaf area: umbra "
          << umbra << " (" << count[0] << "), penumbra " << penumbra << " (" << count[1]
          << "), lit " << lit << " (" << count[2] << "), lit within 1 m of the penumbra "
          << bandArea / std::max(1, bandCount) << " (" << bandCount << ")");
  CHECK(umbra >= 4.0 * penumbra);
  CHECK(lit >= 4.0 * penumbra);
}

TEST_CASE("shadow: probes and leaf irradiance across the shadow match the closed form") {
  const ShadowSolve &S = shadowSolve();
  const Solver &s = *S.solver;
  const Patch &floor = S.scene.patches[S.floor];
  const double peak = unshadowedIrradiance(0, 0);
  ProbeOptions po;
  po.directSamples = 1024;
  double worstProbe = 0.0, worstLeaf = 0.0, worstLeafMean = 0.0;
  // Two lines across the shadow: the axis and a line through the penumbra's corner region
  for (double z : {0.0, 0.8}) {
    for (int i = 0; i <= 80; ++i) {
      double x = -2.0 + 4.0 * i / 80.0;
      CAPTURE(x);
      CAPTURE(z);
      const double exact = shadowIrradiance(x, z);
      // Light and occluder are black: all irradiance is direct, and the indirect part is zero
      RGB probe = probeIrradiance(s, V(x, 0, z), V(0, 1, 0), po);
      REQUIRE(std::isfinite(probe.g));
      worstProbe = std::max(worstProbe, std::abs(probe.g - exact) / peak);
      CHECK(std::abs(probe.g - exact) < 0.01 * peak);

      // The leaf's irradiance against the closed form at the point (discretisation included),
      // and against the closed form's mean over the leaf (the solver's own error)
      uint32_t leaf = s.hierarchy().findLeaf(S.floor, floor.to2D(V(x, 0, z)));
      REQUIRE(leaf != kInvalidId);
      const double H = s.irradiance(leaf).g;
      worstLeaf = std::max(worstLeaf, std::abs(H - exact) / peak);
      CHECK(std::abs(H - exact) < 0.1 * peak);
      std::vector<Vec3> pts;
      s.hierarchy().stratified(leaf, 64, 7, pts);
      double mean = 0.0;
      for (const Vec3 &q : pts) mean += shadowIrradiance(q.x, q.z) / double(pts.size());
      worstLeafMean = std::max(worstLeafMean, std::abs(H - mean) / peak);
      CHECK(std::abs(H - mean) < 0.03 * peak);
    }
  }
  MESSAGE("worst errors / unshadowed peak: probe " << worstProbe << ", leaf vs point " << worstLeaf
                                                   << ", leaf vs leaf mean " << worstLeafMean);
}

TEST_CASE("light leak: room B stays dark") {
  Scene scene = loadScene(test::sourceDir() + "/scenes/light-leak/light-leak.obj");
  Solver s(scene, SolverOptions{});
  s.solve();
  const Hierarchy &h = s.hierarchy();
  // Room A: x < 2 (the light's room); room B: x > 2. Leaves are classified by their cell; floor
  // cells straddling the wall belong to neither.
  double areaA = 0.0, powerA = 0.0, worstB = 0.0;
  int leavesB = 0;
  uint32_t worstLeaf = kInvalidId;
  const uint32_t light = patchOfObject(scene, "light");
  for (uint32_t p = 0; p < h.patchCount(); ++p) {
    if (p == light) continue;
    for (uint32_t id : leavesOf(s, p)) {
      V lo, hi;
      cellRange3D(s, id, lo, hi);
      // Clip the cell to the patch's extent in x (cells of a clipped patch may overhang)
      double x0 = lo.x, x1 = hi.x;
      const Element &e = h[id];
      REQUIRE(std::isfinite(s.irradiance(id).g));
      if (x1 <= 2.0 + 1e-9) {
        areaA += e.area;
        powerA += e.area * s.irradiance(id).g;
      } else if (x0 >= 2.0 - 1e-9 && e.centroid.x > 2.0 - 1e-9) {
        ++leavesB;
        double v = std::max(s.irradiance(id).g, s.radiosity(id).g);
        if (v > worstB) worstB = v, worstLeaf = id;
      }
    }
  }
  REQUIRE(leavesB > 0);
  const double meanA = powerA / areaA;
  if (worstLeaf == kInvalidId) {
    MESSAGE("room A mean irradiance " << meanA << ", all " << leavesB
                                      << " room-B leaves are black");
  } else {
    const Element &w = h[worstLeaf];
    MESSAGE("room A mean irradiance "
            << meanA << ", worst of " << leavesB << " room-B leaves: " << worstB << " on "
            << scene.objects[h.patchOf(worstLeaf).object] << " at (" << w.centroid.x << ", "
            << w.centroid.y << ", " << w.centroid.z << "), area " << w.area);
  }
  CHECK(worstB < 1e-3 * meanA);

  // Probes in room B, on the floor right next to the wall and on its walls and ceiling: exactly 0
  ProbeOptions po;
  const V probes[][2] = {{V(2.001, 0, 1), V(0, 1, 0)},   {V(2.05, 0, 0.5), V(0, 1, 0)},
                         {V(3.5, 0, 1), V(0, 1, 0)},     {V(2.0, 1, 1), V(1, 0, 0)},
                         {V(2.0, 0.001, 1), V(1, 0, 0)}, {V(3.5, 2, 1), V(0, -1, 0)},
                         {V(5, 1, 1), V(-1, 0, 0)}};
  for (const auto &pr : probes) {
    CAPTURE(pr[0].x);
    CAPTURE(pr[0].y);
    CAPTURE(pr[1].x);
    RGB e = probeIrradiance(s, pr[0], pr[1], po);
    CHECK(e.g == 0.0);
  }
  // and the light's power is all absorbed in room A
  CHECK(test::relDiff(luminance(s.energy().absorbed), kPi * 10.0 * 0.25) < 0.01);
}

TEST_CASE("near an emitter, the leaves closest to it are the smallest of their wall") {
  // A 4 x 2 wall (z = 0, facing +z) with a 0.5 x 0.5 light facing it at distance 0.25 in front of
  // its left end, and nothing else: the kernel falls off steeply across the wall.
  test::ObjBuilder b;
  b.material("light", V(0.0), V(10.0));
  b.material("wall", V(0.5));
  b.rect("wall", V(0, 0, 0), V(4, 0, 0), V(0, 2, 0));
  b.rect("light", V(0.25, 0.75, 0.25), V(0, 0.5, 0), V(0.5, 0, 0));
  Scene scene = loadScene(b.write("near_light"));
  Solver s(scene, SolverOptions{});
  s.solve();
  const Hierarchy &h = s.hierarchy();
  const V lightCentre(0.5, 1.0, 0.25);
  std::vector<uint32_t> leaves = leavesOf(s, 0);
  REQUIRE(leaves.size() > 8);
  std::sort(leaves.begin(), leaves.end(), [&](uint32_t a, uint32_t c) {
    return glm::length(h[a].centroid - lightCentre) < glm::length(h[c].centroid - lightCentre);
  });
  // Mean area of the nearest and farthest quarters of the leaves
  size_t q = leaves.size() / 4;
  double nearArea = 0.0, farArea = 0.0;
  for (size_t i = 0; i < q; ++i) {
    nearArea += h[leaves[i]].area / double(q);
    farArea += h[leaves[leaves.size() - 1 - i]].area / double(q);
  }
  MESSAGE(leaves.size() << " leaves; mean area nearest quarter " << nearArea
                        << ", farthest quarter " << farArea);
  CHECK(farArea >= 4.0 * nearArea);
  // ... and the refined mesh resolves the falloff: leaf irradiance vs the point closed form
  std::vector<Vec3> light = {V(0.25, 0.75, 0.25), V(0.25, 1.25, 0.25), V(0.75, 1.25, 0.25),
                             V(0.75, 0.75, 0.25)};
  double peak = kPi * 10.0 * pointToPolygon(V(0.5, 1.0, 0.0), V(0, 0, 1), light, V(0, 0, -1));
  for (double x : {0.5, 1.0, 2.0, 3.5}) {
    CAPTURE(x);
    uint32_t leaf = h.findLeaf(0, scene.patches[0].to2D(V(x, 1.0, 0.0)));
    std::vector<Vec3> pts;
    h.stratified(leaf, 64, 3, pts);
    double mean = 0.0;
    for (const Vec3 &p : pts)
      mean += kPi * 10.0 * pointToPolygon(p, V(0, 0, 1), light, V(0, 0, -1)) / 64.0;
    CHECK(std::abs(s.irradiance(leaf).g - mean) < 0.02 * peak);
  }
}

TEST_CASE("a black floor under a small lamp is refined like a dark one: its irradiance is right") {
  // A 4 x 4 floor, 0.5 x 0.5 lamp 0.5 above its centre, nothing else: no light comes back, so the
  // floor's irradiance must not depend on its reflectance, and it peaks sharply under the lamp
  // (one link on the whole floor would report a sixth of its mean irradiance).
  auto floorIrradiance = [](double kd, size_t &leafCount) {
    test::ObjBuilder b;
    b.material("lamp", V(0.0), V(1.0));
    b.material("floor", V(kd));
    b.rect("floor", V(0, 0, 0), V(4, 0, 0), V(0, 4, 0));
    b.rect("lamp", V(1.75, 1.75, 0.5), V(0, 0.5, 0), V(0.5, 0, 0));
    Scene scene = loadScene(b.write(kd > 0.0 ? "grey_floor" : "black_floor"));
    Solver s(scene, SolverOptions{});
    s.solve();
    std::vector<uint32_t> leaves = leavesOf(s, 0);
    leafCount = leaves.size();
    double power = 0.0, area = 0.0;
    for (uint32_t id : leaves) {
      power += s.hierarchy()[id].area * s.irradiance(id).g;
      area += s.hierarchy()[id].area;
    }
    return power / area;
  };
  // Closed form (Howell B-3 by corner rectangles) averaged over a fine grid of the floor
  auto pointIrradiance = [](double x, double y) {
    auto corner = [](double a, double b) {
      return std::copysign(1.0, a) * std::copysign(1.0, b) *
             closedform::pointToRectangleCorner(std::abs(a), std::abs(b), 0.5);
    };
    double x0 = 1.75 - x, x1 = 2.25 - x, y0 = 1.75 - y, y1 = 2.25 - y;
    return kPi * (corner(x1, y1) - corner(x0, y1) - corner(x1, y0) + corner(x0, y0));
  };
  const int n = 400;
  double exact = 0.0;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      exact += pointIrradiance(4.0 * (i + 0.5) / n, 4.0 * (j + 0.5) / n) / double(n * n);
  size_t blackLeaves = 0, greyLeaves = 0;
  const double black = floorIrradiance(0.0, blackLeaves);
  const double grey = floorIrradiance(0.5, greyLeaves);
  MESSAGE("mean floor irradiance: exact " << exact << ", black floor " << black << " ("
                                          << blackLeaves << " leaves), grey floor " << grey << " ("
                                          << greyLeaves << " leaves)");
  CHECK(blackLeaves > 100);
  CHECK(std::abs(black / exact - 1.0) < 2e-3);
  CHECK(std::abs(grey / exact - 1.0) < 2e-3);
}
