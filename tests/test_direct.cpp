// Luminaires, sun and sky in the solve (radiosity/direct.h, docs/lighting.md): point sources
// against I cos / d^2, the skies against their closed forms, the sun through a window, the
// energy balance, a scaled scene, and the renderer's direct light.
#include <doctest/doctest.h>

#include "cli_util.h"
#include "direct_fixtures.h"
#include "test_util.h"

#include "image/falsecolor.h"
#include "image/png.h"
#include "radiosity/formfactor.h"
#include "radiosity/probe.h"
#include "radiosity/solver.h"
#include "render/render.h"
#include "scene/scene.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using namespace hrad;
using test::fastOptions;
using test::loadJson;
using test::lux;
using test::ObjBuilder;
using test::relDiff;
using V = glm::dvec3;

namespace {

void copyData(const std::string &file) {
  const fs::path to = test::tempDir() / file;
  if (!fs::exists(to)) fs::copy_file(fs::path(test::sourceDir()) / "tests" / "data" / file, to);
}

// Solid angle of the rectangle [x1, x2] x [z1, z2] at height h, seen from the origin above it
double rectangleSolidAngle(double x1, double x2, double z1, double z2, double h) {
  auto f = [h](double x, double z) {
    return std::atan(x * z / (h * std::sqrt(x * x + z * z + h * h)));
  };
  return f(x2, z2) - f(x1, z2) - f(x2, z1) + f(x1, z1);
}

// Sum of A H_direct over the leaves of the patches made of `material`
RGB directPower(const Solver &s, const std::string &material) {
  RGB sum(0.0);
  const Scene &scene = s.scene();
  for (uint32_t id : s.hierarchy().leaves())
    if (scene.materialOf(s.hierarchy().patchOf(id)).name == material)
      sum += s.hierarchy()[id].area * s.state().Hdirect[id];
  return sum;
}

// A grey floor [-4, 4]^2 (y = 0, facing up) and a black square at height 1 facing down
void writeFloorWithOccluder(const std::string &name, double scale) {
  ObjBuilder b;
  b.setScale(scale);
  b.material("floor", V(0.5));
  b.material("black", V(0.0));
  b.rect("floor", V(-4, 0, -4), V(0, 0, 8), V(8, 0, 0));
  b.rect("black", V(1, 1, -0.2), V(1, 0, 0), V(0, 0, 1));
  b.write(name);
}

// lambertian_1000cd.ies: I = 1000 cos(gamma) cd downward (an IES table at 1 degree steps, linear
// in between: within 4e-5 of the cosine), nothing upward
void writeLambertianIes() {
  std::ofstream f(test::tempDir() / "lambertian_1000cd.ies");
  f << "IESNA:LM-63-2002\n[TEST] hrad test data: a Lambertian source\nTILT=NONE\n"
    << "1 -1 1 91 1 1 2 0.4 0.4 0\n1.0 1.0 0\n";
  for (int g = 0; g <= 90; ++g) f << g << (g == 90 ? "\n" : " ");
  f << "0\n";
  for (int g = 0; g <= 90; ++g) f << 1000.0 * std::cos(g * kPi / 180.0) << (g == 90 ? "\n" : " ");
}

}  // namespace

TEST_CASE("direct: an isotropic 1000 cd IES source gives E = I cos / d^2, shadows and balance") {
  copyData("isotropic_1000cd.ies");
  writeFloorWithOccluder("iso_floor", 1.0);
  const Scene scene = loadJson("iso", "iso_floor", R"(,
    "luminaires": [{"file": "isotropic_1000cd.ies", "position": [0.5, 2, 0.3]}])");
  Solver solver(scene, fastOptions());
  solver.solve();
  const ProbeOptions po;
  // Probes: 1000 cd x cos / d^2 = 1000 h / d^3 lux, h = 2
  for (const V x : {V(0.5, 0, 0.3), V(-2, 0, 1), V(3.9, 0, -3.9), V(1.2, 0, 2.0)}) {
    const double d = glm::length(V(0.5, 2, 0.3) - x);
    CAPTURE(x.x);
    CHECK(relDiff(lux(probeDirect(solver, x, V(0, 1, 0), po)), 1000.0 * 2.0 / (d * d * d)) < 1e-12);
  }
  // A tilted sensor: the cosine is the sensor's
  {
    const V x(-1, 0.5, 0.3), n = glm::normalize(V(1, 1, 0));
    const V w = V(0.5, 2, 0.3) - x;
    const double d = glm::length(w);
    CHECK(relDiff(lux(probeDirect(solver, x, n, po)), 1000.0 * glm::dot(n, w) / d / (d * d)) <
          1e-12);
  }
  // In the occluder's shadow (floor x in [1.5, 3.5], z in [-0.7, 1.3]): nothing
  CHECK(lux(probeDirect(solver, V(2.5, 0, 0.3), V(0, 1, 0), po)) == 0.0);
  // The leaves' direct light over the floor: I times the solid angle the floor shows the
  // source, less the occluder's shadow
  const double I = 1000.0 / light::kLumensPerWatt;  // W/sr
  const double onFloor = I * (rectangleSolidAngle(-4.5, 3.5, -4.3, 3.7, 2.0) -
                              rectangleSolidAngle(0.5, 1.5, -0.5, 0.5, 1.0));
  CHECK(relDiff(directPower(solver, "floor").g, onFloor) < 2e-3);
  // The energy report: the luminaire's 4 pi I emitted; its light that meets no front face (the
  // upper hemisphere, the occluder's back) escapes
  const EnergyBalance &e = solver.energy();
  CHECK(relDiff(e.emitted.g, 4.0 * kPi * I) < 1e-12);
  const double balance = (e.emitted.g - e.absorbed.g - e.escaped.g) / e.emitted.g;
  CHECK(std::abs(balance) < 2e-3);
  // Direct escape alone: emitted - what reaches the floor (the floor absorbs half and sends
  // half up, some of it to the occluder's black front)
  CHECK(e.escaped.g > 4.0 * kPi * I - onFloor);
  CHECK(e.escaped.g < 4.0 * kPi * I - 0.5 * onFloor);
}

TEST_CASE("direct: a luminous opening is an area source near it, a point source far from it") {
  // A Lambertian distribution, I = 1000 cos(gamma) cd (an IES table at 1 degree steps, linear
  // in between: within 4e-5 of the cosine), from a 0.4 x 0.4 m opening facing down at height
  // 2: the opening's radiance is I / (A cos) = 1000 / A, so the irradiance at x is
  // pi (1000 / A) F(x -> opening) lux, F the point-to-polygon form factor
  writeLambertianIes();
  writeFloorWithOccluder("opening_floor", 1.0);
  const std::vector<V> opening = {V(0.3, 2, 0.1), V(0.7, 2, 0.1), V(0.7, 2, 0.5), V(0.3, 2, 0.5)};
  const Scene withOpening = loadJson("opening", "opening_floor", R"(,
    "luminaires": [{"file": "lambertian_1000cd.ies", "position": [0.5, 2, 0.3],
                    "opening": [[0.3, 2, 0.1], [0.7, 2, 0.1], [0.7, 2, 0.5], [0.3, 2, 0.5]]}])");
  const Scene point = loadJson("opening_point", "opening_floor", R"(,
    "luminaires": [{"file": "lambertian_1000cd.ies", "position": [0.5, 2, 0.3]}])");
  Solver s(withOpening, fastOptions()), sp(point, fastOptions());
  s.solve(), sp.solve();
  const ProbeOptions po;  // 256 points on the opening
  const double L = 1000.0 / 0.16;
  // Under it, near (0.3 m) and far (2 m), and off to the side; sensors facing up and tilted
  for (const auto &[x, n] : {std::pair{V(0.5, 1.7, 0.3), V(0, 1, 0)},
                             {V(0.6, 1.85, 0.2), V(0, 1, 0)},
                             {V(0.5, 0, 0.3), V(0, 1, 0)},
                             {V(-2, 0, 1), V(0, 1, 0)},
                             {V(0.0, 1.5, 0.3), glm::normalize(V(1, 1, 0))}}) {
    CAPTURE(x.y);
    const double F = pointToPolygon(x, n, opening, V(0, -1, 0));
    const double E = lux(probeDirect(s, x, n, po)), Ep = lux(probeDirect(sp, x, n, po));
    MESSAGE("opening " << E << " lux, closed form " << kPi * L * F << ", point source " << Ep);
    CHECK(relDiff(E, kPi * L * F) < 5e-3);
    // Far from the opening the point source comes close (1.3% at 2 m under it, 0.5% at 3.3 m);
    // near it, not
    const double d = glm::length(V(0.5, 2, 0.3) - x);
    if (d > 1.5) CHECK(relDiff(Ep, E) < 0.02);
    if (d < 0.5) CHECK(relDiff(Ep, E) > 0.05);
  }
  // The occluder (x in [1, 2] at height 1) casts a penumbra: the floor at x = 1.6 sees the
  // opening's part x < 0.4 past the occluder's edge, and the point source at x = 0.5 not
  // (its shadow starts at x = 1.5; the opening's umbra at 1.7)
  const V edge(1.6, 0, 0.3);
  const double Eedge = lux(probeDirect(s, edge, V(0, 1, 0), po));
  const double Eopen = kPi * L * pointToPolygon(edge, V(0, 1, 0), opening, V(0, -1, 0));
  CHECK(Eedge > 0.0);
  CHECK(Eedge < 0.9 * Eopen);
  CHECK(lux(probeDirect(sp, edge, V(0, 1, 0), po)) == 0.0);
  // The energy report counts the same flux (the opening moves where it leaves, not how much)
  CHECK(relDiff(s.energy().emitted.g, sp.energy().emitted.g) < 1e-12);
  const EnergyBalance &e = s.energy();
  CHECK(std::abs((e.emitted.g - e.absorbed.g - e.escaped.g) / e.emitted.g) < 5e-3);
}

TEST_CASE("direct: an asymmetric IES file against its interpolated intensity, aimed and spun") {
  copyData("asymmetric_tilt.ies");
  writeFloorWithOccluder("asym_floor", 1.0);
  const Scene scene = loadJson("asym", "asym_floor", R"(,
    "luminaires": [{"file": "asymmetric_tilt.ies", "position": [-1, 2.5, -1],
                    "aim": {"tilt": 20, "azimuth": 60}, "spin": 15, "multiplier": 1.5}])");
  REQUIRE(scene.luminaires.size() == 1);
  const light::Luminaire &l = scene.luminaires[0];
  Solver solver(scene, fastOptions());
  solver.solve();
  const ProbeOptions po;
  int lit = 0;
  for (int i = 0; i < 7; ++i)
    for (int j = 0; j < 7; ++j) {
      const V x(-3.8 + 1.2 * i, 0.0, -3.7 + 1.2 * j);
      if (x.x > 0.9 && x.x < 3.8 && x.z > -1.2 && x.z < 1.8) continue;  // near the shadow
      const V w = l.position - x;
      const double d = glm::length(w);
      const double expected = l.intensityToward(-w / d) * (w.y / d) / (d * d);
      CAPTURE(x.x);
      CAPTURE(x.z);
      CHECK(relDiff(lux(probeDirect(solver, x, V(0, 1, 0), po)), expected) < 1e-12);
      lit += expected > 0.0;
    }
  CHECK(lit > 30);
  // The file's planes differ (100, 300, 200, 400 cd at C 0, 90, 180, 270): the light is not
  // rotationally symmetric about the aim
  CHECK(l.intensityToward(l.frame.toScene(light::directionOf(0.0, 40.0))) !=
        doctest::Approx(l.intensityToward(l.frame.toScene(light::directionOf(90.0, 40.0)))));
  const EnergyBalance &e = solver.energy();
  CHECK(relDiff(e.emitted.g, l.flux() / light::kLumensPerWatt) < 1e-12);
  CHECK(std::abs((e.emitted.g - e.absorbed.g - e.escaped.g) / e.emitted.g) < 2e-3);
}

TEST_CASE("direct: a scene scaled by 1000 in millimetres gives the same mesh and lux") {
  copyData("isotropic_1000cd.ies");
  writeFloorWithOccluder("m_floor", 1.0);
  writeFloorWithOccluder("mm_floor", 1000.0);
  const Scene m = loadJson("m", "m_floor", R"(,
    "luminaires": [{"file": "isotropic_1000cd.ies", "position": [0.5, 2, 0.3]}])");
  const Scene mm = loadJson("mm", "mm_floor", R"(, "unit": "mm",
    "luminaires": [{"file": "isotropic_1000cd.ies", "position": [500, 2000, 300]}])");
  Solver a(m, fastOptions()), b(mm, fastOptions());
  a.solve();
  b.solve();
  CHECK(a.hierarchy().size() == b.hierarchy().size());
  CHECK(a.hierarchy().leafCount() == b.hierarchy().leafCount());
  CHECK(a.links().size() == b.links().size());
  // Irradiance in W/m^2 is the same; powers in the report are per m^2 of the scene unit
  CHECK(relDiff(lux(probeIrradiance(a, V(-1, 0, 1), V(0, 1, 0), ProbeOptions{})),
                lux(probeIrradiance(b, V(-1000, 0, 1000), V(0, 1, 0), ProbeOptions{}))) < 1e-6);
  CHECK(relDiff(a.energy().absorbed.g * 1e6, b.energy().absorbed.g) < 1e-6);
}

TEST_CASE("direct: uniform and overcast skies on unobstructed planes, closed forms") {
  ObjBuilder b;
  b.material("black", V(0.0));
  b.rect("black", V(-5, 0, -5), V(0, 0, 10), V(10, 0, 0));
  b.write("sky_floor");
  const Scene uniform = loadJson("uniform", "sky_floor", R"(,
    "site": {"ground_reflectance": 0.2},
    "sky": {"type": "uniform", "zenith_luminance": 1000})");
  const Scene overcast = loadJson("overcast", "sky_floor", R"(,
    "sky": {"type": "overcast", "zenith_luminance": 1000})");
  Solver su(uniform, fastOptions()), so(overcast, fastOptions());
  su.solve();
  so.solve();
  const ProbeOptions po;
  const V up(0, 1, 0);
  // Horizontal: pi L and 7 pi Lz / 9
  CHECK(relDiff(lux(probeDirect(su, V(0.3, 0, 0.2), up, po)), kPi * 1000.0) < 1e-12);
  CHECK(relDiff(lux(probeDirect(so, V(0.3, 0, 0.2), up, po)), 7.0 * kPi * 1000.0 / 9.0) < 1e-12);
  // Every leaf of the floor gets the same; nothing is refined
  for (uint32_t id : so.hierarchy().leaves())
    CHECK(relDiff(lux(so.state().Hdirect[id]), 7.0 * kPi * 1000.0 / 9.0) < 1e-12);
  CHECK(so.hierarchy().size() == 1);
  // Vertical, far from the floor: half the sky and half the ground; uniform pi L (1 + rho) / 2,
  // overcast Lz (pi / 2 + 4 / 3) / 3 (black ground)
  const V x(100, 1, 0), east(1, 0, 0);
  CHECK(relDiff(lux(probeDirect(su, x, east, po)), kPi * 1000.0 * 1.2 / 2.0) < 1e-12);
  CHECK(relDiff(lux(probeDirect(so, x, east, po)), 1000.0 * (kPi / 2.0 + 4.0 / 3.0) / 3.0) < 1e-12);
  // Energy: what arrives is absorbed by the black floor
  const EnergyBalance &e = so.energy();
  CHECK(relDiff(e.emitted.g, 100.0 * 7.0 * kPi * 1000.0 / 9.0 / light::kLumensPerWatt) < 1e-12);
  CHECK(relDiff(e.absorbed.g, e.emitted.g) < 1e-12);
}

namespace {
// A closed black box [0, 4] x [0, 3] x [0, 4] facing in, with a 1 x 1 skylight at the centre
// of its roof
void writeSkylightBox(const std::string &name) {
  ObjBuilder b;
  b.material("black", V(0.0));
  const double s = 4.0, h = 3.0;
  b.rect("black", V(0, 0, 0), V(0, 0, s), V(s, 0, 0));  // floor, up
  b.rect("black", V(0, 0, 0), V(s, 0, 0), V(0, h, 0));  // z = 0, +z
  b.rect("black", V(0, 0, s), V(0, h, 0), V(s, 0, 0));  // z = s, -z
  b.rect("black", V(0, 0, 0), V(0, h, 0), V(0, 0, s));  // x = 0, +x
  b.rect("black", V(s, 0, 0), V(0, 0, s), V(0, h, 0));  // x = s, -x
  // The roof (facing down) around the opening [1.5, 2.5]^2
  b.rect("black", V(0, h, 0), V(s, 0, 0), V(0, 0, 1.5));
  b.rect("black", V(0, h, 2.5), V(s, 0, 0), V(0, 0, 1.5));
  b.rect("black", V(0, h, 1.5), V(1.5, 0, 0), V(0, 0, 1));
  b.rect("black", V(2.5, h, 1.5), V(1.5, 0, 0), V(0, 0, 1));
  b.write(name);
}
}  // namespace

TEST_CASE("direct: a point under a skylight in a closed black roof, both skies") {
  writeSkylightBox("skylight");
  const Scene uniform = loadJson("sl_uniform", "skylight", R"(,
    "sky": {"type": "uniform", "zenith_luminance": 1000})");
  const Scene overcast = loadJson("sl_overcast", "skylight", R"(,
    "sky": {"type": "overcast", "zenith_luminance": 1000})");
  Solver su(uniform, fastOptions()), so(overcast, fastOptions());
  const V x(2, 0, 2), up(0, 1, 0);
  ProbeOptions po;
  // (1024 rays: 9% off, the few that pass the opening; 4096: 1.6%; 16384: 0.4%)
  po.direct.skyRays = 16384;
  // Uniform: pi L times the configuration factor of the opening
  const std::vector<V> opening = {V(1.5, 3, 1.5), V(2.5, 3, 1.5), V(2.5, 3, 2.5), V(1.5, 3, 2.5)};
  const double F = pointToPolygon(x, up, opening, V(0, -1, 0));
  CHECK(F == doctest::Approx(0.0339).epsilon(0.01));
  const double Eu = lux(probeDirect(su, x, up, po));
  CHECK(relDiff(Eu, kPi * 1000.0 * F) < 0.01);
  // Overcast: the integral of L(theta) cos^2 / r^2 over the opening, by the midpoint rule
  double Eo = 0.0;
  const int n = 400;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const V y(1.5 + (i + 0.5) / n, 3.0, 1.5 + (j + 0.5) / n);
      const V d = y - x;
      const double r2 = glm::dot(d, d), c = d.y / std::sqrt(r2);
      Eo += 1000.0 * (1.0 + 2.0 * c) / 3.0 * c * c / r2 / (n * n);
    }
  CHECK(relDiff(lux(probeDirect(so, x, up, po)), Eo) < 0.01);
}

using test::writeWindowRoom;

TEST_CASE("direct: the sun through a window onto a floor, E_sun cos inside, edges in place") {
  writeWindowRoom("sun_room", 0.0);
  // Toward the sun: (0.3, 0.6, -1); light goes along (-0.3, -0.6, 1): a window point
  // (xw, yw, 0) lands on the floor at (xw - 0.5 yw, 0, yw / 0.6)
  const Scene scene = loadJson("sun", "sun_room", R"(,
    "sun": {"direction": [0.3, 0.6, -1], "illuminance": 80000})");
  SolverOptions o = fastOptions();
  o.eps = 2e-4;
  Solver solver(scene, o);
  solver.solve();
  const V s = glm::normalize(V(0.3, 0.6, -1)), up(0, 1, 0);
  const double inside = 80000.0 * s.y;
  ProbeOptions po;
  auto E = [&](double x, double z) { return lux(probeDirect(solver, V(x, 0, z), up, po)); };
  // The centre of the window's patch, and points well inside it
  CHECK(relDiff(E(2.0 - 0.75, 1.5 / 0.6), inside) < 1e-12);
  CHECK(relDiff(E(1.9 - 0.55, 1.1 / 0.6), inside) < 1e-12);
  CHECK(relDiff(E(2.4 - 0.95, 1.9 / 0.6), inside) < 1e-12);
  // Outside it
  CHECK(E(3.0, 2.5) == 0.0);
  CHECK(E(1.0, 1.0) == 0.0);
  // The near edge (the window's sill, yw = 1) at z = 1/0.6: half lit on the line, fully lit or
  // dark a few penumbra widths away (the disc's 0.53 degrees over the 1.95 m the light travels
  // from the sill: 18 mm on the floor along z, spread by 1 / sin(elevation))
  const double zEdge = 1.0 / 0.6, x = 2.0 - 0.5;
  const double penumbra = 1.95 * std::tan(0.53 * kPi / 180.0) / s.y;
  CHECK(E(x, zEdge) == doctest::Approx(0.5 * inside).epsilon(0.05));
  CHECK(relDiff(E(x, zEdge + penumbra), inside) < 1e-12);
  CHECK(E(x, zEdge - penumbra) == 0.0);
  CHECK(E(x, zEdge + 0.25 * penumbra) > 0.5 * inside);
  CHECK(E(x, zEdge - 0.25 * penumbra) < 0.5 * inside);
  // The solve: the floor's direct power is the sun's through the window, E_n A |s . z|
  const double power = 80000.0 / light::kLumensPerWatt * 1.0 * std::abs(s.z);
  CHECK(relDiff(directPower(solver, "floor").g, power) < 5e-3);
  // ... and the floor is refined along the patch's edges, not elsewhere
  const Hierarchy &h = solver.hierarchy();
  double smallest = 1e300;
  for (uint32_t id : h.leaves())
    if (h.patchOf(id).normal.y > 0.5) smallest = std::min(smallest, h[id].area);
  CHECK(smallest < 16.0 / 256.0);
}

TEST_CASE("direct: energy balance with sky and sun through a window, emitted = what enters") {
  writeWindowRoom("day_room", 0.5);
  const Scene scene = loadJson("day", "day_room", R"(,
    "sun": {"direction": [0.3, 0.6, -1], "illuminance": 80000},
    "sky": {"type": "uniform", "zenith_luminance": 5000})");
  Solver solver(scene, fastOptions());
  solver.solve();
  const EnergyBalance &e = solver.energy();
  // What enters: the sun's E_n A |s . z| and the sky's half hemisphere pi L / 2 over the
  // window's 1 m^2 (black ground)
  const V s = glm::normalize(V(0.3, 0.6, -1));
  const double sun = 80000.0 * std::abs(s.z), sky = kPi * 5000.0 / 2.0;
  CHECK(relDiff(solver.directLight().unoccludedSky(V(0, 0, -1)).g * light::kLumensPerWatt, sky) <
        1e-12);
  CHECK(relDiff(lux(e.emitted), sun + sky) < 0.01);
  // Every watt is absorbed or leaves through the window
  CHECK(std::abs(luminance(e.emitted - e.absorbed - e.escaped)) < 0.005 * luminance(e.emitted));
  CHECK(luminance(e.escaped) > 0.005 * luminance(e.emitted));
}

TEST_CASE("direct: renders show the point source's direct light in every mode") {
  copyData("isotropic_1000cd.ies");
  ObjBuilder b;
  b.material("floor", V(0.5));
  b.rect("floor", V(-4, 0, -4), V(0, 0, 8), V(8, 0, 0));
  b.write("render_floor");
  const Scene scene = loadJson("render", "render_floor", R"(,
    "luminaires": [{"file": "isotropic_1000cd.ies", "position": [0.5, 2, 0.3]}])");
  SolverOptions o = fastOptions();
  o.eps = 2e-5;
  Solver solver(scene, o);
  solver.solve();
  for (const V x : {V(0.5, 0, 0.3), V(-2, 0, 1), V(2.5, 0, -1.5)}) {
    const double d = glm::length(V(0.5, 2, 0.3) - x);
    const double expected = 1000.0 * 2.0 / (d * d * d);
    const Ray ray{x + V(0.1, 1, 0.05), -glm::normalize(V(0.1, 1, 0.05))};
    for (RenderMode mode : {RenderMode::Gather, RenderMode::Smooth, RenderMode::Flat}) {
      RenderOptions ro;
      ro.mode = mode;
      ro.progress = false;
      Renderer r(solver, ro);
      const Renderer::Sample s = r.trace(ray);
      CAPTURE(renderModeName(mode));
      CAPTURE(x.x);
      // Gather: exact but for the single-precision hit point; the mesh modes show the leaves'
      // values (flat) or their interpolation (smooth), within 6% of the point's at this eps
      const double tolerance = mode == RenderMode::Gather ? 1e-6 : 0.08;
      CHECK(relDiff(lux(s.irradiance), expected) < tolerance);
      CHECK(relDiff(lux(s.radiance) * kPi, 0.5 * expected) < tolerance);
    }
  }
}

TEST_CASE("direct: the camera sees the sky past the model and through thin glass") {
  // A black floor and, at height 2 over x in [-1, 1], a black pane passing (0.5, 0.4, 0.3)
  ObjBuilder b;
  b.material("floor", V(0.0));
  b.material("pane", V(0.0));
  b.rect("floor", V(-4, 0, -4), V(0, 0, 8), V(8, 0, 0));
  b.rect("pane", V(-1, 2, -4), V(2, 0, 0), V(0, 0, 8));
  b.write("sky_view");
  const Scene scene = loadJson("sky_view", "sky_view", R"(,
    "materials": {"pane": {"transmittance": [0.5, 0.4, 0.3]}},
    "sky": {"type": "uniform", "zenith_luminance": 1000})");
  Solver solver(scene, fastOptions());
  solver.solve();
  const double L = 1000.0 / light::kLumensPerWatt;  // the sky's radiance, W/sr/m^2 per channel
  // Looking straight up from under the pane (its back: black, but it passes the sky) and from
  // beside it, in every mode: a narrow view that sees nothing else
  for (const double x : {0.0, 3.0}) {
    Camera cam;
    cam.eye = V(x, 1, 0);
    cam.target = V(x, 5, 0);
    cam.up = V(0, 0, 1);
    cam.vfovDeg = 5.0;
    const PinholeCamera camera(cam, 4, 4);
    for (RenderMode mode : {RenderMode::Gather, RenderMode::Smooth, RenderMode::Flat}) {
      RenderOptions ro;
      ro.mode = mode;
      ro.progress = false;
      const Image img = Renderer(solver, ro).render(camera);
      const RGB tau = x == 0.0 ? RGB(0.5, 0.4, 0.3) : RGB(1.0);
      CAPTURE(x);
      CAPTURE(renderModeName(mode));
      for (int c = 0; c < 3; ++c) CHECK(relDiff(img.mean()[c], tau[c] * L) < 1e-6);
    }
  }
}

TEST_CASE("direct: the camera sees a luminous opening's face, I / (A cos), where it sends light") {
  // The Lambertian 0.4 x 0.4 m opening facing down at height 2: radiance 1000 / A cd/m^2 from
  // every direction below it, nothing above. Once in the open (nothing behind it) and once flush
  // with a black ceiling at the same height (a recessed luminaire), which it hides.
  writeLambertianIes();
  writeFloorWithOccluder("face_floor", 1.0);
  {
    ObjBuilder b;
    b.material("floor", V(0.5));
    b.material("ceiling", V(0.0));
    b.rect("floor", V(-4, 0, -4), V(0, 0, 8), V(8, 0, 0));
    b.rect("ceiling", V(-4, 2, -4), V(8, 0, 0), V(0, 0, 8));
    b.write("face_ceiling");
  }
  const RGB L = light::radiometricIntensity(1000.0) / 0.16;  // W/sr/m^2 per channel
  for (const char *geometry : {"face_floor", "face_ceiling"}) {
    const Scene scene = loadJson(std::string("face_") + geometry, geometry, R"(,
      "luminaires": [{"file": "lambertian_1000cd.ies", "position": [0.5, 2, 0.3],
                      "opening": [[0.3, 2, 0.1], [0.7, 2, 0.1], [0.7, 2, 0.5], [0.3, 2, 0.5]]}])");
    Solver solver(scene, fastOptions());
    solver.solve();
    // Narrow views of the opening's middle: straight up, at 45 degrees, and (with the ceiling)
    // down from above it, where it sends nothing and the ceiling's back is black
    struct View {
      V eye, target;
      double expected;
    };
    for (const View &v :
         {View{V(0.5, 0.5, 0.3), V(0.5, 2, 0.3), 1.0}, View{V(-0.5, 1.0, 0.3), V(0.5, 2, 0.3), 1.0},
          View{V(0.5, 3.0, 0.3), V(0.5, 2, 0.3), 0.0}}) {
      if (v.expected == 0.0 && std::string(geometry) == "face_floor") continue;
      Camera cam;
      cam.eye = v.eye, cam.target = v.target, cam.up = V(0, 0, 1), cam.vfovDeg = 2.0;
      const PinholeCamera camera(cam, 4, 4);
      for (RenderMode mode : {RenderMode::Gather, RenderMode::Smooth, RenderMode::Flat}) {
        RenderOptions ro;
        ro.mode = mode;
        ro.progress = false;
        const Image img = Renderer(solver, ro).render(camera);
        CAPTURE(geometry);
        CAPTURE(v.eye.y);
        CAPTURE(renderModeName(mode));
        for (int c = 0; c < 3; ++c) {
          if (v.expected > 0.0)
            CHECK(relDiff(img.mean()[c], L[c]) < 1e-4);
          else
            CHECK(img.mean()[c] == 0.0);
        }
      }
    }
  }
}

TEST_CASE("direct: hrad render --false-color illuminance shows lux on its scale") {
  // A grey floor alone under an isotropic 1000 cd source 2 m above: E = 250 lx below it, and
  // nothing else lights it (a plane does not see itself). A narrow view straight down.
  copyData("isotropic_1000cd.ies");
  ObjBuilder b;
  b.material("floor", V(0.5));
  b.rect("floor", V(-4, 0, -4), V(0, 0, 8), V(8, 0, 0));
  b.write("lux_floor");
  const std::string scene = test::writeFile("lux_view.json", R"({"hrad_scene": 1,
    "geometry": [{"file": "lux_floor.obj"}],
    "luminaires": [{"file": "isotropic_1000cd.ies", "position": [0, 2, 0]}]})");
  const std::string png = (test::tempDir() / "lux_view.png").string();
  const std::string view = " --eye 0,1,0 --target 0,0,0 --up 0,0,-1 --fov 2 --width 4 --height 4 ";
  const test::Run run = test::runHrad("render " + scene + view + "-q --false-color illuminance " +
                                      "--false-color-range 10,1000 -o " + png);
  REQUIRE(run.exitCode == 0);
  const Image img = readPNG(png);
  const RGB c = img.pixel(1, 1);
  // log scale from 10 to 1000 lx: 250 lx sits at log(25) / log(100) of it
  CHECK(viridisInverse(RGB(srgbEncode(c.r), srgbEncode(c.g), srgbEncode(c.b))) ==
        doctest::Approx(std::log(25.0) / std::log(100.0)).epsilon(0.01));
  // --false-color-output: the same false colours to that file, the -o PNG a tone-mapped still
  // (the floor's radiance 0.5 E / pi, grey, not a viridis colour), from one solve
  const std::string lux = (test::tempDir() / "lux_only.png").string();
  const std::string still = (test::tempDir() / "lux_still.png").string();
  REQUIRE(test::runHrad("render " + scene + view + "-q --false-color illuminance " +
                        "--false-color-range 10,1000 --false-color-output " + lux + " -o " + still)
              .exitCode == 0);
  CHECK(readPNG(lux).rgb == img.rgb);
  const Image grey = readPNG(still);
  CHECK(grey.width == 4);
  CHECK(grey.pixel(1, 1).r == grey.pixel(1, 1).b);
  // The range needs the false colours and 0 < LO < HI
  for (const std::string &bad : std::vector<std::string>{
           "--false-color-range 10,1000",
           "--false-color illuminance "
           "--false-color-range 1000,10",
           "--false-color illuminance --false-color-range 0,10", "--false-color-output " + lux}) {
    const test::Run r = test::runHrad("render " + scene + view + bad + " -o " + png);
    CAPTURE(bad);
    CHECK(r.exitCode == 2);
    CHECK(r.output.find("--false-color") != std::string::npos);
  }
}

TEST_CASE("direct: thin glass over the skylight passes its transmittance of the sky") {
  writeSkylightBox("glass_box");
  // The pane closes the opening (facing up, to the sky); its material is made by the scene file,
  // or by its MTL's dissolve: d 0.2 with Tf (1, 0.875, 0.75) passes 0.8 Tf and reflects
  // d Kd = 0.08, the same glass
  {
    ObjBuilder b;
    b.material("pane", V(0.0));
    b.rect("pane", V(1.5, 3, 1.5), V(0, 0, 1), V(1, 0, 0));
    b.write("glass_pane");
    test::writeFile("glass_pane_mtl.mtl", "newmtl pane\nKd 0.4\nd 0.2\nTf 1 0.875 0.75\n");
    test::writeFile("glass_pane_mtl.obj",
                    "mtllib glass_pane_mtl.mtl\nv 1.5 3 1.5\nv 1.5 3 2.5\nv 2.5 3 2.5\n"
                    "v 2.5 3 1.5\nusemtl pane\nf 1 2 3 4\n");
  }
  const char *kSky = R"("sky": {"type": "uniform", "zenith_luminance": 1000}})";
  const std::string json = test::writeFile("glass.json", std::string(R"({"hrad_scene": 1,
    "geometry": [{"file": "glass_box.obj"}, {"file": "glass_pane.obj"}],
    "materials": {"pane": {"reflectance": 0.08, "transmittance": [0.8, 0.7, 0.6]}},
    )") + kSky);
  const std::string mtl = test::writeFile("glass_mtl.json", std::string(R"({"hrad_scene": 1,
    "geometry": [{"file": "glass_box.obj"}, {"file": "glass_pane_mtl.obj"}],
    )") + kSky);
  for (const std::string &path : {json, mtl}) {
    CAPTURE(path);
    const Scene scene = loadScene(path);
    Solver solver(scene, fastOptions());
    solver.solve();
    CHECK(solver.visibility().hasGlass());
    const V x(2, 0, 2), up(0, 1, 0);
    ProbeOptions po;
    po.direct.skyRays = 16384;
    const std::vector<V> opening = {V(1.5, 3, 1.5), V(2.5, 3, 1.5), V(2.5, 3, 2.5), V(1.5, 3, 2.5)};
    const double F = pointToPolygon(x, up, opening, V(0, -1, 0));
    const RGB E = probeDirect(solver, x, up, po) * light::kLumensPerWatt;
    CHECK(relDiff(E.r, 0.8 * kPi * 1000.0 * F) < 0.01);
    CHECK(relDiff(E.b, 0.6 * kPi * 1000.0 * F) < 0.01);
    // Energy: the sky's pi L over the pane's 1 m^2 is counted once (on the pane, and what it
    // passes on where it lands); the black box absorbs that, what the pane reflects goes back
    const EnergyBalance &e = solver.energy();
    CHECK(relDiff(e.emitted.g, kPi * 1000.0 / light::kLumensPerWatt) < 0.01);
    CHECK(relDiff(e.escaped.g, 0.08 * e.emitted.g) < 0.01);
    CHECK(std::abs(e.emitted.g - e.absorbed.g - e.escaped.g) < 0.01 * e.emitted.g);
  }
}

TEST_CASE("direct: hrad probe --grid writes lux, the daylight factor and a summary") {
  writeFloorWithOccluder("grid_floor", 1.0);
  const std::string scene = test::writeFile("grid.json", R"({"hrad_scene": 1,
    "geometry": [{"file": "grid_floor.obj"}],
    "sky": {"type": "overcast", "zenith_luminance": 1000}})");
  const std::string csv = (test::tempDir() / "grid.csv").string();
  const std::string summary = (test::tempDir() / "grid.txt").string();
  const std::string cmd = std::string(HRAD_BINARY_DIR) + "/hrad probe " + scene +
                          " --grid -3,-3,3,3 --height 0.5 --spacing 1 --quiet -o " + csv + " > " +
                          summary;
  REQUIRE(std::system(cmd.c_str()) == 0);
  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);
  CHECK(line == "x,y,z,nx,ny,nz,irr_r,irr_g,irr_b,lux,df");
  const double Eh = 7.0 * kPi * 1000.0 / 9.0;
  int n = 0, shaded = 0;
  double minLux = 1e300, sum = 0.0;
  while (std::getline(in, line)) {
    double v[11];
    REQUIRE(std::sscanf(line.c_str(), "%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf", &v[0], &v[1],
                        &v[2], &v[3], &v[4], &v[5], &v[6], &v[7], &v[8], &v[9], &v[10]) == 11);
    CHECK(v[1] == 0.5);  // the height, facing up
    CHECK(v[4] == 1.0);
    CHECK(relDiff(v[9], light::photometricFromRadiometric(RGB(v[6], v[7], v[8]))) < 1e-8);
    CHECK(relDiff(v[10], 100.0 * v[9] / Eh) < 1e-8);
    ++n;
    sum += v[9], minLux = std::min(minLux, v[9]);
    // The unobstructed sky gives 7 pi Lz / 9, a daylight factor of 100%; away from the
    // occluder (x in [1, 2], z in [-0.2, 0.8], 0.5 above the plane) it hides little of it
    CHECK(v[10] <= 100.0 * (1.0 + 1e-12));
    if (v[0] < 0.0) CHECK(v[10] > 99.5);
    shaded += v[9] < Eh * (1.0 - 1e-9);
  }
  CHECK(n == 36);
  CHECK(shaded > 0);
  std::ifstream s(summary);
  std::string text((std::istreambuf_iterator<char>(s)), std::istreambuf_iterator<char>());
  char expected[200];
  std::snprintf(expected, sizeof expected, "U0 = Emin/Emean %.3f", minLux / (sum / n));
  CHECK(text.find("grid: 36 points") != std::string::npos);
  CHECK(text.find(expected) != std::string::npos);
  CHECK(text.find("daylight factor (overcast sky") != std::string::npos);
}
