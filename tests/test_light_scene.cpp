// The JSON scene syntax of light sources (docs/scene-format.md, docs/lighting.md): "site",
// "sky", "sun", "luminaires" and material "transmittance" are read, validated and stored; a
// scene lit only by them solves (tests/test_direct.cpp checks the light it gets).
#include <doctest/doctest.h>

#include "test_util.h"

#include "scene/scene.h"

#include <sys/wait.h>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace fs = std::filesystem;
using namespace hrad;

namespace {

// Each test's files in a folder of its own
struct TempDir : test::TempDir {
  TempDir() : test::TempDir("hrad-test-light") {}
};

// A floor and a ceiling lamp; with `lamp` false the lamp does not emit.
void writeRoom(const TempDir &t, bool lamp = true) {
  t.write("room.mtl", std::string("newmtl floor\nKd 0.5 0.5 0.5\nnewmtl glass\nKd 0.08 0.08 0.08\n"
                                  "newmtl lamp\nKd 0.5 0.5 0.5\n") +
                          (lamp ? "Ke 10 10 10\n" : ""));
  t.write("room.obj",
          "mtllib room.mtl\nusemtl floor\nv 0 0 0\nv 0 0 -4\nv 4 0 -4\nv 4 0 0\nf 1 4 3 2\n"
          "usemtl glass\nv 0 0 0\nv 0 3 0\nv 4 3 0\nv 4 0 0\nf 5 6 7 8\n"
          "usemtl lamp\nv 1 2.9 -1\nv 2 2.9 -1\nv 2 2.9 -2\nv 1 2.9 -2\nf 9 10 11 12\n");
}

std::string scene(const std::string &extra) {
  return "{\"hrad_scene\": 1, \"geometry\": [{\"file\": \"room.obj\"}]" + extra + "}";
}

std::string loadError(const std::string &path) {
  try {
    loadScene(path);
  } catch (const Error &e) {
    return e.what();
  }
  return {};
}

bool hasDiagnostic(const Scene &s, const std::string &code) {
  for (const Diagnostic &d : s.diagnostics)
    if (d.code == code) return true;
  return false;
}

void expectError(const TempDir &t, const std::string &extra, int line, const std::string &phrase) {
  const std::string path = t.write("scene.json", scene(extra));
  const std::string what = loadError(path);
  CAPTURE(what);
  CHECK(what.rfind(path + ":" + std::to_string(line) + ": ", 0) == 0);
  CHECK(what.find(phrase) != std::string::npos);
}

}  // namespace

TEST_CASE("scene lights: site, sun by date, clear sky, file / point / spot luminaires, glass") {
  TempDir t;
  writeRoom(t);
  t.copy("downlight_1000lm.ies");
  t.copy("asymmetric_tilt.ies");
  const std::string path = t.write("scene.json", scene(R"(,
  "materials": {"glass": {"transmittance": [0.8, 0.85, 0.9]}},
  "site": {"up": [0, 1, 0], "north": [0, 0, -1], "ground_reflectance": 0.2},
  "sun": {"date": "2003-10-17", "time": "12:30:30", "timezone": -7,
          "latitude": 39.742476, "longitude": -105.1786, "illuminance": 90000},
  "sky": {"type": "clear", "horizontal_illuminance": 12000},
  "luminaires": [
    {"file": "downlight_1000lm.ies", "position": [2, 2.9, -2], "multiplier": 0.8,
     "opening": [[1.9, 2.9, -1.9], [2.1, 2.9, -1.9], [2.1, 2.9, -2.1], [1.9, 2.9, -2.1]]},
    {"type": "point", "position": [1, 1, -1], "flux": 1000, "color": [1, 0.8, 0.6]},
    {"type": "spot", "position": [3, 2.5, -3], "aim": {"tilt": 30, "azimuth": 90},
     "cone": 25, "falloff": 5, "intensity": 2000, "spin": 45},
    {"file": "asymmetric_tilt.ies", "position": [0, 2, 0], "aim": [1, 0, 0], "c0": [0, 1, 0]}
  ])"));
  Scene s = loadScene(path);
  // the sun at the SPA example's place and time: azimuth 194.34, zenith 50.11 (light/solar.h)
  REQUIRE(s.daylight.sun.has_value());
  const Vec3 sun = s.daylight.frame.toScene(s.daylight.sun->direction);
  CHECK(std::asin(sun.y) * 180.0 / kPi == doctest::Approx(90.0 - 50.11).epsilon(1e-3));
  CHECK(std::atan2(sun.x, -sun.z) * 180.0 / kPi + 360.0 == doctest::Approx(194.34).epsilon(1e-4));
  CHECK(s.daylight.sun->normalIlluminance == 90000.0);
  CHECK(s.daylight.sun->angularDiameterDeg == 0.53);
  REQUIRE(s.daylight.sky);
  CHECK(std::string(s.daylight.sky->name()) == "CIE clear");
  CHECK(s.daylight.sky->horizontalIlluminance() == doctest::Approx(12000.0));
  CHECK(s.daylight.groundReflectance == RGB(0.2));
  CHECK(s.nonPolygonLights() == "sky (CIE clear), sun, 4 luminaires");
  REQUIRE(s.luminaires.size() == 4);
  // the downlight: aimed down by default, 1000 lm x 0.8
  const light::Luminaire &d = s.luminaires[0];
  CHECK(d.frame.aim() == Vec3(0, -1, 0));
  CHECK(d.flux() == doctest::Approx(800.0).epsilon(1e-9));
  CHECK(d.intensityToward(Vec3(0, -1, 0)) == doctest::Approx(0.8 * 159.15494309));
  CHECK(d.intensityToward(Vec3(0, 1, 0)) == 0.0);
  CHECK(d.opening.size() == 4);
  REQUIRE(d.photometry);
  CHECK(d.photometry->keyword("LUMCAT") == "HRAD-DL-1000");
  // the coloured point: its flux, and a luminance-preserving colour
  const light::Luminaire &p = s.luminaires[1];
  CHECK(p.flux() == doctest::Approx(1000.0));
  CHECK(683.0 * luminance(p.radiantIntensityToward(Vec3(1, 0, 0))) ==
        doctest::Approx(1000.0 / (4 * kPi)));
  // the spot tilted 30 deg toward the east (+x): its axis, full intensity along it
  const light::Luminaire &sp = s.luminaires[2];
  CHECK(sp.frame.aim().x == doctest::Approx(0.5));
  CHECK(sp.frame.aim().y == doctest::Approx(-std::sqrt(0.75)));
  CHECK(sp.intensityToward(sp.frame.aim()) == doctest::Approx(2000.0));
  const double r15 = 15.0 * kPi / 180.0;  // 15 deg off the axis: inside the full 20 deg
  CHECK(sp.intensityToward(Vec3(std::sin(r15), -std::cos(r15), 0)) == doctest::Approx(2000.0));
  CHECK(sp.intensityToward(Vec3(0, -1, 0)) == 0.0);  // 30 deg off: beyond the 25 deg cone
  // the asymmetric file aimed along +x with C0 along +y; its TILT factor at 90 deg is 0.8
  const light::Luminaire &a = s.luminaires[3];
  CHECK(a.frame.x.y == doctest::Approx(1.0));
  CHECK(a.multiplier == doctest::Approx(0.8));
  CHECK(a.intensityToward(Vec3(0, 1, 0)) == doctest::Approx(0.8 * 100.0));  // C0, gamma 90
  // y = z x x = -z: the scene's -z is C90, +z is C270
  CHECK(a.intensityToward(Vec3(0, 0, -1)) == doctest::Approx(0.8 * 300.0));
  CHECK(a.intensityToward(Vec3(0, 0, 1)) == doctest::Approx(0.8 * 400.0));
  // glass
  const Material *glass = nullptr;
  for (const Material &m : s.materials)
    if (m.name == "glass") glass = &m;
  REQUIRE(glass);
  CHECK(glass->transmittance == RGB(0.8, 0.85, 0.9));
  CHECK(!hasDiagnostic(s, "lights-not-solved"));
}

TEST_CASE("scene lights: sun by direction, overcast and uniform skies, a z-up site") {
  TempDir t;
  writeRoom(t);
  Scene s = loadScene(t.write("scene.json", scene(R"(,
    "site": {"up": [0, 0, 1], "north": [0, 1, 0]},
    "sun": {"direction": [0, -1, 1], "illuminance": 50000, "angular_diameter": 0.6},
    "sky": {"type": "overcast", "zenith_luminance": 4000, "color": [0.9, 0.95, 1]})")));
  CHECK(s.daylight.sun->direction.y == doctest::Approx(-std::sqrt(0.5)));  // south
  CHECK(s.daylight.sun->direction.z == doctest::Approx(std::sqrt(0.5)));
  CHECK(s.daylight.sky->zenithLuminance() == doctest::Approx(4000.0));
  CHECK(s.daylight.sky->horizontalIlluminance() == doctest::Approx(7.0 * kPi * 4000.0 / 9.0));
  // a sun given by its luminance: E_n = L pi sin^2 r
  Scene l = loadScene(
      t.write("l.json", scene(R"(, "sun": {"direction": [0, 1, 0], "luminance": 1.6e9})")));
  const double sr = std::sin(0.265 * kPi / 180.0);
  CHECK(l.daylight.sun->normalIlluminance == doctest::Approx(1.6e9 * kPi * sr * sr));
  CHECK(l.daylight.sun->luminance() == doctest::Approx(1.6e9));
  Scene u = loadScene(
      t.write("u.json", scene(R"(, "sky": {"type": "uniform", "horizontal_illuminance": 1000})")));
  CHECK(u.daylight.sky->zenithLuminance() == doctest::Approx(1000.0 / kPi));
  CHECK_FALSE(u.daylight.sun.has_value());
  // an environment map is named, not read, by the scene layer
  t.write("sky.exr", "not read here");
  Scene e = loadScene(t.write(
      "e.json",
      scene(
          R"(, "sky": {"type": "environment", "file": "sky.exr", "rotation": 90, "zenith_luminance": 5000})")));
  REQUIRE(e.environmentMap.has_value());
  CHECK(fs::path(e.environmentMap->file).filename() == "sky.exr");
  CHECK(e.environmentMap->rotationDeg == 90.0);
  CHECK(*e.environmentMap->zenithLuminance == 5000.0);
  CHECK(e.nonPolygonLights() == "sky (environment map)");
}

TEST_CASE("scene lights: a scene lit only by them solves; without any light it is refused") {
  TempDir t;
  writeRoom(t, false);
  const std::string path = t.write("scene.json", scene(R"(,
    "sky": {"type": "overcast", "zenith_luminance": 4000},
    "luminaires": [{"type": "point", "position": [1, 1, -1], "intensity": 100}])"));
  CHECK(loadError(path).empty());
  // through the command line: it solves and writes its elements
  const std::string csv = t.path("elements.csv");
  const std::string cmd =
      std::string(HRAD_BINARY_DIR) + "/hrad solve " + path + " --quiet --export-elements " + csv;
  CHECK(std::system(cmd.c_str()) == 0);
  CHECK(fs::file_size(csv) > 0);
  // no emitting face and no other light: black, refused
  const std::string dark = t.write("dark.json", scene(""));
  const std::string what = loadError(dark);
  CHECK(what == dark +
                    ": no emitter: no face uses a material with emission (MTL 'Ke' or JSON "
                    "\"emission\" > 0), and the scene has no sky, sun or luminaire, so it would "
                    "be black");
}

TEST_CASE("scene lights error: unknown keys, wrong types, bad values") {
  TempDir t;
  writeRoom(t);
  t.copy("downlight_1000lm.ies");
  expectError(t, ",\n\"sky\": {\"type\": \"overcast\", \"zenith\": 1}", 2,
              "unknown key 'zenith' at sky.zenith (expected one of: type, zenith_luminance");
  expectError(
      t, ",\n\"sky\": {\"type\": \"foggy\", \"zenith_luminance\": 1}", 2,
      "sky.type: unknown value 'foggy' (expected one of: uniform, overcast, clear, environment)");
  expectError(t, ",\n\"sky\": {\"type\": \"overcast\"}", 2,
              "give \"zenith_luminance\" (cd/m^2) or");
  expectError(t,
              ",\n\"sky\": {\"type\": \"overcast\", \"zenith_luminance\": "
              "1,\n\"horizontal_illuminance\": 2}",
              3, "not both");
  expectError(t, ",\n\"sky\": {\"type\": \"clear\", \"zenith_luminance\": 1}", 2,
              "a clear sky needs the sun's position: add \"sun\"");
  expectError(t, ",\n\"sky\": {\"type\": \"environment\", \"file\": \"none.exr\"}", 2,
              "cannot open");
  t.write("sky.exr", "not read here");
  expectError(t, ",\n\"sky\": {\"type\": \"environment\", \"file\": \"sky.exr\",\n\"color\": 1}", 3,
              "an environment map has its own colours");
  expectError(t, ",\n\"sky\": {\"type\": \"uniform\", \"zenith_luminance\": 1, \"rotation\": 3}", 2,
              "\"rotation\" is only for \"type\": \"environment\"");
  expectError(t, ",\n\"sun\": {\"direction\": [0, 1, 0]}", 2, "missing \"illuminance\"");
  expectError(t, ",\n\"sun\": {\"direction\": [0, 1, 0], \"illuminance\": 1,\n\"luminance\": 2}", 3,
              "give \"illuminance\" or \"luminance\", not both");
  expectError(t, ",\n\"sun\": {\"direction\": [0, -1, 0.1], \"illuminance\": 1}", 2,
              "sun.direction: the sun is below the horizon");
  expectError(t, ",\n\"sun\": {\"direction\": [0, 1, 0], \"illuminance\": 1,\n\"latitude\": 3}", 3,
              "give either \"direction\" or the date, time and place, not both");
  expectError(
      t, ",\n\"sun\": {\"date\": \"2003-10-17\", \"time\": \"12:30\", \"illuminance\": 1}", 2,
      "give \"direction\", or \"date\", \"time\", \"timezone\", \"latitude\" and \"longitude\"");
  expectError(t,
              ",\n\"sun\": {\"date\": \"17.10.2003\", \"time\": \"12:30\", \"timezone\": 0, "
              "\"latitude\": 0, \"longitude\": 0, \"illuminance\": 1}",
              2, "expected \"YYYY-MM-DD\"");
  expectError(t,
              ",\n\"sun\": {\"date\": \"2003-02-30\", \"time\": \"12:30\", \"timezone\": 0, "
              "\"latitude\": 0, \"longitude\": 0, \"illuminance\": 1}",
              2, "day 30 does not exist in month 2 of 2003");
  expectError(t,
              ",\n\"sun\": {\"date\": \"2003-10-17\",\n\"time\": \"22:30:30\", \"timezone\": -7, "
              "\"latitude\": 39.742476, \"longitude\": -105.1786, \"illuminance\": 1}",
              3,
              "sun.time: the sun is below the horizon on 2003-10-17 at 22:30:30 (UTC-7) at "
              "latitude 39.7425, longitude -105.179: elevation -55.37 deg");
  expectError(t, ",\n\"site\": {\"up\": [0, 1, 0], \"north\": [0, 2, 0]}", 2,
              "site: the north direction is zero or parallel to the up axis");
  expectError(t, ",\n\"site\": {\"ground_reflectance\": 1.2}", 2,
              "ground reflectance must be in [0, 1)");
  expectError(t, ",\n\"luminaires\": [{\"type\": \"point\", \"intensity\": 1}]", 2,
              "missing \"position\"");
  expectError(t, ",\n\"luminaires\": [{\"position\": [0, 1, 0], \"intensity\": 1}]", 2,
              "give either \"file\" (an .ies or .ldt file) or \"type\"");
  expectError(
      t, ",\n\"luminaires\": [{\"type\": \"spot\", \"position\": [0, 1, 0], \"intensity\": 1}]", 2,
      "a spot needs \"cone\"");
  expectError(t,
              ",\n\"luminaires\": [{\"type\": \"point\", \"position\": [0, 1, 0], \"intensity\": "
              "1,\n\"cone\": 20}]",
              3, "\"cone\" is only for \"type\": \"spot\"");
  expectError(t,
              ",\n\"luminaires\": [{\"type\": \"spot\", \"position\": [0, 1, 0], \"intensity\": 1, "
              "\"cone\": 20,\n\"falloff\": 30}]",
              3, "the falloff must not exceed the cone");
  expectError(t,
              ",\n\"luminaires\": [{\"type\": \"point\", \"position\": [0, 1, 0], \"intensity\": "
              "1, \"flux\": 2}]",
              2, "give \"intensity\" (cd) or \"flux\" (lm), not both");
  expectError(t,
              ",\n\"luminaires\": [{\"file\": \"downlight_1000lm.ies\", \"position\": [0, 1, "
              "0],\n\"flux\": 2}]",
              3, "a file gives its own photometry");
  expectError(t, ",\n\"luminaires\": [{\"file\": \"missing.ies\", \"position\": [0, 1, 0]}]", 2,
              "cannot open");
  expectError(t,
              ",\n\"luminaires\": [{\"type\": \"point\", \"position\": [0, 1, 0], \"intensity\": "
              "1,\n\"aim\": {\"tilt\": 200}}]",
              3, "luminaires[0].aim.tilt: must be in [0, 180] degrees");
  expectError(t,
              ",\n\"luminaires\": [{\"type\": \"point\", \"position\": [0, 1, 0], \"intensity\": "
              "1,\n\"aim\": [0, 0, 0]}]",
              3, "a direction must not be zero");
  expectError(t,
              ",\n\"luminaires\": [{\"type\": \"point\", \"position\": [0, 1, 0], \"intensity\": "
              "1,\n\"opening\": [[0, 0, 0], [1, 0, 0], [2, 0, 0]]}]",
              3, "the opening polygon has no area");
  expectError(t,
              ",\n\"luminaires\": [{\"type\": \"point\", \"position\": [0, 1, 0], \"intensity\": "
              "1,\n\"opening\": [[0, 0, 0], [1, 0, 0], [1, 1, 0.1], [0, 1, 0]]}]",
              3, "the opening polygon is not planar (a vertex is 0.0249377 off its plane)");
  expectError(t,
              ",\n\"luminaires\": [{\"type\": \"point\", \"position\": [0, 1, 0], \"intensity\": "
              "1,\n\"opening\": [[0, 0, 0], [2, 0, 0], [2, 0, 1], [1, 0, -1]]}]",
              3, "the opening polygon crosses or touches itself");
  expectError(t,
              ",\n\"luminaires\": [{\"type\": \"point\", \"position\": [0, 1, 0], \"intensity\": "
              "1,\n\"colour\": 1}]",
              3, "unknown key 'colour' at luminaires[0].colour");
  expectError(t, ",\n\"materials\": {\"glass\": {\"transmittance\": 1.5}}", 2,
              "transmittance must be in [0, 1] per channel");
  expectError(t, ",\n\"materials\": {\"floor\": {\"transmittance\": 0.6}}", 2,
              "material 'floor': reflectance + transmittance is (1.1, 1.1, 1.1), more than 1");
  // an error in a photometric file names that file and its line
  t.write("broken.ies",
          "IESNA:LM-63-2002\nTILT=NONE\n1 -1 1 3 1 1 2 0 0 0\n1 1 0\n0 90 180\n0\n1 -2 3\n");
  const std::string path =
      t.write("scene.json",
              scene(",\n\"luminaires\": [{\"file\": \"broken.ies\", \"position\": [0, 1, 0]}]"));
  CHECK(loadError(path).find("broken.ies:7: negative candela value -2") != std::string::npos);
}
