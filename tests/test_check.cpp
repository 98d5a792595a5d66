// hrad check: every finding on a hand-built scene (and its clean counterpart), the report formats,
// and the two Cornell boxes of /work/shared.
#include "check/check.h"
#include "mesh/intersect3d.h"

#include <doctest/doctest.h>
#include <tbb/global_control.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <filesystem>
#include <random>
#include <string>

using namespace hrad;

namespace {

// A scene built face by face; each face gets its own line in "test.obj".
struct Builder {
  Scene scene;
  int line = 1;

  Builder() {
    scene.path = "test.obj";
    Material white;
    white.name = "white";
    white.reflectance = RGB(0.5);
    Material light;
    light.name = "light";
    light.emission = RGB(10.0);
    scene.materials = {white, light};
  }

  uint32_t object(const std::string &name) {
    for (size_t i = 0; i < scene.objects.size(); ++i)
      if (scene.objects[i] == name) return uint32_t(i);
    scene.objects.push_back(name);
    return uint32_t(scene.objects.size() - 1);
  }

  uint32_t face(const std::vector<Vec3> &pts, const std::string &obj = "room",
                uint32_t material = 0) {
    InputFace f;
    for (const Vec3 &p : pts) {
      f.vertices.push_back(uint32_t(scene.input.positions.size()));
      scene.input.positions.push_back(p);
    }
    f.material = material;
    f.object = object(obj);
    f.loc = FileLoc{"test.obj", line++};
    scene.input.faces.push_back(f);
    return uint32_t(scene.input.faces.size() - 1);
  }

  // An n x n grid of quads over the parallelogram o + s du + t dv, front side du x dv.
  void grid(const Vec3 &o, const Vec3 &du, const Vec3 &dv, int n, const std::string &obj) {
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        double s0 = double(i) / n, s1 = double(i + 1) / n, t0 = double(j) / n,
               t1 = double(j + 1) / n;
        face({o + s0 * du + t0 * dv, o + s1 * du + t0 * dv, o + s1 * du + t1 * dv,
              o + s0 * du + t1 * dv},
             obj);
      }
  }

  // Axis-aligned box [lo, hi], outward normals, each side an n x n grid.
  void box(const Vec3 &lo, const Vec3 &hi, int n, const std::string &obj, bool bottom = true) {
    Vec3 d = hi - lo, X(d.x, 0, 0), Y(0, d.y, 0), Z(0, 0, d.z);
    grid(lo, Z, Y, n, obj);              // -x
    grid(lo + X, Y, Z, n, obj);          // +x
    if (bottom) grid(lo, X, Z, n, obj);  // -y
    grid(lo + Y, Z, X, n, obj);          // +y
    grid(lo, Y, X, n, obj);              // -z
    grid(lo + Z, X, Y, n, obj);          // +z
  }

  // Floor [0,1]^2 at y = 0 facing up, and a light at y = 1 facing down.
  void floorAndLight() {
    face({{0, 0, 0}, {0, 0, 1}, {1, 0, 1}, {1, 0, 0}}, "floor");
    face({{0.4, 1, 0.4}, {0.6, 1, 0.4}, {0.6, 1, 0.6}, {0.4, 1, 0.6}}, "light", 1);
  }

  CheckReport check() const { return checkScene(scene); }
};

size_t count(const CheckReport &r, const std::string &code) {
  size_t n = 0;
  for (const Diagnostic &d : r.findings) n += d.code == code;
  return n;
}

const Diagnostic &first(const CheckReport &r, const std::string &code) {
  for (const Diagnostic &d : r.findings)
    if (d.code == code) return d;
  FAIL("no finding " << code);
  return r.findings.front();
}

std::string sharedDir() {
  return HRAD_SOURCE_DIR "/../shared";
}

}  // namespace

TEST_CASE("check: a clean scene has no findings and exit code 0") {
  Builder b;
  b.floorAndLight();
  b.box({0.1, 0, 0.1}, {0.3, 0.2, 0.3}, 2, "block", false);
  CheckReport r = b.check();
  for (const Diagnostic &d : r.findings) MESSAGE(d.code << ": " << d.message);
  CHECK(r.findings.empty());
  CHECK(r.exitCode() == 0);
  CHECK(r.faces == 2 + 20);
}

TEST_CASE("check: non-planar quad reports the closed-form deviation") {
  const double h = 0.04;
  Builder b;
  b.floorAndLight();
  b.face({{2, 0, 0}, {2, 0, 1}, {3, h, 1}, {3, 0, 0}}, "bent");
  CheckReport r = b.check();
  REQUIRE(count(r, "non-planar") == 1);
  const Diagnostic &d = first(r, "non-planar");
  // Unit square with one corner lifted by h: every vertex is h / (2 sqrt(4 + 2 h^2)) off the
  // Newell plane through the centroid; the lifted corner is h off the plane of the other three.
  CHECK(d.value == doctest::Approx(h / (2.0 * std::sqrt(4.0 + 2.0 * h * h))).epsilon(1e-9));
  CHECK(d.message.find("a corner is 0.04 off") != std::string::npos);
  CHECK(d.object == "bent");
  CHECK(d.face == 2);
  CHECK(d.loc.line == 3);
  CHECK(r.exitCode() == 1);
}

TEST_CASE("check: degenerate faces, NaN vertices and repeated vertices") {
  Builder b;
  b.floorAndLight();
  b.face({{2, 0, 0}, {3, 0, 0}, {4, 0, 0}}, "line");
  CheckReport r = b.check();
  CHECK(count(r, "degenerate-face") == 1);
  CHECK(r.exitCode() == 1);

  uint32_t f = b.face({{2, 0, 0}, {2, 0, 1}, {3, 0, 1}, {3, 0, 0}}, "repeat");
  auto &v = b.scene.input.faces[f].vertices;
  v.insert(v.begin() + 2, v[1]);  // same index twice
  b.face({{2, 1, 0}, {2, 1, 1}, {2, 1, 1}, {3, 1, 1}}, "samePosition");
  r = b.check();
  CHECK(count(r, "repeated-vertex") == 2);
  CHECK(count(r, "degenerate-face") == 1);

  b.face({{5, 0, 0}, {6, 0, std::nan("")}, {6, 0, 1}}, "nan");
  r = b.check();
  CHECK(count(r, "degenerate-face") == 2);
  CHECK(r.errors == 0);
  CHECK(r.exitCode() == 1);
}

TEST_CASE("check: sliver faces") {
  Builder b;
  b.floorAndLight();
  b.face({{2, 0, 0}, {2.5, 0, 0.5}, {3, 0, 0}}, "fine");
  CHECK(count(b.check(), "sliver-face") == 0);
  b.face({{4, 0, 0}, {4.5, 0, 0.001}, {5, 0, 0}}, "needle");
  b.face({{6, 0, 0}, {6, 0, 0.0005}, {7, 0, 0.0005}, {7, 0, 0}}, "strip");
  CheckReport r = b.check();
  CHECK(count(r, "sliver-face") == 2);
  CHECK(first(r, "sliver-face").object == "needle");
}

TEST_CASE("check: duplicate faces are reported once and left out of later checks") {
  Builder b;
  b.floorAndLight();
  CHECK(count(b.check(), "duplicate-face") == 0);
  InputFace copy = b.scene.input.faces[0];
  copy.loc.line = 10;
  b.scene.input.faces.push_back(copy);
  InputFace reversed = copy;
  std::reverse(reversed.vertices.begin(), reversed.vertices.end());
  reversed.loc.line = 11;
  b.scene.input.faces.push_back(reversed);
  CheckReport r = b.check();
  CHECK(count(r, "duplicate-face") == 2);
  CHECK(count(r, "coincident-face") == 0);
  CHECK(count(r, "intersecting-faces") == 0);
  CHECK(first(r, "duplicate-face").loc.line == 10);
  CHECK(first(r, "duplicate-face").message.find("same orientation") != std::string::npos);
  CHECK(r.findings.back().message.find("back to back") != std::string::npos);
  CHECK(r.findings.back().severity == Severity::Info);
  CHECK(r.warnings == 1);
}

TEST_CASE("check: coplanar overlapping faces report the overlap area") {
  Builder b;
  b.floorAndLight();
  b.face({{1, 0, 0}, {1, 0, 1}, {2, 0, 1}, {2, 0, 0}}, "neighbour");
  CheckReport r = b.check();
  CHECK(count(r, "coincident-face") == 0);
  CHECK(count(r, "intersecting-faces") == 0);
  CHECK(count(r, "t-junction") == 0);

  b.face({{0.5, 0, 0.25}, {0.5, 0, 0.75}, {1.5, 0, 0.75}, {1.5, 0, 0.25}}, "overlap");
  r = b.check();
  REQUIRE(count(r, "coincident-face") == 2);
  CHECK(first(r, "coincident-face").value == doctest::Approx(0.25));
  CHECK(first(r, "coincident-face").object == "overlap");
}

TEST_CASE("check: faces whose interiors cross, but not faces that touch") {
  Builder b;
  b.floorAndLight();
  b.face({{0.2, 0, 0.5}, {0.8, 0, 0.5}, {0.8, 0.3, 0.5}, {0.2, 0.3, 0.5}}, "standing");
  b.face({{0, 0, 1}, {0, 1, 1}, {1, 1, 1}, {1, 0, 1}}, "wall");
  b.face({{0.3, 0.15, 0.5}, {0.3, 0.15, 0.8}, {0.6, 0.15, 0.8}, {0.6, 0.15, 0.5}}, "shelf");
  CheckReport r = b.check();
  CHECK(count(r, "intersecting-faces") == 0);

  // A wall overshooting the floor by far less than the tolerance is modelling noise
  b.face({{0, -1e-9, 0.9}, {1, -1e-9, 0.9}, {1, 1, 0.9}, {0, 1, 0.9}}, "overshoot");
  r = b.check();
  CHECK(count(r, "intersecting-faces") == 0);

  b.face({{0.2, -0.2, 0.3}, {0.8, -0.2, 0.3}, {0.8, 0.2, 0.3}, {0.2, 0.2, 0.3}}, "piercing");
  r = b.check();
  REQUIRE(count(r, "intersecting-faces") == 1);
  CHECK(first(r, "intersecting-faces").object == "piercing");
  CHECK(first(r, "intersecting-faces").value == doctest::Approx(0.2));
}

TEST_CASE("check: crossings just deeper and just shallower than the tolerance") {
  // The scene spans 1 x 1.1 x 1 (the light 1 above the floor, the deepest quad 0.1 below it), so
  // its extent E is sqrt(3.21) and the tolerance 1e-5 E. Quads
  // piercing the floor, one at each depth: those deeper than the tolerance are reported with
  // their depth, those shallower are not (their exact intersection is not even constructed)
  Builder b;
  b.floorAndLight();
  const double tol = 1e-5 * std::sqrt(3.21);
  const std::vector<double> depths{0.5 * tol, 0.99 * tol, 1.01 * tol, 2.0 * tol, 0.1};
  for (size_t i = 0; i < depths.size(); ++i) {
    const double z = 0.1 + 0.15 * double(i), d = depths[i];
    b.face({{0.2, -d, z}, {0.8, -d, z}, {0.8, 0.2, z}, {0.2, 0.2, z}},
           "pierce" + std::to_string(i));
  }
  // A thin sliver crossing the floor with its whole triangle within the tolerance of an outline
  b.face({{0.3, -0.5 * tol, 0.95}, {0.9, -0.5 * tol, 0.95}, {0.6, 0.5 * tol, 0.95}}, "sliver");
  CheckReport r = checkScene(b.scene);
  std::vector<std::string> objects;
  std::vector<double> values;
  for (const Diagnostic &d : r.findings)
    if (d.code == "intersecting-faces") objects.push_back(d.object), values.push_back(d.value);
  INFO(objects.size());
  REQUIRE(objects == std::vector<std::string>{"pierce2", "pierce3", "pierce4"});
  CHECK(values[0] == doctest::Approx(1.01 * tol));
  CHECK(values[1] == doctest::Approx(2.0 * tol));
  CHECK(values[2] == doctest::Approx(0.1));
}

TEST_CASE("check: the report is the same for any number of threads") {
  // A soup of random quads crossing, touching and overlapping one another, some coplanar
  Builder b;
  b.floorAndLight();
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int i = 0; i < 400; ++i) {
    const Vec3 o(u(rng), 0.5 * u(rng), u(rng));
    Vec3 du(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5), dv(u(rng) - 0.5, u(rng) - 0.5, 0.0);
    if (i % 5 == 0) du.y = dv.y = 0.0;  // in planes y = const, some of them coplanar
    if (i % 5 == 0) du.y = 0.0, dv = Vec3(0.0, 0.0, 0.3);
    du *= 0.3;
    dv *= 0.3;
    b.face({o, o + du, o + du + dv, o + dv}, "quad" + std::to_string(i % 7));
  }
  auto reports = [&](int threads) {
    const tbb::global_control control(tbb::global_control::max_allowed_parallelism,
                                      size_t(threads));
    const CheckReport r = checkScene(b.scene);
    return formatReport(r, 0) + reportToJson(r);
  };
  const std::string one = reports(1);
  CHECK(one.find("intersecting-faces") != std::string::npos);
  CHECK(reports(2) == one);
  CHECK(reports(4) == one);
}

TEST_CASE("check: T-junctions are reported once per vertex and edge") {
  Builder b;
  b.floorAndLight();
  b.face({{1, 0, 0}, {1, 0, 0.5}, {2, 0, 0.5}, {2, 0, 0}}, "right");
  CheckReport r = b.check();
  CHECK(count(r, "t-junction") == 1);
  b.face({{1, 0, 0.5}, {1, 0, 1}, {2, 0, 1}, {2, 0, 0.5}}, "right");
  r = b.check();
  REQUIRE(count(r, "t-junction") == 1);
  CHECK(first(r, "t-junction").object == "floor");
  CHECK(first(r, "t-junction").message.find("50% along") != std::string::npos);

  Builder clean;
  clean.floorAndLight();
  clean.face({{1, 0, 0}, {1, 0, 1}, {2, 0, 1}, {2, 0, 0}}, "right");
  CHECK(count(clean.check(), "t-junction") == 0);
}

TEST_CASE("check: open boundaries of nearly closed objects") {
  Builder closed;
  closed.floorAndLight();
  closed.box({2, 1, 2}, {3, 2, 3}, 3, "cube");
  CHECK(count(closed.check(), "open-boundary") == 0);

  Builder onFloor;
  onFloor.floorAndLight();
  onFloor.box({0.2, 0, 0.2}, {0.4, 0.2, 0.4}, 3, "crate", false);
  CHECK(count(onFloor.check(), "open-boundary") == 0);

  Builder floating;
  floating.floorAndLight();
  floating.box({2, 1, 2}, {3, 2, 3}, 3, "crate", false);
  CheckReport r = floating.check();
  REQUIRE(count(r, "open-boundary") == 1);
  CHECK(first(r, "open-boundary").object == "crate");
  CHECK(first(r, "open-boundary").value == 12);

  Builder openBox;
  openBox.floorAndLight();
  openBox.box({2, 1, 2}, {3, 2, 3}, 1, "tray", false);
  CHECK(count(openBox.check(), "open-boundary") == 0);
}

TEST_CASE("check: thin single-sided sheets whose back is seen") {
  // a panel between the floor and the light, facing down: the light sees its back
  Builder down;
  down.floorAndLight();
  down.face({{0.3, 0.5, 0.3}, {0.7, 0.5, 0.3}, {0.7, 0.5, 0.7}, {0.3, 0.5, 0.7}}, "panel");
  CheckReport r = down.check();
  INFO(formatReport(r));
  REQUIRE(count(r, "single-sided-sheet") == 1);
  CHECK(first(r, "single-sided-sheet").object == "panel");
  CHECK(first(r, "single-sided-sheet").message.find("an open sheet of 1 face,") !=
        std::string::npos);
  CHECK(first(r, "single-sided-sheet").message.find("emitter face 1") != std::string::npos);
  CHECK(first(r, "single-sided-sheet").message.find("two_sided") != std::string::npos);
  CHECK(r.exitCode() == 1);

  // facing up (a table top of two quads sharing an edge): the floor sees its back
  Builder up;
  up.floorAndLight();
  up.face({{0.3, 0.5, 0.3}, {0.3, 0.5, 0.5}, {0.7, 0.5, 0.5}, {0.7, 0.5, 0.3}}, "top");
  up.face({{0.3, 0.5, 0.5}, {0.3, 0.5, 0.7}, {0.7, 0.5, 0.7}, {0.7, 0.5, 0.5}}, "top");
  r = up.check();
  REQUIRE(count(r, "single-sided-sheet") == 1);
  CHECK(first(r, "single-sided-sheet").message.find("an open sheet of 2 faces") !=
        std::string::npos);
  CHECK(first(r, "single-sided-sheet").message.find("object 'floor'") != std::string::npos);

  // two-sided, it is fine
  Builder twoSided;
  twoSided.floorAndLight();
  twoSided.scene.materials[0].twoSided = true;
  twoSided.face({{0.3, 0.5, 0.3}, {0.7, 0.5, 0.3}, {0.7, 0.5, 0.7}, {0.3, 0.5, 0.7}}, "panel");
  CHECK(count(twoSided.check(), "single-sided-sheet") == 0);
  // black, it is black on both sides anyway
  Builder black;
  black.floorAndLight();
  black.scene.materials.push_back(Material{});
  black.scene.materials.back().name = "black";
  black.face({{0.3, 0.5, 0.3}, {0.7, 0.5, 0.3}, {0.7, 0.5, 0.7}, {0.3, 0.5, 0.7}}, "panel", 2);
  CHECK(count(black.check(), "single-sided-sheet") == 0);

  // a panel hidden behind a wall from everything that lies behind it is not reported: a room's
  // floor, with a light, and a panel below the floor facing down (its back sees the floor's
  // back only)
  Builder hidden;
  hidden.floorAndLight();
  hidden.face({{0.3, -0.5, 0.3}, {0.7, -0.5, 0.3}, {0.7, -0.5, 0.7}, {0.3, -0.5, 0.7}}, "below");
  CHECK(count(hidden.check(), "single-sided-sheet") == 0);
  // a luminaire under the panel lights its front (and the panel hides the floor's back from
  // it); between the panel and the floor it lights both backs
  light::Luminaire lamp;
  lamp.name = "point";
  lamp.position = Vec3(0.5, -1.0, 0.5);
  hidden.scene.luminaires.push_back(lamp);
  CHECK(count(hidden.check(), "single-sided-sheet") == 0);
  hidden.scene.luminaires[0].position = Vec3(0.5, -0.25, 0.5);
  r = hidden.check();
  REQUIRE(count(r, "single-sided-sheet") == 2);
  for (const Diagnostic &d : r.findings)
    if (d.code == "single-sided-sheet")
      CHECK(d.message.find("luminaire 'point'") != std::string::npos);
}

TEST_CASE("check: the bundled Cornell box's walls are not thin sheets") {
  Scene scene = loadScene(HRAD_SOURCE_DIR "/scenes/cornell-box/cornell_box.obj");
  CheckReport r = checkScene(scene);
  INFO(formatReport(r));
  CHECK(count(r, "single-sided-sheet") == 0);
}

TEST_CASE("check: emitters facing away from all geometry") {
  Builder b;
  b.face({{0, 0, 0}, {0, 0, 1}, {1, 0, 1}, {1, 0, 0}}, "floor");
  b.face({{0.4, 1, 0.4}, {0.4, 1, 0.6}, {0.6, 1, 0.6}, {0.6, 1, 0.4}}, "up", 1);
  CheckReport r = b.check();
  REQUIRE(count(r, "emitter-facing-away") == 1);
  CHECK(first(r, "emitter-facing-away").object == "up");
  CHECK(r.exitCode() == 2);

  b.face({{0.4, 0.5, 0.4}, {0.6, 0.5, 0.4}, {0.6, 0.5, 0.6}, {0.4, 0.5, 0.6}}, "down", 1);
  r = b.check();
  CHECK(count(r, "emitter-facing-away") == 1);
  CHECK(first(r, "emitter-facing-away").severity == Severity::Warning);

  Builder ok;
  ok.floorAndLight();
  CHECK(count(ok.check(), "emitter-facing-away") == 0);
}

TEST_CASE("check: emitter in a thin gap below a parallel ceiling") {
  for (double y : {0.999, 0.8}) {
    Builder b;
    b.face({{0, 0, 0}, {0, 0, 1}, {1, 0, 1}, {1, 0, 0}}, "floor");
    b.face({{0, 1, 0}, {1, 1, 0}, {1, 1, 1}, {0, 1, 1}}, "ceiling");
    b.face({{0.3, y, 0.3}, {0.7, y, 0.3}, {0.7, y, 0.7}, {0.3, y, 0.7}}, "light", 1);
    CheckReport r = b.check();
    if (y > 0.99) {
      REQUIRE(count(r, "emitter-gap") == 1);
      const Diagnostic &d = first(r, "emitter-gap");
      CHECK(d.value == doctest::Approx(1.0 - y));
      CHECK(d.object == "light");
      CHECK(d.message.find("behind") != std::string::npos);
      CHECK(d.message.find("ceiling") != std::string::npos);
    } else {
      CHECK(count(r, "emitter-gap") == 0);
    }
  }
}

TEST_CASE("check: loader diagnostics are merged without repeating a fact") {
  Builder b;
  b.floorAndLight();
  b.face({{2, 0, 0}, {2, 0, 1}, {3, 0.1, 1}, {3, 0, 0}}, "bent");
  Diagnostic split;
  split.code = "non-planar";
  split.message = "face split into triangles";
  split.face = 2;
  split.loc = b.scene.input.faces[2].loc;
  Diagnostic key;
  key.code = "ignored-key";
  key.severity = Severity::Info;
  key.message = "MTL key 'Ns' is ignored";
  key.object = "white";
  key.loc = FileLoc{"test.mtl", 3};
  Diagnostic range;
  range.code = "reflectance-range";
  range.message = "Kd 1.2 clamped";
  range.loc = FileLoc{"test.mtl", 4};
  b.scene.diagnostics = {split, key, key, range};
  CheckReport r = b.check();
  CHECK(count(r, "non-planar") == 1);
  CHECK(count(r, "ignored-key") == 1);
  CHECK(count(r, "reflectance-range") == 1);
  CHECK(r.infos == 1);
  CHECK(r.warnings == 2);
}

TEST_CASE("check: text and JSON reports carry the same facts") {
  Builder b;
  b.floorAndLight();
  b.face({{2, 0, 0}, {2, 0, 1}, {3, 0.1, 1}, {3, 0, 0}}, "bent");
  b.scene.input.faces.push_back(b.scene.input.faces[0]);
  CheckReport r = b.check();
  std::string text = formatReport(r);
  CHECK(text.find("non-planar (1 warning)") != std::string::npos);
  CHECK(text.find("duplicate-face (1 warning)") != std::string::npos);
  CHECK(text.find("test.obj:3: warning:") != std::string::npos);

  auto j = nlohmann::json::parse(reportToJson(r));
  CHECK(j["exitCode"] == 1);
  CHECK(j["summary"]["warnings"] == r.warnings);
  REQUIRE(j["findings"].size() == r.findings.size());
  CHECK(j["counts"]["non-planar"] == 1);
  for (size_t i = 0; i < r.findings.size(); ++i) {
    CHECK(j["findings"][i]["code"] == r.findings[i].code);
    CHECK(j["findings"][i]["line"] == r.findings[i].loc.line);
    CHECK(j["findings"][i]["object"] == r.findings[i].object);
  }
  CHECK(reportToJson(b.check()) == reportToJson(r));
}

TEST_CASE("intersect3d: triangulation, box overlaps and coplanar overlap") {
  std::vector<Vec3> ell{{0, 0, 0}, {2, 0, 0}, {2, 1, 0}, {1, 1, 0}, {1, 2, 0}, {0, 2, 0}};
  auto tris = mesh::triangulateFace(ell, 7);
  REQUIRE(tris.size() == 4);
  double area = 0.0;
  int outline = 0;
  for (const auto &t : tris) {
    area += 0.5 * glm::length(glm::cross(t.v[1] - t.v[0], t.v[2] - t.v[0]));
    for (bool o : t.outline) outline += o;
    CHECK(t.face == 7);
  }
  CHECK(area == doctest::Approx(3.0));
  CHECK(outline == 6);

  std::vector<Bounds3> boxes(3);
  boxes[0].extend(Vec3(0));
  boxes[0].extend(Vec3(1));
  boxes[1].extend(Vec3(1));
  boxes[1].extend(Vec3(2));
  boxes[2].extend(Vec3(3));
  boxes[2].extend(Vec3(4));
  auto pairs = mesh::overlappingBoxes(boxes);
  REQUIRE(pairs.size() == 1);
  CHECK(pairs[0] == mesh::IndexPair(0, 1));

  mesh::Triangle3 a{Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0)};
  mesh::Triangle3 c{Vec3(0, 0, 0), Vec3(0, 1, 0), Vec3(1, 0, 0)};
  CHECK(mesh::coplanarOverlapArea(a, c, Vec3(0, 0, 1)) == doctest::Approx(0.5));
  mesh::Triangle3 shifted{Vec3(1, 0, 0), Vec3(2, 0, 0), Vec3(1, 1, 0)};
  CHECK(mesh::coplanarOverlapArea(a, shifted, Vec3(0, 0, 1)) == doctest::Approx(0.0));
}

TEST_CASE("intersect3d: crossing faces versus faces that touch") {
  auto faces = [](const std::vector<std::vector<Vec3>> &polys) {
    std::vector<mesh::FaceTriangle> tris;
    for (uint32_t f = 0; f < polys.size(); ++f) {
      auto t = mesh::triangulateFace(polys[f], f);
      tris.insert(tris.end(), t.begin(), t.end());
    }
    return mesh::crossingFaces(tris);
  };
  const std::vector<Vec3> square{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  // Through the interior, from a shared vertex into the interior, along a shared outline edge,
  // an edge resting on the interior (also along the square's diagonal), a vertex touching it
  CHECK(faces({square, {{0.2, 0.5, -1}, {0.8, 0.5, -1}, {0.5, 0.5, 1}}}).size() == 1);
  CHECK(faces({square, {{0, 0, 0}, {0.5, 0.2, -1}, {0.2, 0.5, 1}}}).size() == 1);
  CHECK(faces({square, {{0, 0, 0}, {1, 0, 0}, {0.5, 0, 1}}}).empty());
  CHECK(faces({square, {{0.2, 0.5, 0}, {0.8, 0.5, 0}, {0.5, 0.5, 1}}}).empty());
  CHECK(faces({square, {{0.1, 0.1, 0}, {0.9, 0.9, 0}, {0.5, 0.5, 1}}}).empty());
  CHECK(faces({square, {{0.5, 0.5, 0}, {0.2, 0.5, 1}, {0.8, 0.5, 1}}}).empty());
  // The exact test sees an overshoot of 1e-9 (checkScene then ignores it as below tolerance)
  CHECK(faces({square, {{0, 0.5, -1e-9}, {1, 0.5, -1e-9}, {1, 0.5, 1}, {0, 0.5, 1}}}).size() == 1);
  // A face crossing only at the square's diagonal (interior of the face, not of a triangle)
  CHECK(faces({square, {{-0.5, -0.5, -1}, {1.5, 1.5, -1}, {0.5, 0.5, 1}}}).size() == 1);

  // The filter is asked only about pairs that meet off their common plane and not at a vertex or
  // along an outline edge of one of them; a pair it turns down is not crossing
  auto filtered = [](const std::vector<std::vector<Vec3>> &polys, bool verdict) {
    std::vector<mesh::FaceTriangle> tris;
    for (uint32_t f = 0; f < polys.size(); ++f) {
      auto t = mesh::triangulateFace(polys[f], f);
      tris.insert(tris.end(), t.begin(), t.end());
    }
    std::atomic<int> asked{0};
    const size_t found =
        mesh::crossingFaces(tris, [&](const mesh::FaceTriangle &a, const mesh::FaceTriangle &b) {
          CHECK(a.face < b.face);
          ++asked;
          return verdict;
        }).size();
    return std::pair<int, size_t>(asked.load(), found);
  };
  const std::vector<Vec3> piercing{{0.2, 0.5, -1}, {0.8, 0.5, -1}, {0.5, 0.5, 1}};
  CHECK(filtered({square, piercing}, true) == std::pair<int, size_t>(2, 1));
  CHECK(filtered({square, piercing}, false) == std::pair<int, size_t>(2, 0));
  CHECK(filtered({square, {{0.5, 0.5, 0}, {0.2, 0.5, 1}, {0.8, 0.5, 1}}}, true).first == 0);
  CHECK(filtered({square, {{0.2, 0.5, 0}, {0.8, 0.5, 0}, {0.5, 0.5, 1}}}, true).first == 0);
}

TEST_CASE("check: McGuire's Cornell box (non-planar wall, duplicate bottoms, light gap)") {
  std::string path = sharedDir() + "/scenes-wild/cornell-box-mcguire/CornellBox-Original.obj";
  if (!std::filesystem::exists(path)) {
    MESSAGE("skipped: " << path << " not found");
    return;
  }
  Scene scene = loadScene(path);
  CheckReport r = checkScene(scene);
  INFO(formatReport(r));
  CHECK(count(r, "non-planar") >= 1);
  REQUIRE(count(r, "duplicate-face") == 2);
  for (const Diagnostic &d : r.findings)
    if (d.code == "duplicate-face") CHECK(d.loc.line > 0);
  REQUIRE(count(r, "emitter-gap") == 1);
  CHECK(first(r, "emitter-gap").value == doctest::Approx(0.01).epsilon(1e-6));
  CHECK(count(r, "ignored-key") >= 1);
  CHECK(count(r, "intersecting-faces") == 0);
  CHECK(count(r, "t-junction") == 0);
  CHECK(count(r, "open-boundary") == 0);
  CHECK(r.exitCode() == 1);
}

TEST_CASE("check: reference Cornell box (red wall 3.2 mm off, light 0.1 mm under the ceiling)") {
  std::string path = sharedDir() + "/reference/cornell-box/cornell_box.obj";
  if (!std::filesystem::exists(path)) {
    MESSAGE("skipped: " << path << " not found");
    return;
  }
  Scene scene = loadScene(path);
  CheckReport r = checkScene(scene);
  INFO(formatReport(r));
  REQUIRE(count(r, "non-planar") == 1);
  const Diagnostic &wall = first(r, "non-planar");
  CHECK(wall.object == "left_wall");
  CHECK(wall.message.find("a corner is 3.2") != std::string::npos);
  REQUIRE(count(r, "emitter-gap") == 1);
  CHECK(first(r, "emitter-gap").value == doctest::Approx(0.1).epsilon(1e-6));
  CHECK(count(r, "duplicate-face") == 0);
  CHECK(count(r, "intersecting-faces") == 0);
  CHECK(r.exitCode() == 1);
}
