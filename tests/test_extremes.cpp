// Stability at the extremes: reflectance near 0 and 1, emission over 15 decades, scene scale over 8
// decades, surfaces meeting at an edge or a hair apart, slivers. Every case checks that no NaN or
// infinity reaches the solver's arrays or a probe, and that energy balances:
//   emitted = absorbed + escaped   (EnergyBalance, within a stated fraction of the emitted power)
// Measured limits are in docs/numerics.md.
#include <doctest/doctest.h>

#include "radiosity/formfactor.h"
#include "radiosity/probe.h"
#include "radiosity/solver.h"
#include "test_util.h"

#include <cmath>
#include <cstdio>

using namespace hrad;
using V = glm::dvec3;

namespace {

// Every element's radiosity, irradiance and form-factor sum is finite; returns the leaf count.
size_t requireFinite(const Solver &s) {
  size_t leaves = 0;
  for (uint32_t id = 0; id < s.hierarchy().size(); ++id) {
    const RGB &B = s.radiosity(id);
    REQUIRE(std::isfinite(B.r + B.g + B.b));
    REQUIRE(B.g >= 0.0);
    if (!s.hierarchy()[id].isLeaf()) continue;
    ++leaves;
    const RGB &H = s.irradiance(id);
    REQUIRE(std::isfinite(H.r + H.g + H.b));
    REQUIRE(H.g >= 0.0);
    REQUIRE(std::isfinite(s.formFactorSum(id)));
  }
  for (const Link &l : s.links()) REQUIRE(std::isfinite(l.F));
  const EnergyBalance &e = s.energy();
  REQUIRE(std::isfinite(luminance(e.emitted) + luminance(e.absorbed) + luminance(e.escaped)));
  return leaves;
}

// |emitted - absorbed - escaped| / emitted.
double balanceError(const Solver &s) {
  const EnergyBalance &e = s.energy();
  double emitted = luminance(e.emitted);
  return std::abs(emitted - luminance(e.absorbed) - luminance(e.escaped)) / emitted;
}

// An open room lit from above: floor, two walls, a grey occluder and a light (all reflective), so
// the result mixes direct light, shadows and interreflection. Lengths are multiplied by `scale`.
std::string openRoom(double scale, double ke, const std::string &tag) {
  test::ObjBuilder b;
  b.material("light", V(0.2), V(ke));
  b.material("grey", V(0.6));
  b.setScale(scale);
  b.rect("grey", V(0, 0, 0), V(0, 0, 2), V(2, 0, 0));             // floor, faces +y
  b.rect("grey", V(0, 0, 0), V(2, 0, 0), V(0, 2, 0));             // back wall z=0, faces +z
  b.rect("grey", V(0, 0, 0), V(0, 2, 0), V(0, 0, 2));             // left wall x=0, faces +x
  b.rect("light", V(0.7, 1.8, 0.7), V(0.6, 0, 0), V(0, 0, 0.6));  // light, faces -y
  b.rect("grey", V(0.8, 0.9, 0.8), V(0, 0, 0.4), V(0.4, 0, 0));   // occluder top, faces +y
  b.rect("grey", V(0.8, 0.9, 0.8), V(0.4, 0, 0), V(0, 0, 0.4));   // occluder bottom, faces -y
  char name[96];
  std::snprintf(name, sizeof name, "room_%g_%g%s", scale, ke, tag.c_str());
  return b.write(name);
}

// Mean irradiance over the leaves of a patch (area-weighted).
double meanIrradiance(const Solver &s, uint32_t patch) {
  std::vector<uint32_t> ls;
  s.hierarchy().leavesOf(patch, ls);
  double a = 0.0, p = 0.0;
  for (uint32_t id : ls)
    a += s.hierarchy()[id].area, p += s.hierarchy()[id].area * s.irradiance(id).g;
  return p / a;
}

SolverOptions coarse() {
  SolverOptions o;
  o.eps = 1e-3;
  o.minArea = 1e-4;
  return o;
}

}  // namespace

TEST_CASE("furnace at reflectance 0 and 0.999: B = E / (1 - rho), power balances") {
  for (double rho : {0.0, 0.999}) {
    CAPTURE(rho);
    test::ObjBuilder b;
    b.material("wall", V(rho), V(1.0 / kPi));
    test::addClosedBox(b, "wall", 1.0, 2);
    Scene scene = loadScene(b.write(rho == 0.0 ? "furnace_0" : "furnace_0999"));
    SolverOptions o;
    o.tolerance = 1e-7;
    Solver s(scene, o);
    s.solve();
    requireFinite(s);
    const double expected = 1.0 / (1.0 - rho);
    double worst = 0.0;
    for (uint32_t id : s.hierarchy().leaves())
      worst = std::max(worst, test::relDiff(s.radiosity(id).r, expected));
    MESSAGE("worst relative error of B: " << worst);
    CHECK(worst < 2e-3);
    CHECK(balanceError(s) < 3e-3);
    // A probe at the centre facing up sees the whole ceiling region: irradiance B (all around)
    RGB p = probeIrradiance(s, V(0.5, 0.5, 0.5), V(0, 1, 0), ProbeOptions{});
    CHECK(std::isfinite(p.r));
    CHECK(test::relDiff(p.r, expected) < 0.01);
  }
}

TEST_CASE("emission from 1e-6 to 1e9: identical mesh, radiosity proportional") {
  Scene ref = loadScene(openRoom(1.0, 1.0, ""));
  Solver a(ref, coarse());
  a.solve();
  requireFinite(a);
  CHECK(balanceError(a) < 0.02);
  for (double k : {1e-6, 1e-3, 1e3, 1e9}) {
    CAPTURE(k);
    Scene sk = loadScene(openRoom(1.0, k, ""));
    Solver b(sk, coarse());
    b.solve();
    requireFinite(b);
    REQUIRE(b.hierarchy().size() == a.hierarchy().size());
    REQUIRE(b.links().size() == a.links().size());
    double worst = 0.0;
    for (uint32_t id = 0; id < a.hierarchy().size(); ++id) {
      worst = std::max(worst, test::relDiff(b.radiosity(id).g, k * a.radiosity(id).g));
      worst = std::max(worst, test::relDiff(b.irradiance(id).g, k * a.irradiance(id).g));
    }
    MESSAGE("worst relative deviation from proportionality: " << worst);
    CHECK(worst < 1e-9);
    CHECK(std::abs(balanceError(b) - balanceError(a)) < 1e-9);
    RGB pa = probeIrradiance(a, V(1.5, 0, 1.5), V(0, 1, 0), ProbeOptions{});
    RGB pb = probeIrradiance(b, V(1.5, 0, 1.5), V(0, 1, 0), ProbeOptions{});
    CHECK(test::relDiff(pb.g, k * pa.g) < 1e-9);
  }
}

TEST_CASE("scene scale from 1e-4 to 1e4: same mesh, same irradiance") {
  Scene ref = loadScene(openRoom(1.0, 1.0, "_s"));
  Solver a(ref, coarse());
  a.solve();
  for (double k : {1e-4, 1e-2, 1e2, 1e4}) {
    CAPTURE(k);
    Scene sk = loadScene(openRoom(k, 1.0, "_s"));
    Solver b(sk, coarse());
    b.solve();
    requireFinite(b);
    REQUIRE(b.hierarchy().size() == a.hierarchy().size());
    REQUIRE(b.links().size() == a.links().size());
    double worst = 0.0;
    for (uint32_t id = 0; id < a.hierarchy().size(); ++id)
      worst = std::max(worst, test::relDiff(b.irradiance(id).g, a.irradiance(id).g));
    MESSAGE("worst relative irradiance deviation: " << worst);
    // Every stored quantity is dimensionless (form factors, spreads, slopes per scene extent), so
    // only double round-off separates the scales
    CHECK(worst < 1e-12);
    CHECK(std::abs(balanceError(b) - balanceError(a)) < 1e-6);
    RGB pa = probeIrradiance(a, V(1.5, 0, 1.5), V(0, 1, 0), ProbeOptions{});
    RGB pb = probeIrradiance(b, V(1.5, 0, 1.5) * k, V(0, 1, 0), ProbeOptions{});
    // Probe rays are seeded by the point's coordinates, so a scaled point draws other samples:
    // the two agree to the probe's sampling noise, not to round-off
    CHECK(test::relDiff(pb.g, pa.g) < 0.01);
  }
}

TEST_CASE("surfaces meeting at an edge: finite, closed-form power transfer, energy balances") {
  // An emitting 1 x 1 square (floor, black) and a grey 1 x 1 wall standing on its edge x = 1. The
  // kernel is singular along the shared edge.
  test::ObjBuilder b;
  b.material("light", V(0.0), V(1.0 / kPi));
  b.material("grey", V(0.5));
  b.rect("light", V(0, 0, 0), V(0, 0, 1), V(1, 0, 0));  // floor y=0, faces +y, E = 1
  b.rect("grey", V(1, 0, 0), V(0, 0, 1), V(0, 1, 0));   // wall x=1, faces -x
  Scene scene = loadScene(b.write("shared_edge"));
  Solver s(scene, SolverOptions{});
  s.solve();
  requireFinite(s);
  // Power reaching the wall: E A_floor F(floor -> wall) = A_wall * mean irradiance of the wall
  const double F = closedform::perpendicularRectangles(1.0, 1.0, 1.0);
  const double H = meanIrradiance(s, 1);
  MESSAGE("wall mean irradiance " << H << ", closed form " << F);
  CHECK(test::relDiff(H, F) < 0.01);
  CHECK(balanceError(s) < 0.01);
  // Probes on the wall right at the shared edge: finite, at most the irradiance of a half-space
  for (double d : {1e-3, 1e-6, 1e-9, 0.0}) {
    CAPTURE(d);
    RGB p = probeIrradiance(s, V(1, d, 0.5), V(-1, 0, 0), ProbeOptions{});
    CHECK(std::isfinite(p.g));
    CHECK(p.g <= 0.5 + 1e-9);
    CHECK(p.g >= 0.0);
  }
}

TEST_CASE("parallel surfaces a hair apart (1e-6 of the scene size)") {
  // Two 1 x 1 squares facing each other at distance 1e-6: the upper one emits (black), the lower
  // one is grey. F between them is 1 - O(gap).
  const double gap = 1e-6;
  test::ObjBuilder b;
  b.material("light", V(0.0), V(1.0 / kPi));
  b.material("grey", V(0.5));
  b.rect("grey", V(0, 0, 0), V(0, 0, 1), V(1, 0, 0));     // y=0, faces +y
  b.rect("light", V(0, gap, 0), V(1, 0, 0), V(0, 0, 1));  // y=gap, faces -y
  Scene scene = loadScene(b.write("hair_gap"));
  Solver s(scene, coarse());
  s.solve();
  requireFinite(s);
  const double F = closedform::parallelRectangles(1.0, 1.0, gap);
  const double H = meanIrradiance(s, 0);
  MESSAGE("lower square mean irradiance " << H << ", closed form " << F << "; "
                                          << s.hierarchy().size() << " elements, "
                                          << s.links().size() << " links");
  CHECK(test::relDiff(H, F) < 0.01);
  CHECK(balanceError(s) < 0.01);
  RGB p = probeIrradiance(s, V(0.5, 0, 0.5), V(0, 1, 0), ProbeOptions{});
  CHECK(std::isfinite(p.g));
  CHECK(test::relDiff(p.g, 1.0) < 0.01);
}

TEST_CASE("slivers of aspect 1e4: receiver and emitter") {
  // A 10 x 1e-3 grey strip on the floor under a 1 x 1 light at height 1, and a 1e-4 x 1 emitting
  // sliver beside a grey 1 x 1 square (both facing up at y = 0.5 and 0: the sliver faces down).
  test::ObjBuilder b;
  b.material("light", V(0.0), V(1.0 / kPi));
  b.material("grey", V(0.5));
  b.rect("grey", V(-5, 0, -5e-4), V(0, 0, 1e-3), V(10, 0, 0));  // strip, faces +y
  b.rect("light", V(-0.5, 1, -0.5), V(1, 0, 0), V(0, 0, 1));    // light, faces -y, E = 1
  Scene scene = loadScene(b.write("sliver_receiver"));
  // The strip takes 1% of the light's power: a threshold relative to the emitted power refines it
  // only when eps is small against that
  SolverOptions o;
  o.eps = 2e-5;
  Solver s(scene, o);
  s.solve();
  requireFinite(s);
  std::vector<Vec3> light = {V(-0.5, 1, -0.5), V(0.5, 1, -0.5), V(0.5, 1, 0.5), V(-0.5, 1, 0.5)};
  double worst = 0.0;
  for (double x : {0.0, 0.4, 1.0, 2.0, 4.5}) {
    CAPTURE(x);
    uint32_t leaf = s.hierarchy().findLeaf(0, scene.patches[0].to2D(V(x, 0, 0)));
    std::vector<Vec3> pts;
    s.hierarchy().stratified(leaf, 64, 5, pts);
    double mean = 0.0;
    for (const Vec3 &q : pts) mean += pointToPolygon(q, V(0, 1, 0), light, V(0, -1, 0)) / 64.0;
    double peak = pointToPolygon(V(0.0), V(0, 1, 0), light, V(0, -1, 0));
    worst = std::max(worst, std::abs(s.irradiance(leaf).g - mean) / peak);
    RGB p = probeIrradiance(s, V(x, 0, 0), V(0, 1, 0), ProbeOptions{});
    CHECK(std::isfinite(p.g));
    CHECK(test::relDiff(p.g, pointToPolygon(V(x, 0, 0), V(0, 1, 0), light, V(0, -1, 0))) < 1e-6);
  }
  MESSAGE("strip: worst leaf error / peak " << worst << ", " << s.hierarchy().leafCount()
                                            << " leaves");
  CHECK(worst < 0.02);
  CHECK(balanceError(s) < 0.01);

  test::ObjBuilder c;
  c.material("light", V(0.0), V(1.0 / kPi));
  c.material("grey", V(0.5));
  c.rect("grey", V(0, 0, 0), V(0, 0, 1), V(1, 0, 0));          // square y=0, faces +y
  c.rect("light", V(0.5, 0.5, 0), V(1e-4, 0, 0), V(0, 0, 1));  // sliver y=0.5, faces -y
  Scene scene2 = loadScene(c.write("sliver_emitter"));
  Solver s2(scene2, SolverOptions{});
  s2.solve();
  requireFinite(s2);
  // Power from the sliver reaching the square, against the closed-form kernel integrated over it
  const std::vector<Vec3> sliver = {V(0.5, 0.5, 0), V(0.5001, 0.5, 0), V(0.5001, 0.5, 1),
                                    V(0.5, 0.5, 1)};
  double exact = 0.0;
  const int n = 64;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      exact += pointToPolygon(V((i + 0.5) / n, 0, (j + 0.5) / n), V(0, 1, 0), sliver, V(0, -1, 0)) /
               double(n * n);
  const double H = meanIrradiance(s2, 0);
  MESSAGE("square under the sliver: mean irradiance " << H << ", closed form " << exact);
  CHECK(test::relDiff(H, exact) < 0.01);
  CHECK(balanceError(s2) < 0.01);
}

TEST_CASE("integrating cube (CIE 171:2006 TC 5.8): mean irradiance is Phi / (S (1 - rho))") {
  // A unit cube whose ceiling is a 3 x 3 grid of quads, the middle one (0.1 x 0.1) the lamp,
  // every surface of reflectance rho (scenes/integrating-cube). Sumpner's relation holds for
  // the area-weighted mean irradiance over the whole inner surface, S = 6.
  // Lighting programs are held to 0.1% here up to rho 0.99 and to 1% at 0.999 (CIE 171:2006);
  // measured 2e-9 to 6e-9 (docs/numerics.md)
  for (double rho : {0.5, 0.9, 0.99, 0.999}) {
    CAPTURE(rho);
    test::ObjBuilder b;
    b.material("wall", V(rho));
    b.material("lamp", V(rho), V(1.0));
    b.rect("wall", V(0, 0, 0), V(0, 0, 1), V(1, 0, 0));  // floor, faces +y
    b.rect("wall", V(0, 0, 0), V(1, 0, 0), V(0, 1, 0));
    b.rect("wall", V(0, 0, 1), V(0, 1, 0), V(1, 0, 0));
    b.rect("wall", V(0, 0, 0), V(0, 1, 0), V(0, 0, 1));
    b.rect("wall", V(1, 0, 0), V(0, 0, 1), V(0, 1, 0));
    const double cut[4] = {0.0, 0.45, 0.55, 1.0};
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 3; ++k)  // the ceiling faces -y
        b.rect(i == 1 && k == 1 ? "lamp" : "wall", V(cut[i], 1, cut[k]),
               V(cut[i + 1] - cut[i], 0, 0), V(0, 0, cut[k + 1] - cut[k]));
    Scene scene = loadScene(b.write("integrating_cube"));
    Solver s(scene, SolverOptions{});
    s.solve();
    const Hierarchy &h = s.hierarchy();
    double area = 0.0, AH = 0.0;
    for (uint32_t id = 0; id < h.size(); ++id)
      if (h[id].isLeaf()) area += h[id].area, AH += h[id].area * luminance(s.irradiance(id));
    const double phi = luminance(s.energy().emitted);
    const double sumpner = phi / (area * (1.0 - rho));
    MESSAGE("rho " << rho << ": mean irradiance " << AH / area << ", Sumpner " << sumpner);
    CHECK(std::abs(area - 6.0) < 1e-9);
    CHECK(test::relDiff(AH / area, sumpner) < 1e-3);
    CHECK(luminance(s.energy().escaped) == 0.0);
  }
}

TEST_CASE("one-lamp furnace: Sumpner's mean irradiance at rho 0.9 and 0.99") {
  // The furnace's 24 quads (a unit cube, 2 x 2 a face), one ceiling quad alone emitting, every
  // surface of reflectance rho: radiosity varies over the room, unlike the uniform furnace, and
  // the mean irradiance over the whole inner surface is still Phi / (S (1 - rho)), S = 6
  for (double rho : {0.9, 0.99}) {
    CAPTURE(rho);
    test::ObjBuilder b;
    b.material("wall", V(rho));
    b.material("lamp", V(rho), V(1.0));
    test::addClosedBoxOf(
        b, [](int face, int i, int j) { return face == 1 && i == 0 && j == 0 ? "lamp" : "wall"; },
        1.0, 2);
    Scene scene = loadScene(b.write("one_lamp_furnace"));
    Solver s(scene, SolverOptions{});
    s.solve();
    requireFinite(s);
    const Hierarchy &h = s.hierarchy();
    double area = 0.0, AH = 0.0;
    for (uint32_t id : h.leaves())
      area += h[id].area, AH += h[id].area * luminance(s.irradiance(id));
    const double phi = luminance(s.energy().emitted);
    MESSAGE("rho " << rho << ": mean irradiance " << AH / area << ", Sumpner "
                   << phi / (area * (1.0 - rho)));
    CHECK(test::relDiff(phi, kPi * 0.25) < 1e-12);
    CHECK(test::relDiff(AH / area, phi / (area * (1.0 - rho))) < 1e-3);  // measured 4e-8, 1e-9
    CHECK(luminance(s.energy().escaped) == 0.0);
  }
}

TEST_CASE("scenes/integrating-cube: Sumpner's mean irradiance, nothing escapes") {
  Scene scene = loadScene(test::sourceDir() + "/scenes/integrating-cube/integrating-cube.obj");
  REQUIRE(scene.patches.size() == 14);  // the lamp is flush with the ceiling: no black back
  Solver s(scene, SolverOptions{});
  s.solve();
  const Hierarchy &h = s.hierarchy();
  double area = 0.0, AH = 0.0;
  for (uint32_t id = 0; id < h.size(); ++id)
    if (h[id].isLeaf()) area += h[id].area, AH += h[id].area * luminance(s.irradiance(id));
  const double phi = kPi * 0.01;
  CHECK(test::relDiff(luminance(s.energy().emitted), phi) < 1e-12);
  CHECK(test::relDiff(AH / area, phi / (6.0 * (1.0 - 0.9))) < 1e-3);
  CHECK(luminance(s.energy().escaped) == 0.0);
  CHECK(luminance(s.energy().absorbedBack) == 0.0);
}

TEST_CASE("sealed box with a hanging one-sided lamp: its back absorbs, nothing escapes") {
  // A closed unit box and a one-sided 0.2 x 0.2 lamp facing down 5 cm under its ceiling. The
  // light reaching the lamp's back is absorbed there (a black back face): emitted = absorbed
  // (by the fronts and by the back), and a sealed box lets nothing escape.
  // The balance holds to the solver's tolerance (1e-4): measured 4.6e-6 and 1.2e-5 at rho 0.5
  // and 0.9. At 0.99 the iteration's own tolerance is most of it (what is left of the total
  // power, relative to sum A B, which is 100 times the emitted power there: -9.3e-5), so that
  // case iterates to 1e-5 and shows what the links leave, 1.2e-7 (docs/numerics.md; 0.999 and
  // 0.9999, slower to solve, in bench/enclosures.py)
  for (double rho : {0.5, 0.9, 0.99}) {
    CAPTURE(rho);
    test::ObjBuilder b;
    b.material("wall", V(rho));
    b.material("lamp", V(rho), V(1.0));
    b.rect("wall", V(0, 0, 0), V(0, 0, 1), V(1, 0, 0));  // floor, faces +y
    b.rect("wall", V(0, 1, 0), V(1, 0, 0), V(0, 0, 1));  // ceiling, faces -y
    b.rect("wall", V(0, 0, 0), V(1, 0, 0), V(0, 1, 0));
    b.rect("wall", V(0, 0, 1), V(0, 1, 0), V(1, 0, 0));
    b.rect("wall", V(0, 0, 0), V(0, 1, 0), V(0, 0, 1));
    b.rect("wall", V(1, 0, 0), V(0, 0, 1), V(0, 1, 0));
    b.rect("lamp", V(0.4, 0.95, 0.4), V(0.2, 0, 0), V(0, 0, 0.2));  // faces -y
    Scene scene = loadScene(b.write("sealed_box"));
    // The lamp's black back: a reversed copy of a material that neither reflects nor emits
    REQUIRE(scene.patches.size() == 8);
    const Patch &back = scene.patches.back();
    CHECK(back.reversed);
    CHECK(scene.materialOf(back).emitterBack);
    CHECK(scene.materialOf(back).name == "lamp (back)");
    CHECK(maxComponent(scene.materialOf(back).reflectance) == 0.0);
    CHECK(!scene.materialOf(back).isEmitter());
    CHECK(back.normal.y == doctest::Approx(1.0));
    SolverOptions o;
    if (rho == 0.99) o.tolerance = 1e-5;
    Solver s(scene, o);
    s.solve();
    requireFinite(s);
    const EnergyBalance &e = s.energy();
    const double emitted = luminance(e.emitted), backShare = luminance(e.absorbedBack) / emitted;
    MESSAGE("rho " << rho << ": back " << backShare << ", balance " << balanceError(s));
    CHECK(luminance(e.escaped) == 0.0);
    CHECK(backShare > 0.0);
    CHECK(backShare < luminance(e.absorbed) / emitted);
    CHECK(balanceError(s) < 1e-4);
  }
}

TEST_CASE("100 lamps hung 1 cm under a ceiling: their backs absorb, the balance closes") {
  // The room of bench/many_lights.py: a closed 4 x 3 x 4 room of reflectance 0.7, a 10 x 10
  // grid of one-sided 16 cm lamps facing down 1 cm under its ceiling, each with a black back
  // across the gap. Their sums are far off at first and cross the scales' limits between
  // sweeps; the balance was off by 5% while those leaves switched their scales on and off
  test::ObjBuilder b;
  b.material("wall", V(0.7));
  b.material("lamp", V(0.0), V(10.0));
  const double W = 4.0, H = 3.0, D = 4.0;
  b.rect("wall", V(0, 0, 0), V(0, 0, D), V(W, 0, 0));  // floor, faces +y
  b.rect("wall", V(0, H, 0), V(W, 0, 0), V(0, 0, D));  // ceiling, faces -y
  b.rect("wall", V(0, 0, 0), V(W, 0, 0), V(0, H, 0));
  b.rect("wall", V(0, 0, D), V(0, H, 0), V(W, 0, 0));
  b.rect("wall", V(0, 0, 0), V(0, H, 0), V(0, 0, D));
  b.rect("wall", V(W, 0, 0), V(0, 0, D), V(0, H, 0));
  const int n = 10;
  const double side = 1.6 / n, pitch = 2.4 / n;
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < n; ++k)
      b.rect(
          "lamp",
          V(0.8 + i * pitch + (pitch - side) / 2, H - 0.01, 0.8 + k * pitch + (pitch - side) / 2),
          V(side, 0, 0), V(0, 0, side));  // faces -y
  Scene scene = loadScene(b.write("hung_lamps"));
  REQUIRE(scene.patches.size() == 6 + 2 * n * n);
  Solver s(scene, SolverOptions{});
  s.solve();
  requireFinite(s);
  const EnergyBalance &e = s.energy();
  const double backShare = luminance(e.absorbedBack) / luminance(e.emitted);
  MESSAGE("back " << backShare << ", balance " << balanceError(s));
  CHECK(luminance(e.escaped) == 0.0);
  CHECK(backShare > 0.01);
  CHECK(backShare < 0.1);
  CHECK(balanceError(s) < 1e-3);  // measured 1.5e-4
}

TEST_CASE("two-sided plate lit from both sides: each side its closed form, no leak between them") {
  // A two-sided unit plate at y = 0 between two black unit lamps directly opposed to it at
  // y = +c (facing down, L = 1) and y = -c (facing up, L = 3). The lamps reflect nothing, so
  // each side's mean irradiance is the lamp's radiosity pi L times the form factor between
  // parallel, directly opposed squares, and neither side sees the other lamp.
  const double c = 0.5;
  test::ObjBuilder b;
  b.material("plate", V(0.5));
  b.material("top", V(0.0), V(1.0));
  b.material("bottom", V(0.0), V(3.0));
  b.rect("plate", V(0, 0, 0), V(0, 0, 1), V(1, 0, 0));    // front faces +y
  b.rect("top", V(0, c, 0), V(1, 0, 0), V(0, 0, 1));      // faces -y
  b.rect("bottom", V(0, -c, 0), V(0, 0, 1), V(1, 0, 0));  // faces +y
  const std::string obj = b.write("two_sided_plate");
  const std::string json = test::writeFile(
      "two_sided_plate.json", R"({"hrad_scene": 1, "geometry": [{"file": ")" + obj +
                                  R"("}], "materials": {"plate": {"two_sided": true}}})");
  Scene scene = loadScene(json);
  // The plate and its reversed copy, and the lamps (whose backs face nothing: no black backs)
  REQUIRE(scene.patches.size() == 4);
  Solver s(scene, SolverOptions{});
  s.solve();
  requireFinite(s);
  // Parallel, directly opposed squares of side a at distance c (X = Y = a / c)
  const double X = 1.0 / c, Y = X;
  const double F = 2.0 / (kPi * X * Y) *
                   (std::log(std::sqrt((1 + X * X) * (1 + Y * Y) / (1 + X * X + Y * Y))) +
                    X * std::sqrt(1 + Y * Y) * std::atan(X / std::sqrt(1 + Y * Y)) +
                    Y * std::sqrt(1 + X * X) * std::atan(Y / std::sqrt(1 + X * X)) -
                    X * std::atan(X) - Y * std::atan(Y));
  for (uint32_t p = 0; p < 2; ++p) {
    const Patch &P = scene.patches[p];
    REQUIRE(scene.materialOf(P).name == "plate");
    const double L = P.reversed ? 3.0 : 1.0;
    const double H = meanIrradiance(s, p);
    MESSAGE(std::string(P.reversed ? "bottom" : "top")
            << " side: " << H << ", closed form " << kPi * L * F << ", relative error "
            << test::relDiff(H, kPi * L * F));
    CHECK(test::relDiff(H, kPi * L * F) < 1e-4);
  }
  CHECK(luminance(s.energy().absorbedBack) == 0.0);
}
