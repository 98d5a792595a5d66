// Each kind of light source of docs/lighting.md in the solve, against what the test computes by
// itself: the CIE clear sky against the integral of its radiance, a spot light against its cone
// and smooth edge, a rotationally symmetric IES file against its table interpolated by hand, and
// an environment map (a generated EXR) against pi L and its rotation.
#include <doctest/doctest.h>

#include "cli_util.h"
#include "direct_fixtures.h"
#include "test_util.h"

#include "image/exr.h"
#include "light/photometry.h"
#include "radiosity/probe.h"
#include "radiosity/solver.h"
#include "scene/scene.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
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

// A black floor [-5, 5]^2 at y = 0, facing up: it reflects nothing, so probes see direct light
void writeBlackFloor(const std::string &name) {
  ObjBuilder b;
  b.material("black", V(0.0));
  b.rect("black", V(-5, 0, -5), V(0, 0, 10), V(10, 0, 0));
  b.write(name);
}

double deg(double d) {
  return d * kPi / 180.0;
}

}  // namespace

TEST_CASE("direct sources: the CIE clear sky on an unobstructed plane, its radiance integrated") {
  writeBlackFloor("clear_floor");
  // The sun at elevations from near the horizon to near the zenith, azimuth 120 (east = +x,
  // north = -z); 1000 lx normal
  for (const double elevation : {5.0, 15.0, 35.0, 60.0, 85.0}) {
    CAPTURE(elevation);
    const double el = deg(elevation), az = deg(120.0);
    const V sun(std::cos(el) * std::sin(az), std::sin(el), -std::cos(el) * std::cos(az));
    char extra[400];
    std::snprintf(extra, sizeof extra, R"(,
    "sun": {"direction": [%.17g, %.17g, %.17g], "illuminance": 1000},
    "sky": {"type": "clear", "zenith_luminance": 6000})",
                  sun.x, sun.y, sun.z);
    const Scene scene = loadJson("clear", "clear_floor", extra);
    Solver solver(scene, fastOptions());
    solver.solve();
    // The CIE standard clear sky (type 12) by its formula: L = Lz f(chi) phi(Z) / (f(Zs) phi(0)),
    // phi(Z) = 1 + a exp(b / cos Z), f(chi) = 1 + c (exp(d chi) - exp(d pi / 2)) + e cos^2 chi
    const double a = -1.0, b = -0.32, c = 10.0, d = -3.0, e = 0.45;
    auto phi = [&](double cosZ) { return cosZ > 0.0 ? 1.0 + a * std::exp(b / cosZ) : 1.0; };
    auto f = [&](double chi) {
      return 1.0 + c * (std::exp(d * chi) - std::exp(d * kPi / 2.0)) +
             e * std::cos(chi) * std::cos(chi);
    };
    const double Zs = kPi / 2.0 - el;
    const double Lz = 6000.0;  // cd/m^2: the integral below is in lux
    // E = integral of L cos Z over the upper hemisphere: the midpoint rule on a fine grid in
    // (cos Z, azimuth), where the measure is d(cos Z) d(azimuth) and the integrand L cos Z
    const int nu = 1200, nphi = 2400;
    double E = 0.0;
    for (int i = 0; i < nu; ++i) {
      const double u = (i + 0.5) / nu, s = std::sqrt(1.0 - u * u);
      for (int j = 0; j < nphi; ++j) {
        const double p = 2.0 * kPi * (j + 0.5) / nphi;
        const V w(s * std::sin(p), u, -s * std::cos(p));
        const double chi = std::acos(std::clamp(glm::dot(w, sun), -1.0, 1.0));
        E += Lz * f(chi) * phi(u) / (f(Zs) * phi(1.0)) * u;
      }
    }
    E *= (1.0 / nu) * (2.0 * kPi / nphi);
    const double Esun = 1000.0 * std::sin(el);
    // The sky's own quadrature (64 x 8 zenith angles, 1440 azimuths), then the probe's and
    // every leaf of the floor in the solve, whose quadrature of the unobstructed sky (16 x 4 by
    // 16 x 4, docs/lighting.md) resolves the circumsolar peak less finely: 0.5 to 3.4e-4 off
    // at these elevations
    CHECK(relDiff(scene.daylight.sky->horizontalIlluminance(), E) < 1e-5);
    const V up(0, 1, 0);
    CHECK(relDiff(lux(probeDirect(solver, V(0.3, 0, -0.2), up, ProbeOptions{})), Esun + E) < 5e-4);
    for (uint32_t id : solver.hierarchy().leaves())
      CHECK(relDiff(lux(solver.state().Hdirect[id]), Esun + E) < 5e-4);
    // The light is the same all over the floor: it is not refined
    CHECK(solver.hierarchy().size() == 1);
  }
}

TEST_CASE("direct sources: a spot light, I cos / d^2 inside its cone, its edge, nothing beyond") {
  writeBlackFloor("spot_floor");
  // 2 m above the floor, aimed down, cone 30 degrees with a 10 degree smooth edge, 1000 cd
  const Scene scene = loadJson("spot", "spot_floor", R"(,
    "luminaires": [{"type": "spot", "position": [0.5, 2, -0.5], "cone": 30, "falloff": 10,
                    "intensity": 1000}])");
  Solver solver(scene, fastOptions());
  solver.solve();
  const ProbeOptions po;
  const double gi = deg(20.0), go = deg(30.0);
  int inside = 0, edge = 0, outside = 0;
  for (const double gamma : {0.0, 5.0, 12.0, 19.9, 21.0, 25.0, 29.0, 30.5, 40.0, 70.0}) {
    for (const double azimuth : {0.0, 100.0, 250.0}) {
      const double g = deg(gamma), r = 2.0 * std::tan(g);
      const V x(0.5 + r * std::cos(deg(azimuth)), 0.0, -0.5 + r * std::sin(deg(azimuth)));
      const double d = 2.0 / std::cos(g);
      // Full intensity up to cone - falloff; 3t^2 - 2t^3 of t = (cos g - cos go)/(cos gi - cos go)
      // across the edge; nothing beyond the cone
      double I = 0.0;
      if (g <= gi) {
        I = 1000.0, ++inside;
      } else if (g < go) {
        const double t = (std::cos(g) - std::cos(go)) / (std::cos(gi) - std::cos(go));
        I = 1000.0 * t * t * (3.0 - 2.0 * t), ++edge;
      } else {
        ++outside;
      }
      CAPTURE(gamma);
      CAPTURE(azimuth);
      const double E = lux(probeDirect(solver, x, V(0, 1, 0), po));
      if (I == 0.0)
        CHECK(E == 0.0);
      else
        CHECK(relDiff(E, I * std::cos(g) / (d * d)) < 1e-12);
    }
  }
  CHECK(inside == 12);
  CHECK(edge == 9);
  CHECK(outside == 9);
  // Its flux, pi I0 (2 - cos gi - cos go), is the power the report counts as emitted
  const double flux = kPi * 1000.0 * (2.0 - std::cos(gi) - std::cos(go));
  CHECK(relDiff(solver.energy().emitted.g, flux / light::kLumensPerWatt) < 1e-12);
  CHECK(std::abs(solver.energy().emitted.g - solver.energy().absorbed.g -
                 solver.energy().escaped.g) < 2e-3 * solver.energy().emitted.g);
}

TEST_CASE("direct sources: a rotationally symmetric IES file against its table interpolated") {
  // cosine_1986.ies (tests/data/README.md): one plane, 1000 cos(gamma) cd to 6 digits at
  // gamma = 0, 15, ..., 90, nothing beyond 90. Between the angles the intensity is linear in
  // gamma, which is not the cosine: 0.86% below it half way from 45 to 60 degrees.
  const double table[7] = {1000, 965.926, 866.025, 707.107, 500, 258.819, 0};
  auto interpolated = [&](double gammaDeg) {
    if (gammaDeg >= 90.0) return 0.0;
    const int k = int(gammaDeg / 15.0);
    const double t = gammaDeg / 15.0 - k;
    return table[k] + t * (table[k + 1] - table[k]);
  };
  const fs::path to = test::tempDir() / "cosine_1986.ies";
  if (!fs::exists(to))
    fs::copy_file(fs::path(test::sourceDir()) / "tests" / "data" / "cosine_1986.ies", to);
  writeBlackFloor("rot_floor");
  // Tilted 50 degrees from straight down toward azimuth 70, spun (which a rotationally
  // symmetric file does not see); 0.8 as the multiplier
  const Scene scene = loadJson("rot", "rot_floor", R"(,
    "luminaires": [{"file": "cosine_1986.ies", "position": [-0.5, 2.5, 0.5],
                    "aim": {"tilt": 50, "azimuth": 70}, "spin": 40, "multiplier": 0.8}])");
  Solver solver(scene, fastOptions());
  solver.solve();
  // The aim in scene coordinates (east = +x, north = -z): down, tilted toward azimuth 70
  const V aim = glm::normalize(V(std::sin(deg(50.0)) * std::sin(deg(70.0)), -std::cos(deg(50.0)),
                                 -std::sin(deg(50.0)) * std::cos(deg(70.0))));
  const V lum(-0.5, 2.5, 0.5);
  int lit = 0, off = 0;
  double largestGap = 0.0;  // how far the interpolated table is from the cosine at the probes
  for (int i = 0; i < 9; ++i)
    for (int j = 0; j < 9; ++j) {
      const V x(-4.5 + 1.1 * i, 0.0, -4.4 + 1.1 * j);
      const V w = x - lum;
      const double dist = glm::length(w);
      const double gamma = std::acos(std::clamp(glm::dot(w / dist, aim), -1.0, 1.0)) * 180.0 / kPi;
      const double I = 0.8 * interpolated(gamma);
      const double expected = I * (-w.y / dist) / (dist * dist);
      const double E = lux(probeDirect(solver, x, V(0, 1, 0), ProbeOptions{}));
      CAPTURE(x.x);
      CAPTURE(x.z);
      CAPTURE(gamma);
      if (expected == 0.0) {
        CHECK(E == 0.0);
        ++off;
      } else {
        CHECK(relDiff(E, expected) < 1e-9);
        ++lit;
        largestGap = std::max(largestGap, std::abs(I / (800.0 * std::cos(deg(gamma))) - 1.0));
      }
    }
  CHECK(lit > 50);
  CHECK(off > 0);            // beyond 90 degrees from the tilted aim
  CHECK(largestGap > 2e-3);  // the probes tell the interpolated table from the cosine
}

namespace {

// A latitude-longitude map, w x h, row 0 at the zenith; columns [0, w/2) get L1, the rest L2
std::string writeTwoLevelMap(const std::string &name, int w, int h, float L1, float L2) {
  Image img(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) img.setPixel(x, y, RGB(x < w / 2 ? L1 : L2));
  const std::string path = (test::tempDir() / name).string();
  writeEXR(path, img, false);
  return path;
}

// hrad probe's irradiance (W/m^2, green) at points x,y,z,nx,ny,nz of a scene
std::vector<double> probeCli(const std::string &scene, const std::string &points) {
  const std::string in = test::writeFile("env_points.csv", "x,y,z,nx,ny,nz\n" + points);
  const std::string out = (test::tempDir() / "env_probe.csv").string();
  const test::Run run = test::runHrad("probe " + scene + " -q --points " + in + " -o " + out);
  REQUIRE_MESSAGE(run.exitCode == 0, run.output);
  std::ifstream csv(out);
  std::string line;
  std::getline(csv, line);
  std::vector<double> E;
  while (std::getline(csv, line)) {
    double v[10];
    REQUIRE(std::sscanf(line.c_str(), "%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf", &v[0], &v[1],
                        &v[2], &v[3], &v[4], &v[5], &v[6], &v[7], &v[8], &v[9]) == 10);
    E.push_back(v[7]);
  }
  return E;
}

}  // namespace

TEST_CASE("direct sources: an environment map sky, pi L on a horizontal plane, its rotation") {
  writeBlackFloor("env_floor");
  // Points: one on the floor facing up, and far from it, in the open, four vertical ones facing
  // east (+x), south (+z), west and north; their lower half sees the black ground
  const std::string points =
      "0.2,0,0.1,0,1,0\n100,1,0,1,0,0\n100,1,0,0,0,1\n100,1,0,-1,0,0\n100,1,0,0,0,-1\n";
  SUBCASE("a constant map of radiance L gives pi L, and half of it on a vertical plane") {
    writeTwoLevelMap("env_flat.exr", 16, 8, 0.25f, 0.25f);
    const std::string scene = test::writeFile("env_flat.json", R"({"hrad_scene": 1,
      "geometry": [{"file": "env_floor.obj"}],
      "sky": {"type": "environment", "file": "env_flat.exr"}})");
    const std::vector<double> E = probeCli(scene, points);
    REQUIRE(E.size() == 5);
    CHECK(relDiff(E[0], kPi * 0.25) < 1e-6);
    for (int k = 1; k < 5; ++k) CHECK(relDiff(E[k], kPi * 0.25 / 2.0) < 1e-6);
  }
  SUBCASE("two levels: the map's left half spans the azimuths from its rotation on, clockwise") {
    // L1 = 1 over columns [0, 8): azimuths [rotation, rotation + 180); L2 = 0.2 over the rest
    writeTwoLevelMap("env_two.exr", 16, 8, 1.0f, 0.2f);
    for (const double rotation : {0.0, 90.0, 180.0}) {
      char json[300];
      std::snprintf(json, sizeof json, R"({"hrad_scene": 1,
        "geometry": [{"file": "env_floor.obj"}],
        "sky": {"type": "environment", "file": "env_two.exr", "rotation": %g}})",
                    rotation);
      const std::vector<double> E = probeCli(test::writeFile("env_two.json", json), points);
      REQUIRE(E.size() == 5);
      CAPTURE(rotation);
      // Horizontal: half of each
      CHECK(relDiff(E[0], kPi * (1.0 + 0.2) / 2.0) < 1e-6);
      // A vertical plane sees the quarter of the sky in front of it: pi/2 L for one level, and
      // for a plane facing the boundary between them, half of each
      const double one = kPi / 2.0, mixed = kPi / 4.0 * (1.0 + 0.2);
      // facing: east (azimuth 90), south (180), west (270), north (0)
      const double expected[3][4] = {
          {one * 1.0, mixed, one * 0.2, mixed},  // rotation 0: L1 from north to south via east
          {mixed, one * 1.0, mixed, one * 0.2},  // 90: L1 from east to west via south
          {one * 0.2, mixed, one * 1.0, mixed},  // 180: L1 from south to north via west
      };
      const int r = rotation == 0.0 ? 0 : rotation == 90.0 ? 1 : 2;
      for (int k = 0; k < 4; ++k) {
        CAPTURE(k);
        CHECK(relDiff(E[size_t(k) + 1], expected[r][k]) < 1e-6);
      }
    }
  }
}

TEST_CASE("direct sources: hrad reports a file's flux beside its lumens, and the sun's position") {
  // downlight_1000lm.ies: 1000 lm from its table and 1000 lm of lamps (tests/data/README.md);
  // the sun of the SPA example (docs/lighting.md): zenith 50.11162 degrees (elevation 39.888,
  // refraction included), azimuth 194.34024
  const fs::path to = test::tempDir() / "downlight_1000lm.ies";
  if (!fs::exists(to))
    fs::copy_file(fs::path(test::sourceDir()) / "tests" / "data" / "downlight_1000lm.ies", to);
  writeBlackFloor("report_floor");
  const std::string scene = test::writeFile("report.json", R"({"hrad_scene": 1,
    "geometry": [{"file": "report_floor.obj"}],
    "sun": {"date": "2003-10-17", "time": "12:30:30", "timezone": -7, "latitude": 39.742476,
            "longitude": -105.1786, "illuminance": 1000},
    "luminaires": [{"file": "downlight_1000lm.ies", "position": [0, 2, 0]},
                   {"file": "downlight_1000lm.ies", "position": [1, 2, 0]}]})");
  const test::Run run = test::runHrad("solve " + scene + " --quality draft");
  REQUIRE(run.exitCode == 0);
  CHECK(run.output.find("(IESNA:LM-63-1995, 2 in the scene): 1000 lm from its table; the file "
                        "states 1000 lm of lamps (the table 100.0% of it)") != std::string::npos);
  CHECK(run.output.find("sun: azimuth 194.34 deg (clockwise from north), elevation 39.89 deg") !=
        std::string::npos);
  // Quiet runs print neither
  const test::Run quiet = test::runHrad("solve " + scene + " --quality draft -q");
  CHECK(quiet.output.find("lm from its table") == std::string::npos);
}
