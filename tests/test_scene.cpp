// Scene input: OBJ/MTL and JSON readers, patch building, and one regression test per kind of
// malformed input (each must throw hrad::Error naming the file and the right line).
#include <doctest/doctest.h>

#include "test_util.h"

#include "scene/scene.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

namespace fs = std::filesystem;
using namespace hrad;

namespace {

// Each test's files in a folder of its own
struct TempDir : test::TempDir {
  TempDir() : test::TempDir("hrad-test-scene") {}
};

std::string crlf(const std::string &s) {
  std::string out;
  for (char c : s) {
    if (c == '\n') out += '\r';
    out += c;
  }
  return out;
}

// A material file with a white diffuse and an emitting material.
const char *kBaseMtl =
    "newmtl white\n"
    "Kd 0.5 0.5 0.5\n"
    "newmtl light\n"
    "Kd 0.5 0.5 0.5\n"
    "Ke 10 10 10\n";

// An OBJ whose first 6 lines are a valid emitting triangle; `rest` starts on line 7.
std::string lightObj(const TempDir &dir, const std::string &rest,
                     const std::string &name = "t.obj") {
  dir.write("base.mtl", kBaseMtl);
  return dir.write(name,
                   "mtllib base.mtl\n"   // 1
                   "usemtl light\n"      // 2
                   "v 0 1 0\nv 1 1 0\n"  // 3-4
                   "v 1 1 1\n"           // 5
                       + std::string("f 1 3 2\n") + rest);
}

// The patches made of input faces and the materials read: all but the black backs the loader
// gives one-sided emitters (appended after them, Material::emitterBack).
size_t facePatches(const Scene &s) {
  return size_t(std::count_if(s.patches.begin(), s.patches.end(),
                              [&](const Patch &p) { return !s.materialOf(p).emitterBack; }));
}
size_t readMaterials(const Scene &s) {
  return size_t(std::count_if(s.materials.begin(), s.materials.end(),
                              [](const Material &m) { return !m.emitterBack; }));
}

// Total area of the patches made of input faces, and of the input faces (half the Newell vector
// of each).
double patchArea(const Scene &s) {
  double a = 0.0;
  for (const Patch &p : s.patches)
    if (!s.materialOf(p).emitterBack) a += p.area;
  return a;
}
double faceArea(const Scene &s) {
  double a = 0.0;
  for (const InputFace &f : s.input.faces) {
    Vec3 n(0.0);
    const Vec3 c = s.input.positions[f.vertices[0]];
    for (size_t i = 0; i < f.vertices.size(); ++i)
      n += glm::cross(s.input.positions[f.vertices[i]] - c,
                      s.input.positions[f.vertices[(i + 1) % f.vertices.size()]] - c);
    a += 0.5 * glm::length(n);
  }
  return a;
}

size_t countCode(const Scene &s, const std::string &code) {
  size_t n = 0;
  for (const Diagnostic &d : s.diagnostics) n += d.code == code;
  return n;
}

const Diagnostic *findCode(const Scene &s, const std::string &code) {
  for (const Diagnostic &d : s.diagnostics)
    if (d.code == code) return &d;
  return nullptr;
}

const Material &material(const Scene &s, const std::string &name) {
  for (const Material &m : s.materials)
    if (m.name == name) return m;
  FAIL("no material " << name);
  return s.materials.front();
}

bool near(const Vec3 &a, const Vec3 &b, double tol = 1e-9) {
  return glm::length(a - b) <= tol;
}

// Every frame and polygon invariant of a patch.
void checkPatch(const Patch &p) {
  CAPTURE(p.loc.str());
  REQUIRE(p.vertices.size() >= 3);
  REQUIRE(p.polygon.size() == p.vertices.size());
  CHECK(std::abs(glm::length(p.normal) - 1.0) < 1e-12);
  CHECK(std::abs(glm::length(p.tangent) - 1.0) < 1e-12);
  CHECK(std::abs(glm::dot(p.normal, p.tangent)) < 1e-12);
  CHECK(near(p.bitangent, glm::cross(p.normal, p.tangent), 1e-12));
  CHECK(p.origin == p.vertices[0]);
  CHECK(near(p.tangent, glm::normalize(p.vertices[1] - p.vertices[0]), 1e-9));
  double extent = 0.0;
  for (const Vec3 &v : p.vertices) extent = std::max(extent, glm::length(v - p.origin));
  double signedArea = 0.0;
  for (size_t i = 0; i < p.polygon.size(); ++i) {
    CHECK(near(p.to3D(p.polygon[i]), p.vertices[i], 1e-9 * (1.0 + extent)));
    CHECK(near(p.to3D(p.to2D(p.vertices[i])), p.vertices[i], 1e-9 * (1.0 + extent)));
    const Vec2 &q = p.polygon[i];
    CHECK(q.x >= p.bounds2.lo.x);
    CHECK(q.x <= p.bounds2.hi.x);
    CHECK(q.y >= p.bounds2.lo.y);
    CHECK(q.y <= p.bounds2.hi.y);
    signedArea += cross2(p.polygon[i], p.polygon[(i + 1) % p.polygon.size()]);
  }
  CHECK(p.area > 0.0);
  CHECK(0.5 * signedArea == doctest::Approx(p.area));  // counter-clockwise
  // A point inside the plane maps back to itself.
  Vec3 inPlane = p.origin + 0.3 * p.tangent - 0.7 * p.bitangent;
  CHECK(near(p.to3D(p.to2D(inPlane)), inPlane, 1e-12 * (1.0 + extent)));
}

// loadScene must throw an hrad::Error located at `file`:`line` whose message contains `what`.
void expectError(const std::string &path, const std::string &file, int line,
                 const std::string &what) {
  try {
    loadScene(path);
    FAIL("loaded without an error; expected: " << what);
  } catch (const Error &e) {
    std::string msg = e.what();
    INFO("message: " << msg);
    CHECK(e.loc().file == file);
    CHECK(e.loc().line == line);
    CHECK(msg.rfind(file, 0) == 0);  // the message starts with the file...
    if (line > 0) CHECK(msg.find(file + ":" + std::to_string(line) + ":") == 0);  // ...and line
    CHECK(msg.find(what) != std::string::npos);
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// OBJ and MTL

TEST_CASE("obj: CRLF, tabs, comments, continuation, groups, usemtl switches, n-gons, indices") {
  TempDir dir;
  dir.write("m.mtl", crlf(kBaseMtl));
  const double s3 = std::sqrt(3.0) / 2.0;
  std::string obj =
      "# a test scene\n"                     // 1
      "mtllib m.mtl   # trailing comment\n"  // 2
      "\n"                                   // 3
      "o box\n"                              // 4
      "v 0 0 0\n"                            // 5
      "v\t2 0 0\n"                           // 6
      "v 2 2 0 1.0\n"                        // 7  (x y z w)
      "v 0 2 0\n"                            // 8
      "vt 0 0\n"                             // 9
      "vn 0 0 1\n"                           // 10
      "usemtl white\n"                       // 11
      "f 1/1/1 2/1/1 3/1/1 4/1/1\n"          // 12
      "g hex\n"                              // 13
      "usemtl light\n"                       // 14
      "v 1 5 0\n"                            // 15
      "v 0.5 5 " +
      std::to_string(s3) +
      "\n"  // 16
      "v -0.5 5 " +
      std::to_string(s3) +
      "\n"          // 17
      "v -1 5 0\n"  // 18
      "v -0.5 5 " +
      std::to_string(-s3) +
      "\n"  // 19
      "v 0.5 5 " +
      std::to_string(-s3) +
      "\n"                                            // 20
      "f -6/1 -5/1 -4/1 -3/1 -2/1 -1/1  # hexagon\n"  // 21
      "s off\n"                                       // 22
      "g tri\n"                                       // 23
      "usemtl white\n"                                // 24
      "v 0 0 \\\n"                                    // 25 (continued)
      "  4\n"                                         // 26
      "f 1//1 \\\n"                                   // 27 (continued)
      "   2//1 -1//1\n";                              // 28
  std::string path = dir.write("scene.obj", crlf(obj));
  Scene s = loadScene(path);

  CHECK(s.path == path);
  REQUIRE(s.input.faces.size() == 3);
  CHECK(s.input.positions.size() == 11);
  CHECK(s.input.positions[10] == Vec3(0, 0, 4));
  CHECK(s.input.faces[0].loc.line == 12);
  CHECK(s.input.faces[1].loc.line == 21);
  CHECK(s.input.faces[2].loc.line == 27);
  CHECK(s.input.faces[0].loc.file == path);
  CHECK(s.input.faces[1].vertices == std::vector<uint32_t>{4, 5, 6, 7, 8, 9});
  CHECK(s.input.faces[2].vertices == std::vector<uint32_t>{0, 1, 10});
  REQUIRE(s.objects == std::vector<std::string>{"box", "hex", "tri"});
  CHECK(s.input.faces[1].object == 1);

  REQUIRE(s.patches.size() == 3);
  for (const Patch &p : s.patches) checkPatch(p);
  const Patch &quad = s.patches[0];
  CHECK(quad.area == doctest::Approx(4.0));
  CHECK(near(quad.normal, Vec3(0, 0, 1)));
  CHECK(near(quad.tangent, Vec3(1, 0, 0)));
  CHECK(near(quad.bitangent, Vec3(0, 1, 0)));
  CHECK(quad.polygon[2].x == doctest::Approx(2.0));
  CHECK(quad.polygon[2].y == doctest::Approx(2.0));
  CHECK(quad.loc.line == 12);
  CHECK(quad.face == 0);
  CHECK(!quad.reversed);
  CHECK(s.materialOf(quad).name == "white");

  const Patch &hex = s.patches[1];
  CHECK(hex.vertices.size() == 6);
  CHECK(hex.area == doctest::Approx(3.0 * std::sqrt(3.0) / 2.0).epsilon(1e-5));
  CHECK(near(hex.normal, Vec3(0, -1, 0), 1e-6));  // CCW seen from below
  CHECK(s.materialOf(hex).name == "light");
  CHECK(hex.object == 1);

  const Patch &tri = s.patches[2];
  CHECK(tri.area == doctest::Approx(4.0));  // (0,0,0) (2,0,0) (0,0,4)
  CHECK(near(tri.normal, Vec3(0, -1, 0)));
  CHECK(tri.loc.line == 27);

  const Material &white = material(s, "white");
  const Material &light = material(s, "light");
  CHECK(white.reflectance == RGB(0.5));
  CHECK(!white.isEmitter());
  CHECK(light.emission == RGB(10.0));
  CHECK(light.loc.line == 3);
  CHECK(light.loc.file == dir.path("m.mtl"));

  CHECK(s.totalArea() == doctest::Approx(8.0 + hex.area));
  CHECK(s.emittedPower().r == doctest::Approx(kPi * 10.0 * hex.area));
  CHECK(s.bounds.lo.z == doctest::Approx(-s3).epsilon(1e-5));
  CHECK(s.bounds.lo.x == doctest::Approx(-1.0));
  CHECK(s.bounds.hi.y == doctest::Approx(5.0));
  CHECK(s.bounds.hi.z == doctest::Approx(4.0));
  CHECK(countCode(s, "unknown-statement") == 0);  // s, vt, vn are known
  CHECK(countCode(s, "non-planar") == 0);
  CHECK(countCode(s, "degenerate-face") == 0);
}

TEST_CASE("obj: default object name is the file stem; mtllib may follow usemtl; several mtllibs") {
  TempDir dir;
  dir.write("a.mtl", "newmtl white\nKd 0.5 0.5 0.5\n");
  dir.write("b.mtl", "newmtl light\nKe 1 2 3\nKd 0.1 0.1 0.1\n");
  dir.write("c.mtl", "newmtl grey\nKd 0.25\n");
  std::string path = dir.write("room.obj",
                               "v 0 0 0\nv 1 0 0\nv 1 1 0\n"
                               "usemtl light\n"
                               "f 1 2 3\n"
                               "usemtl grey\n"
                               "f 1 2 3\n"
                               "mtllib a.mtl b.mtl\n"
                               "mtllib c.mtl\n");
  Scene s = loadScene(path);
  CHECK(s.objects == std::vector<std::string>{"room"});
  REQUIRE(s.patches.size() == 2);
  CHECK(s.materialOf(s.patches[0]).emission == RGB(1, 2, 3));
  CHECK(s.materialOf(s.patches[1]).reflectance == RGB(0.25));
}

TEST_CASE("obj: an mtllib name with blanks") {
  TempDir dir;
  dir.write("my materials.mtl", kBaseMtl);
  std::string path = dir.write("x.obj",
                               "mtllib my materials.mtl\nusemtl light\nv 0 0 0\nv 1 0 0\n"
                               "v 0 1 0\nf 1 2 3\n");
  CHECK(loadScene(path).patches.size() == 1);
}

TEST_CASE("mtl: Kd/Ke, ignored keys once per material, specular and range warnings") {
  TempDir dir;
  dir.write("m.mtl",
            "# materials\n"        // 1
            "newmtl a\n"           // 2
            "  Kd 0.2 0.3 0.4\n"   // 3
            "  Ka 1 1 1\n"         // 4
            "  Ks 0 0 0\n"         // 5
            "  Ka 0.5 0.5 0.5\n"   // 6
            "  map_Ks tex.png\n"   // 7
            "  illum 2\n"          // 8
            "newmtl mirror\n"      // 9
            "  Kd 0 0 0\n"         // 10
            "  Ks 0.9 0.9 0.9\n"   // 11
            "newmtl hot\n"         // 12
            "  Kd 1.2 0.5 -0.1\n"  // 13
            "  Ke 5\n"             // 14
            "newmtl grey\n"        // 15
            "  Kd 0.25\n");        // 16
  std::string path = dir.write("m.obj",
                               "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\n"
                               "usemtl a\nf 1 2 3\nusemtl mirror\nf 1 2 3\n"
                               "usemtl hot\nf 1 2 3\nusemtl grey\nf 1 2 3\n");
  Scene s = loadScene(path);

  CHECK(material(s, "a").reflectance == RGB(0.2, 0.3, 0.4));
  CHECK(material(s, "grey").reflectance == RGB(0.25));
  CHECK(material(s, "hot").emission == RGB(5.0));
  CHECK(material(s, "hot").reflectance == RGB(0.999, 0.5, 0.0));
  CHECK(material(s, "a").loc.line == 2);

  // One ignored-key finding per material that has ignored keys, listing each key once.
  CHECK(countCode(s, "ignored-key") == 2);
  const Diagnostic *ig = findCode(s, "ignored-key");
  REQUIRE(ig);
  CHECK(ig->object == "a");
  CHECK(ig->loc.file == dir.path("m.mtl"));
  CHECK(ig->loc.line == 4);
  CHECK(ig->message.find("Ka, Ks, map_Ks, illum") != std::string::npos);
  CHECK(ig->value == 4.0);

  REQUIRE(countCode(s, "specular-material") == 1);
  CHECK(findCode(s, "specular-material")->object == "mirror");
  CHECK(findCode(s, "specular-material")->severity == Severity::Warning);

  REQUIRE(countCode(s, "reflectance-range") == 1);
  const Diagnostic *rr = findCode(s, "reflectance-range");
  CHECK(rr->object == "hot");
  CHECK(rr->loc.line == 13);
  CHECK(rr->message.find("clamped to [0, 0.999]") != std::string::npos);
}

TEST_CASE("mtl: d, Tr and Tf as thin glass: (1 - d) Tf passes, d Kd reflects") {
  TempDir dir;
  dir.write("g.mtl",
            "newmtl glass\n"         // 1
            "  Kd 0.1 0.1 0.1\n"     // 2
            "  d 0.2\n"              // 3
            "  Tf 0.9 0.8 0.7\n"     // 4
            "newmtl max\n"           // 5: as 3ds Max writes every opaque material
            "  Kd 0.5 0.5 0.5\n"     // 6
            "  d 1.000000\n"         // 7
            "  Tr 0.000000\n"        // 8
            "  Tf 1 1 1\n"           // 9
            "newmtl sponza\n"        // 10: Crytek Sponza's: a filter but no dissolve
            "  illum 4\n"            // 11
            "  Kd 0.59 0.59 0.59\n"  // 12
            "  Tf 1.00 1.00 1.00\n"  // 13
            "newmtl mitsuba\n"       // 14: a dielectric written as Tr 1 (and no d)
            "  Kd 0 0 0\n"           // 15
            "  Tr 1\n"               // 16
            "newmtl conflict\n"      // 17: Tr as an opacity beside d
            "  Kd 0.6\n"             // 18
            "  d 1\n"                // 19
            "  Tr 1\n"               // 20
            "newmtl halo\n"          // 21
            "  Kd 0.4 0.2 0.2\n"     // 22
            "  d -halo 0.5\n"        // 23
            "newmtl lamp\nKd 0.5\nKe 1\n");
  std::string path = dir.write("g.obj",
                               "mtllib g.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\n"
                               "usemtl glass\nf 1 2 3\nusemtl max\nf 1 2 3\n"
                               "usemtl sponza\nf 1 2 3\nusemtl mitsuba\nf 1 2 3\n"
                               "usemtl conflict\nf 1 2 3\nusemtl halo\nf 1 2 3\n"
                               "usemtl lamp\nf 1 2 3\n");
  Scene s = loadScene(path);
  auto near3 = [](const RGB &a, const RGB &b) { return glm::length(a - b) < 1e-12; };
  CHECK(near3(material(s, "glass").transmittance, RGB(0.72, 0.64, 0.56)));
  CHECK(near3(material(s, "glass").reflectance, RGB(0.02)));
  // d 1 (or no d at all) is opaque, whatever Tf says
  for (const char *opaque : {"max", "sponza", "conflict"}) {
    CAPTURE(opaque);
    CHECK(material(s, opaque).transmittance == RGB(0.0));
  }
  CHECK(material(s, "max").reflectance == RGB(0.5));
  CHECK(material(s, "sponza").reflectance == RGB(0.59));
  CHECK(material(s, "conflict").reflectance == RGB(0.6));
  CHECK(material(s, "mitsuba").transmittance == RGB(1.0));
  CHECK(material(s, "mitsuba").reflectance == RGB(0.0));
  CHECK(near3(material(s, "halo").transmittance, RGB(0.5)));
  CHECK(near3(material(s, "halo").reflectance, RGB(0.2, 0.1, 0.1)));
  for (const Material &m : s.materials) CHECK(maxComponent(m.reflectance + m.transmittance) <= 1.0);

  // One info per transmitting material, at its d (or Tr) line
  CHECK(countCode(s, "mtl-transmittance") == 3);
  const Diagnostic *t = findCode(s, "mtl-transmittance");
  REQUIRE(t);
  CHECK(t->object == "glass");
  CHECK(t->loc.file == dir.path("g.mtl"));
  CHECK(t->loc.line == 3);
  CHECK(t->severity == Severity::Info);
  CHECK(t->message.find("(0.72, 0.64, 0.56)") != std::string::npos);
  REQUIRE(countCode(s, "mtl-dissolve-conflict") == 1);
  const Diagnostic *c = findCode(s, "mtl-dissolve-conflict");
  CHECK(c->object == "conflict");
  CHECK(c->loc.line == 20);
  CHECK(c->severity == Severity::Warning);
  CHECK(c->message.find("d is taken") != std::string::npos);
  REQUIRE(countCode(s, "mtl-dissolve-halo") == 1);
  CHECK(findCode(s, "mtl-dissolve-halo")->loc.line == 23);
  // d, Tr and Tf are read, no longer ignored keys (illum still is)
  for (const Diagnostic &d : s.diagnostics)
    if (d.code == "ignored-key") {
      CAPTURE(d.message);
      CHECK(d.object == "sponza");
      CHECK(d.message.find("Tf") == std::string::npos);
    }
}

TEST_CASE("mtl: a JSON reflectance must leave room for the MTL's transmittance") {
  TempDir dir;
  dir.write("w.mtl", "newmtl pane\nKd 0.1\nd 0.3\nnewmtl light\nKd 0.5\nKe 10\n");
  dir.write("w.obj",
            "mtllib w.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl pane\nf 1 2 3\n"
            "usemtl light\nf 1 2 3\n");
  auto scene = [&](const std::string &pane) {
    return dir.write("w.json", R"({"hrad_scene": 1, "geometry": [{"file": "w.obj"}],
  "materials": {"pane": )" + pane + "}}");
  };
  // 0.5 + 0.7 > 1: refused, naming the JSON line and the MTL definition
  const std::string refused = scene(R"({"reflectance": 0.5})");
  expectError(refused, refused, 2,
              "transmittance its MTL definition (" + dir.path("w.mtl") + ":1)");
  // 0.2 + 0.7, or a transmittance given with it: accepted
  CHECK(material(loadScene(scene(R"({"reflectance": 0.2})")), "pane").reflectance == RGB(0.2));
  const Scene both = loadScene(scene(R"({"reflectance": 0.5, "transmittance": 0.4})"));
  CHECK(material(both, "pane").transmittance == RGB(0.4));
}

TEST_CASE("obj: faces without usemtl get the default white material and one warning") {
  TempDir dir;
  std::string path = lightObj(dir, "usemtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nf -1 -2 -3\n");
  // The `usemtl` without a name (line 7) also falls back to the default.
  Scene s = loadScene(path);
  REQUIRE(facePatches(s) == 3);
  CHECK(s.materialOf(s.patches[1]).reflectance == RGB(0.5));
  CHECK(!s.materialOf(s.patches[1]).isEmitter());
  CHECK(countCode(s, "no-material") == 1);
  CHECK(findCode(s, "no-material")->loc.line == 11);
  CHECK(findCode(s, "no-material")->message.find("2 faces") != std::string::npos);
}

TEST_CASE("obj: unknown statements are warned once per keyword; points and lines skipped") {
  TempDir dir;
  std::string path = lightObj(dir,
                              "frobnicate 1 2\n"  // 7
                              "frobnicate 3\n"    // 8
                              "wibble\n"          // 9
                              "l 1 2\n"           // 10
                              "p 1\n"             // 11
                              "curv 0 1 1 2\n");  // 12
  Scene s = loadScene(path);
  CHECK(s.patches.size() == 1);
  REQUIRE(countCode(s, "unknown-statement") == 2);
  const Diagnostic *d = findCode(s, "unknown-statement");
  CHECK(d->loc.line == 7);
  CHECK(d->message.find("'frobnicate'") != std::string::npos);
  CHECK(d->message.find("2 times") != std::string::npos);
  CHECK(countCode(s, "points-lines-skipped") == 1);
  CHECK(findCode(s, "points-lines-skipped")->severity == Severity::Info);
  CHECK(findCode(s, "points-lines-skipped")->loc.line == 10);
  CHECK(countCode(s, "free-form-ignored") == 1);
}

TEST_CASE("obj: a UTF-8 byte order mark, old Mac line ends and vertex colours are accepted") {
  TempDir dir;
  dir.write("base.mtl", kBaseMtl);
  std::string path = dir.write("bom.obj",
                               "\xEF\xBB\xBFmtllib base.mtl\rusemtl light\r"
                               "v 0 0 0 1 0 0\rv 1 0 0 1 0 0\rv 0 1 0 1 0 0\rf 1 2 3\r");
  Scene s = loadScene(path);
  REQUIRE(s.input.faces.size() == 1);
  CHECK(s.input.faces[0].loc.line == 6);
  CHECK(countCode(s, "vertex-colors-ignored") == 1);
}

// ---------------------------------------------------------------------------------------------
// Patch building

TEST_CASE("patches: non-planar faces are split, degenerate ones dropped, repeats removed") {
  TempDir dir;
  std::string path = lightObj(dir,
                              "usemtl white\n"                                   // 7
                              "v 0 0 0\nv 1 0 0\nv 1 1 0.1\nv 0 1 0\n"           // 8-11
                              "f -4 -3 -2 -1\n"                                  // 12 non-planar
                              "v 0 0 0\nv 1 0 0\nv 2 0 0\n"                      // 13-15
                              "f -3 -2 -1\n"                                     // 16 collinear
                              "v 0 0 5\nv 1 0 5\nv 1 1 5\nv 0 1 5\n"             // 17-20
                              "f -4 -3 -3 -2 -1 -4\n"                            // 21 repeats
                              "f -4 -4 -3\n"                                     // 22 -> 2 left
                              "v 0 0 7\nv 2 2 7\nv 2 0 7\nv 0 1 7\n"             // 23-26
                              "f -4 -3 -2 -1\n"                                  // 27 bow tie
                              "v 0 0 9\nv 1 0 9\nv 1 1 9.0000000001\nv 0 1 9\n"  // 28-31
                              "f -4 -3 -2 -1\n");                                // 32 planar enough
  Scene s = loadScene(path);
  REQUIRE(s.input.faces.size() == 7);  // InputMesh keeps every face as read

  CHECK(countCode(s, "non-planar") == 1);
  const Diagnostic *np = findCode(s, "non-planar");
  CHECK(np->face == 1);
  CHECK(np->loc.line == 12);
  CHECK(np->value == doctest::Approx(0.025).epsilon(0.05));  // 0.1 spread over the Newell plane
  CHECK(np->severity == Severity::Warning);

  CHECK(countCode(s, "degenerate-face") == 2);
  CHECK(countCode(s, "repeated-vertex") == 2);
  CHECK(countCode(s, "self-intersecting-face") == 1);
  bool sawCollinear = false;
  for (const Diagnostic &d : s.diagnostics)
    if (d.code == "degenerate-face" && d.face == 2) sawCollinear = d.loc.line == 16;
  CHECK(sawCollinear);

  // light (cut in two where the split quad's top edge lies on it: contact-split) + 2 triangles +
  // repeated-vertex quad + nearly planar quad.
  CHECK(countCode(s, "contact-split") == 1);
  REQUIRE(facePatches(s) == 6);
  for (const Patch &p : s.patches) checkPatch(p);
  CHECK(s.patches[0].face == 0);  // the light's two pieces come first
  CHECK(s.patches[1].face == 0);
  CHECK(s.patches[2].face == 1);
  CHECK(s.patches[3].face == 1);
  CHECK(s.patches[2].vertices.size() == 3);
  CHECK(s.patches[2].area + s.patches[3].area ==
        doctest::Approx(0.5 * std::sqrt(1.01) + 0.5 * std::sqrt(1.01)).epsilon(0.02));
  CHECK(s.patches[2].normal.z > 0.9);
  CHECK(s.patches[3].normal.z > 0.9);
  CHECK(s.patches[4].face == 3);
  CHECK(s.patches[4].vertices.size() == 4);
  CHECK(s.patches[4].area == doctest::Approx(1.0));
  CHECK(s.patches[5].face == 6);
  CHECK(s.patches[5].vertices.size() == 4);
}

TEST_CASE("patches: a ceiling is cut along a lamp's outline across a narrow gap, not a wide one") {
  // A 1 x 1 ceiling (facing down) and a 0.2 x 0.2 lamp under it, facing up or down: 1 mm below
  // (0.5% of the lamp's size) the ceiling is cut along the lamp's outline, so no element of it
  // straddles the edge of the gap; 0.1 below it is not
  for (double gap : {0.001, 0.1})
    for (double up : {1.0, -1.0}) {
      CAPTURE(gap);
      CAPTURE(up);
      test::ObjBuilder b;
      b.material("white", glm::dvec3(0.7));
      b.material("light", glm::dvec3(0.0), glm::dvec3(10.0));
      b.rect("white", Vec3(0, 1, 0), Vec3(1, 0, 0), Vec3(0, 0, 1));
      if (up > 0)
        b.rect("light", Vec3(0.4, 1 - gap, 0.4), Vec3(0, 0, 0.2), Vec3(0.2, 0, 0));
      else
        b.rect("light", Vec3(0.4, 1 - gap, 0.4), Vec3(0.2, 0, 0), Vec3(0, 0, 0.2));
      Scene s = loadScene(b.write("gap_ceiling"));
      std::vector<const Patch *> ceiling;
      double area = 0.0;
      for (const Patch &p : s.patches)
        if (s.materialOf(p).name == "white") ceiling.push_back(&p), area += p.area;
      CHECK(area == doctest::Approx(1.0).epsilon(1e-12));
      if (gap > 0.01) {
        CHECK(ceiling.size() == 1);
        CHECK(countCode(s, "contact-split") == 0);
        continue;
      }
      CHECK(countCode(s, "contact-split") == 1);
      CHECK(ceiling.size() == 9);  // two chords each way
      // No piece has points both inside and outside the lamp's outline
      for (const Patch *p : ceiling) {
        Vec3 c(0.0);
        for (const Vec3 &v : p->vertices) c += v / double(p->vertices.size());
        const bool in = c.x > 0.4 && c.x < 0.6 && c.z > 0.4 && c.z < 0.6;
        // a piece inside has every corner on the outline or within; one outside, none within
        for (const Vec3 &v : p->vertices) {
          const double t = 1e-12;
          const bool within = v.x > 0.4 + t && v.x < 0.6 - t && v.z > 0.4 + t && v.z < 0.6 - t;
          const bool closed = v.x > 0.4 - t && v.x < 0.6 + t && v.z > 0.4 - t && v.z < 0.6 + t;
          CHECK((in ? closed : !within));
        }
        CHECK(std::abs(p->vertices[0].y - 1.0) < 1e-12);
      }
    }
}

TEST_CASE("patches: a non-planar concave face is ear-clipped into non-overlapping triangles") {
  TempDir dir;
  // An L shape (area 3) with one corner lifted a little.
  std::string path = lightObj(dir,
                              "v 0 0 0\nv 2 0 0\nv 2 1 0\nv 1 1 0.01\nv 1 2 0\nv 0 2 0\n"
                              "f -6 -5 -4 -3 -2 -1\n");
  Scene s = loadScene(path);
  CHECK(countCode(s, "non-planar") == 1);
  REQUIRE(facePatches(s) == 1 + 4);
  double area = 0.0;
  for (size_t i = 1; i < facePatches(s); ++i) {
    checkPatch(s.patches[i]);
    CHECK(s.patches[i].normal.z > 0.99);
    area += s.patches[i].area;
  }
  CHECK(area == doctest::Approx(3.0).epsilon(1e-3));
}

TEST_CASE("patches: non-finite positions after a transform are dropped as degenerate") {
  TempDir dir;
  dir.write("base.mtl", kBaseMtl);
  dir.write("big.obj",
            "mtllib base.mtl\nusemtl light\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
            "v 1e300 0 0\nv 0 1e300 0\nv 0 0 0\nf 4 5 6\n");
  std::string path = dir.write("s.json",
                               R"({"hrad_scene": 1, "geometry": [{"file": "big.obj",
                                   "transform": {"scale": 1e10}}]})");
  Scene s = loadScene(path);
  CHECK(s.patches.size() == 1);
  CHECK(countCode(s, "degenerate-face") == 1);
}

// ---------------------------------------------------------------------------------------------
// JSON scene files

TEST_CASE("json: settings, cameras, material overrides and new materials, transforms") {
  TempDir dir;
  dir.write("geo/m.mtl", "newmtl white\nKd 0.5 0.5 0.5\nnewmtl light\nKd 0.5 0.5 0.5\nKe 1 1 1\n");
  dir.write("geo/box.obj",
            "mtllib m.mtl\n"
            "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
            "usemtl white\nf 1 2 3 4\n"
            "usemtl light\nf 1 2 3 4\n"
            "usemtl glow\nf 1 2 3 4\n");
  std::string path = dir.write("scene.json", R"(// a scene with everything
{
  "hrad_scene": 1,
  "geometry": [
    {"file": "geo/box.obj"},
    {"file": "geo/box.obj", "transform": {"scale": [-2, 2, 2], "translate": [10, 0, 0]}}
  ],
  "materials": {
    "white": {"reflectance": [0.2, 0.4, 0.6], "two_sided": true},
    "light": {"emission": [3, 2, 1]},
    "glow":  {"emission": 7},   /* new: only usemtl names it */
    "lihgt": {"emission": 1}
  },
  "cameras": {
    "front": {"eye": [0, 0, 5], "target": [0, 0, 0], "fov": 30, "width": 320, "height": 240},
    "top":   {"eye": [0, 5, 0], "target": [0, 0, 0], "up": [0, 0, -1]}
  },
  "solver": {"eps": 0.01, "min_area": 1e-4, "oracle": "bfa", "quality": "high",
             "visibility_samples": 16, "tolerance": 0.001},
  "render": {"camera": "top", "width": 64, "height": 48, "spp": 4, "mode": "smooth",
             "exposure": -1.5}
}
)");
  Scene s = loadScene(path);
  CHECK(s.path == path);

  const Material &white = material(s, "white");
  CHECK(white.reflectance == RGB(0.2, 0.4, 0.6));
  CHECK(white.twoSided);
  CHECK(material(s, "light").emission == RGB(3, 2, 1));
  CHECK(material(s, "light").reflectance == RGB(0.5));
  const Material &glow = material(s, "glow");
  CHECK(glow.emission == RGB(7.0));
  CHECK(glow.reflectance == RGB(0.5));
  CHECK(glow.loc.file == path);
  REQUIRE(countCode(s, "unused-material") == 1);
  CHECK(findCode(s, "unused-material")->object == "lihgt");
  CHECK(findCode(s, "unused-material")->loc.line == 12);

  // 2 files x 3 faces, the white face of each with a reversed copy.
  REQUIRE(s.input.faces.size() == 6);
  REQUIRE(s.patches.size() == 8);
  for (const Patch &p : s.patches) checkPatch(p);
  CHECK(s.patches[0].face == 0);
  CHECK(!s.patches[0].reversed);
  CHECK(s.patches[1].face == 0);
  CHECK(s.patches[1].reversed);
  CHECK(near(s.patches[1].normal, -s.patches[0].normal));
  CHECK(s.patches[1].area == doctest::Approx(s.patches[0].area));
  CHECK(s.input.faces[0].loc.file == dir.path("geo/box.obj"));

  // The mirrored, scaled copy keeps its front facing +z and has 4x the area.
  const Patch &mirrored = s.patches[4];
  CHECK(mirrored.face == 3);
  CHECK(mirrored.area == doctest::Approx(4.0));
  CHECK(near(mirrored.normal, Vec3(0, 0, 1)));
  CHECK(s.bounds.lo.x == doctest::Approx(0.0));
  CHECK(s.bounds.hi.x == doctest::Approx(10.0));
  CHECK(s.totalArea() == doctest::Approx(2 * 1.0 + 2 * 1.0 + 2 * 4.0 + 2 * 4.0));
  CHECK(s.emittedPower().r == doctest::Approx(kPi * (3 * 1 + 7 * 1 + 3 * 4 + 7 * 4)));

  REQUIRE(s.cameras.size() == 2);
  const Camera *front = s.findCamera("front");
  REQUIRE(front);
  CHECK(front->eye == Vec3(0, 0, 5));
  CHECK(front->vfovDeg == 30.0);
  CHECK(front->width == 320);
  CHECK(front->height == 240);
  CHECK(front->up == Vec3(0, 1, 0));
  CHECK(front->loc.line == 15);
  const Camera *top = s.findCamera("top");
  REQUIRE(top);
  CHECK(top->up == Vec3(0, 0, -1));
  CHECK(top->vfovDeg == 40.0);
  CHECK(top->width == 0);
  CHECK(s.findCamera("") == top);  // render.camera
  CHECK(s.findCamera("nope") == nullptr);

  CHECK(s.solver.eps == 0.01);
  CHECK(s.solver.minArea == 1e-4);
  CHECK(s.solver.oracle == std::string("bfa"));
  CHECK(s.solver.quality == std::string("high"));
  CHECK(s.solver.visibilitySamples == 16);
  CHECK(s.solver.tolerance == 0.001);
  CHECK(s.render.camera == std::string("top"));
  CHECK(s.render.width == 64);
  CHECK(s.render.height == 48);
  CHECK(s.render.spp == 4);
  CHECK(s.render.mode == std::string("smooth"));
  CHECK(s.render.exposure == -1.5);
}

TEST_CASE("json: the minimal scene; unset settings stay unset; reflectance range is a warning") {
  TempDir dir;
  lightObj(dir, "", "a.obj");
  std::string path = dir.write("s.json",
                               "{\"hrad_scene\": 1, \"geometry\": [{\"file\": \"a.obj\"}],\n"
                               " \"materials\": {\"light\": {\"reflectance\": 1}}}");
  Scene s = loadScene(path);
  CHECK(s.patches.size() == 1);
  CHECK(!s.solver.eps);
  CHECK(!s.render.camera);
  CHECK(s.cameras.empty());
  CHECK(s.findCamera("") == nullptr);
  CHECK(material(s, "light").reflectance == RGB(0.999));
  REQUIRE(countCode(s, "reflectance-range") == 1);
  CHECK(findCode(s, "reflectance-range")->loc.file == path);
  CHECK(findCode(s, "reflectance-range")->loc.line == 2);
}

TEST_CASE("json error: unknown key names its path and line") {
  TempDir dir;
  lightObj(dir, "", "a.obj");
  std::string path = dir.write("s.json",
                               "{\n"
                               "  \"hrad_scene\": 1,\n"
                               "  \"geometry\": [{\"file\": \"a.obj\"}],\n"
                               "  \"materials\": {\n"
                               "    \"light\": {\n"
                               "      \"emision\": [1, 1, 1]\n"
                               "    }\n"
                               "  }\n"
                               "}\n");
  expectError(path, path, 6, "unknown key 'emision' at materials.light.emision");
}

TEST_CASE("json error: unknown top-level and nested keys") {
  TempDir dir;
  lightObj(dir, "", "a.obj");
  std::string p1 = dir.write(
      "s1.json", "{\"hrad_scene\": 1,\n \"geometry\": [{\"file\": \"a.obj\"}],\n \"lights\": {}}");
  expectError(p1, p1, 3, "unknown key 'lights'");
  std::string p2 = dir.write(
      "s2.json", "{\"hrad_scene\": 1,\n \"geometry\": [{\"file\": \"a.obj\",\n \"scale\": 2}]}");
  expectError(p2, p2, 3, "geometry[0].scale");
  std::string p3 = dir.write("s3.json",
                             "{\"hrad_scene\": 1, \"geometry\": [{\"file\": \"a.obj\"}],\n"
                             "\"solver\": {\"epsilon\": 1}}");
  expectError(p3, p3, 2, "solver.epsilon");
}

TEST_CASE("json error: wrong types name the path and the expected type") {
  TempDir dir;
  lightObj(dir, "", "a.obj");
  std::string p1 = dir.write("s1.json",
                             "{\"hrad_scene\": 1, \"geometry\": [{\"file\": \"a.obj\"}],\n"
                             "\"materials\": {\"light\": {\n\"emission\": \"bright\"}}}");
  expectError(p1, p1, 3, "materials.light.emission: expected a number or an array of 3 numbers");
  std::string p2 = dir.write("s2.json",
                             "{\"hrad_scene\": 1, \"geometry\": [{\"file\": \"a.obj\"}],\n"
                             "\"render\": {\"spp\": 1.5}}");
  expectError(p2, p2, 2, "render.spp: expected an integer, got a number");
  std::string p3 = dir.write("s3.json", "{\"hrad_scene\": 1, \"geometry\": {\"file\": \"a.obj\"}}");
  expectError(p3, p3, 1, "geometry: expected an array");
  std::string p4 = dir.write("s4.json",
                             "{\"hrad_scene\": 1, \"geometry\": [{\"file\": \"a.obj\"}],\n"
                             "\"cameras\": {\"c\": {\"eye\": [0, 0], \"target\": [0, 0, 1]}}}");
  expectError(p4, p4, 2, "cameras.c.eye: expected an array of 3 numbers");
  std::string p5 = dir.write("s5.json",
                             "{\"hrad_scene\": 1, \"geometry\": [{\"file\": \"a.obj\"}],\n"
                             "\"materials\": {\"light\": {\"two_sided\": 1}}}");
  expectError(p5, p5, 2, "materials.light.two_sided: expected a boolean");
  std::string p6 = dir.write("s6.json", "[1, 2]");
  expectError(p6, p6, 1, "expected an object");
}

TEST_CASE("json error: bad values") {
  TempDir dir;
  lightObj(dir, "", "a.obj");
  auto scene = [&](const std::string &name, const std::string &extra) {
    return dir.write(name,
                     "{\"hrad_scene\": 1, \"geometry\": [{\"file\": \"a.obj\"}],\n" + extra + "}");
  };
  std::string p1 = scene("s1.json", "\"render\": {\"camera\": \"nope\"}");
  expectError(p1, p1, 2, "no camera named 'nope'");
  // An empty name (which looks up the default camera, the one being named) is an error too, with
  // or without cameras (found by fuzzing: it recursed without end)
  std::string p1b = scene("s1b.json", "\"render\": {\"camera\": \"\"}");
  expectError(p1b, p1b, 2, "no camera named ''");
  std::string p1c = scene("s1c.json",
                          "\"cameras\": {\"c\": {\"eye\": [0, 0, 1], \"target\": [0, 0, 0]}},\n"
                          "\"render\": {\"camera\": \"\"}");
  expectError(p1c, p1c, 3, "no camera named ''");
  std::string p2 =
      scene("s2.json", "\"cameras\": {\"c\": {\"eye\": [0, 0, 0], \"target\": [0, 0, 0]}}");
  expectError(p2, p2, 2, "cameras.c");
  std::string p3 = scene("s3.json", "\"cameras\": {\"c\": {\"eye\": [0, 0, 0]}}");
  expectError(p3, p3, 2, "needs \"eye\" and \"target\"");
  std::string p4 = scene("s4.json", "\"materials\": {\"light\": {\"emission\": [-1, 0, 0]}}");
  expectError(p4, p4, 2, "emission must be >= 0");
  std::string p5 = scene("s5.json", "\"solver\": {\"eps\": 0}");
  expectError(p5, p5, 2, "solver.eps: must be > 0");
  std::string p6 = scene("s6.json", "\"render\": {\"width\": 0}");
  expectError(p6, p6, 2, "render.width: must be in [1, 65536]");
  std::string p7 = scene(
      "s7.json", "\"cameras\": {\"c\": {\"eye\": [0,0,1], \"target\": [0,0,0], \"fov\": 180}}");
  expectError(p7, p7, 2, "cameras.c.fov");
  std::string p8 = scene("s8.json", "\"solver\": {\"quality\": \"best\"}");
  expectError(p8, p8, 2, "solver.quality: unknown value 'best' (expected one of: draft, medium");
  std::string p9 = scene("s9.json", "\"render\": {\"mode\": \"raytrace\"}");
  expectError(p9, p9, 2, "render.mode: unknown value 'raytrace'");
}

TEST_CASE("json error: syntax errors report line and column") {
  TempDir dir;
  std::string path = dir.write("s.json",
                               "{\n"
                               "  \"hrad_scene\": 1,\n"
                               "  \"geometry\": [{\"file\": \"a.obj\"}]\n"
                               "  \"materials\": {}\n"
                               "}\n");
  try {
    loadScene(path);
    FAIL("no error");
  } catch (const Error &e) {
    INFO(e.what());
    CHECK(e.loc().file == path);
    CHECK(e.loc().line == 4);
    CHECK(e.loc().column > 0);
    CHECK(std::string(e.what()).find(path + ":4:") == 0);
    CHECK(std::string(e.what()).find("syntax error") != std::string::npos);
  }
  std::string truncated = dir.write("t.json", "{\"hrad_scene\": 1,\n \"geometry\": [");
  expectError(truncated, truncated, 2, "JSON");
  std::string huge = dir.write("n.json", "{\"hrad_scene\": 1,\n \"x\": 1e999}");
  expectError(huge, huge, 2, "number overflow");
  std::string nul = dir.write("z.json", std::string("{\"hrad_scene\"\0: 1}", 18));
  expectError(nul, nul, 1, "JSON");
  std::string dup = dir.write("d.json", "{\"hrad_scene\": 1,\n\"hrad_scene\": 1}");
  expectError(dup, dup, 2, "duplicate key 'hrad_scene'");
  std::string deep = dir.write("deep.json", std::string(100000, '[') + std::string(100000, ']'));
  expectError(deep, deep, 1, "nested deeper than");
}

TEST_CASE("json error: version and required keys") {
  TempDir dir;
  lightObj(dir, "", "a.obj");
  std::string p1 = dir.write("s1.json", "{\"geometry\": [{\"file\": \"a.obj\"}]}");
  expectError(p1, p1, 1, "missing \"hrad_scene\": 1");
  std::string p2 =
      dir.write("s2.json", "{\n\"hrad_scene\": 2, \"geometry\": [{\"file\": \"a.obj\"}]}");
  expectError(p2, p2, 2, "unsupported version 2");
  std::string p3 = dir.write("s3.json", "{\"hrad_scene\": 1}");
  expectError(p3, p3, 1, "missing \"geometry\"");
  std::string p4 = dir.write("s4.json", "{\"hrad_scene\": 1, \"geometry\": []}");
  expectError(p4, p4, 1, "no geometry files");
  std::string p5 = dir.write("s5.json", "{\"hrad_scene\": 1, \"geometry\": [{\"transform\": {}}]}");
  expectError(p5, p5, 1, "missing \"file\"");
}

TEST_CASE("json error: a missing geometry file names the JSON line; OBJ errors name the OBJ") {
  TempDir dir;
  std::string p1 =
      dir.write("s1.json", "{\"hrad_scene\": 1,\n\"geometry\": [\n{\"file\": \"gone.obj\"}]}");
  expectError(p1, p1, 3, "geometry[0].file: cannot open '" + dir.path("gone.obj") + "'");
  std::string bad = dir.write("bad.obj", "v 0 0 0\nv 1 0 0\nf 1 2 3\n");
  std::string p2 =
      dir.write("s2.json", "{\"hrad_scene\": 1, \"geometry\": [{\"file\": \"bad.obj\"}]}");
  expectError(p2, bad, 3, "vertex index 3 is out of range");
  std::string p3 =
      dir.write("s3.json", "{\"hrad_scene\": 1, \"geometry\": [{\"file\": \"x.ply\"}]}");
  expectError(p3, p3, 1, "geometry is an .obj, .gltf or .glb file");
}

// ---------------------------------------------------------------------------------------------
// Malformed OBJ/MTL input: one table, a row per case.

// A malformed input: the OBJ text after the 6 lines of lightObj() (or the whole file when
// `whole`), an MTL file `mtl` it may use, and where and how the loader must refuse it.
struct Malformed {
  const char *what;
  std::string obj;
  int line;
  std::string message;
  bool whole;           // obj is the whole file, not what follows lightObj()'s six lines
  std::string mtlName;  // an MTL file written beside it, the error's file when set
  std::string mtl;

  Malformed(const char *what_, std::string obj_, int line_, std::string message_,
            bool whole_ = false, std::string mtlName_ = {}, std::string mtl_ = {})
      : what(what_),
        obj(std::move(obj_)),
        line(line_),
        message(std::move(message_)),
        whole(whole_),
        mtlName(std::move(mtlName_)),
        mtl(std::move(mtl_)) {}
};

std::string unknownStatements(int n) {
  std::string text;
  for (int i = 0; i < n; ++i) text += "word" + std::to_string(i) + " is not obj\n";
  return text;
}

std::string longContinuedLine() {
  std::string joined = "v 0 0 0";
  for (int i = 0; i < 2000; ++i) joined += " \\\n" + std::string(1000, ' ');
  return joined + "\n";
}

const std::vector<Malformed> &malformedInputs() {
  static const std::vector<Malformed> cases = {
      // Truncated and binary files
      {"a file truncated inside a face", "v 0 0 0\nv 1 0 0\nf 4 5", 9, "face with 2 vertices"},
      {"a file truncated inside a vertex", "v 0 0 0\nv 1 0", 8, "needs 3 coordinates"},
      {"a file truncated after a line continuation", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 6 7 \\\n", 10,
       "line continuation"},
      {"a NUL byte", std::string("v 0 0 0\nv 1\0 0 0\n", 17), 8, "NUL byte"},
      {"a control byte", "v 0 0 0\x01\n", 7, "control byte 0x01"},
      {"a line longer than 1 MiB", "# " + std::string((1 << 20) + 10, 'x') + "\n", 7,
       "line longer than 1 MiB"},
      {"a continued line longer than 1 MiB", longContinuedLine(), 7, "line longer than 1 MiB"},
      {"text that is not OBJ", unknownStatements(100), 65,
       "more than 64 different unknown statements", true},
      // Numbers
      {"a bad number in a vertex", "v 1 x 2\n", 7, "bad number 'x'"},
      {"a number with two points", "v 1 2 3.5.6\n", 7, "bad number '3.5.6'"},
      {"a vertex of five coordinates", "v 1 2 3 4 5\n", 7, "needs 3 coordinates"},
      {"an overflowing number", "v 1 1e999 2\n", 7, "'1e999' in 'v' is not finite"},
      {"a NaN", "v nan 0 0\n", 7, "not finite"},
      // Faces and their references
      {"a vertex index out of range", "f 1 2 4\n", 7,
       "vertex index 4 is out of range: 3 vertices defined so far"},
      {"a vertex index 0", "f 0 1 2\n", 7, "index 0"},
      {"a relative index before the first vertex", "f -1 -2 -4\n", 7,
       "relative vertex index -4 reaches before the first vertex"},
      {"a texture index out of range", "vt 0 0\nf 1/1 2/2 3/1\n", 8,
       "texture coordinate index 2 is out of range"},
      {"a normal index out of range", "f 1//1 2//1 3//1\n", 7,
       "normal index 1 is out of range: 0 normals"},
      {"a face of two vertices", "f 1 2\n", 7, "face with 2 vertices"},
      {"a face of no vertex", "f\n", 7, "face with 0 vertices"},
      {"a reference of four parts", "f 1/1/1/1 2 3\n", 7, "malformed vertex reference '1/1/1/1'"},
      {"a reference ending in a slash", "f 1 2 3/\n", 7, "malformed vertex reference '3/'"},
      {"a vertex index that is not a number", "f 1 2 x\n", 7, "bad vertex index 'x'"},
      {"a vertex index beyond 64 bits", "f 1 2 99999999999999999999\n", 7, "bad vertex index"},
      // Scenes with nothing to solve
      {"an empty file", "", 0, "empty scene: no faces", true},
      {"comments and vertices only", "# nothing\n\n   \n# here\nv 0 0 0\n", 0,
       "empty scene: no faces", true},
      {"a scene without an emitter",
       "mtllib base.mtl\nusemtl white\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", 0, "no emitter",
       true},
      {"only degenerate faces", "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\nf 1 1 1\n", 0,
       "no usable faces: all 2 faces are degenerate", true},
      // Materials
      {"usemtl of an unknown material", "usemtl nosuch\nf 1 2 3\n", 7,
       "usemtl 'nosuch': unknown material (defined: 'white', 'light')"},
      {"usemtl without any material", "v 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl x\nf 1 2 3\n", 4,
       "no materials are defined", true},
      {"mtllib without a name", "mtllib\n", 1, "'mtllib' without a file name", true},
      {"a bad number in the MTL", "mtllib bad.mtl\n", 3, "bad number 'oops' in 'Kd'", true,
       "bad.mtl", "newmtl light\nKe 1 1 1\nKd 0.5 oops 0.5\n"},
      {"a negative emission", "mtllib neg.mtl\n", 2, "negative emission", true, "neg.mtl",
       "newmtl light\nKe -1 1 1\n"},
      {"a Kd of two numbers", "mtllib two.mtl\n", 2, "'Kd' needs 1 or 3 numbers, got 2", true,
       "two.mtl", "newmtl light\nKd 0.5 0.5\n"},
      {"NUL bytes in the MTL", "mtllib bin.mtl\n", 2, "NUL byte", true, "bin.mtl",
       std::string("newmtl light\n\0\0\0", 16)},
      {"newmtl without a name", "mtllib noname.mtl\n", 1, "'newmtl' without a material name", true,
       "noname.mtl", "newmtl\n"},
      {"an opacity above 1", "mtllib d.mtl\n", 3, "'d 1.5' is outside [0, 1]", true, "d.mtl",
       "newmtl light\nKe 1 1 1\nd 1.5\n"},
      {"a negative Tr", "mtllib tr.mtl\n", 2, "'Tr -0.1' is outside [0, 1]", true, "tr.mtl",
       "newmtl light\nTr -0.1\nKe 1 1 1\n"},
      {"a Tf channel above 1", "mtllib tf.mtl\n", 2, "'Tf' has 1.2, outside [0, 1]", true, "tf.mtl",
       "newmtl light\nTf 0.5 1.2 0.5\nKe 1 1 1\n"},
      {"a d without a number", "mtllib dn.mtl\n", 2, "'d' needs one number, got 0", true, "dn.mtl",
       "newmtl light\nd\nKe 1 1 1\n"},
      {"a bad number in d", "mtllib db.mtl\n", 2, "bad number 'half' in 'd'", true, "db.mtl",
       "newmtl light\nd half\nKe 1 1 1\n"},
  };
  return cases;
}

TEST_CASE("malformed: each input is refused naming its file, line and problem") {
  for (const Malformed &m : malformedInputs()) {
    SUBCASE(m.what) {
      TempDir dir;
      dir.write("base.mtl", kBaseMtl);
      if (!m.mtlName.empty()) dir.write(m.mtlName, m.mtl);
      const std::string path = m.whole ? dir.write("t.obj", m.obj) : lightObj(dir, m.obj);
      const std::string file = m.mtlName.empty() ? path : dir.path(m.mtlName);
      expectError(path, file, m.line, m.message);
    }
  }
}

// Lines are read a 64 KiB buffer at a time, ordinary bytes a run at a time: the positions of
// errors, the line ends and the longest statement must not depend on where the buffer ends
// A comment line of n bytes ('#' and n - 1 x), then `rest` (appended, not operator+: GCC 12
// -Wrestrict false positive)
std::string commentThen(size_t n, const std::string &rest) {
  std::string text = "#";
  text.append(n - 1, 'x').append(rest);
  return text;
}

TEST_CASE("malformed: line reading across the read buffer") {
  constexpr size_t kBuffer = size_t(1) << 16, kMaxLine = size_t(1) << 20;
  TempDir dir;
  SUBCASE("a control byte far into a line keeps its column") {
    for (size_t column : {size_t(100), kBuffer - 1, kBuffer, kBuffer + 1, 3 * kBuffer + 7}) {
      CAPTURE(column);
      const std::string path = dir.write("c.obj", commentThen(column - 1, "\x02 more\nv 0 0 0\n"));
      try {
        loadScene(path);
        FAIL("loaded without an error");
      } catch (const Error &e) {
        CHECK(e.loc().line == 1);
        CHECK(e.loc().column == int(column));
        CHECK(std::string(e.what()).find("control byte 0x02") != std::string::npos);
      }
    }
  }
  SUBCASE("a line end split by the buffer counts once") {
    for (const char *end : {"\r\n", "\r", "\n"}) {
      for (size_t at : {kBuffer - 2, kBuffer - 1, kBuffer}) {
        CAPTURE(at);
        CAPTURE(std::string(end).size());
        // the line end starts at byte `at`; line 2 holds the error
        const std::string path =
            dir.write("e.obj", commentThen(at, std::string(end) + "v 1 x 2\n"));
        expectError(path, path, 2, "bad number 'x'");
      }
    }
  }
  SUBCASE("a line of the longest length is read, one byte more is not") {
    std::string path = dir.write("l.obj", commentThen(kMaxLine, "\nv 1 x 2\n"));
    expectError(path, path, 2, "bad number 'x'");
    path = dir.write("l.obj", "v 0 0 0\n" + commentThen(kMaxLine + 1, "\nv 1 x 2\n"));
    expectError(path, path, 2, "line longer than 1 MiB");
  }
}

TEST_CASE("malformed: binary garbage") {
  TempDir dir;
  std::mt19937 rng(42);
  std::string junk(1 << 16, '\0');
  for (char &c : junk) c = static_cast<char>(rng() & 0xff);
  std::string path = dir.write("junk.obj", junk);
  try {
    loadScene(path);
    FAIL("no error");
  } catch (const Error &e) {
    CHECK(e.loc().file == path);
    CHECK(e.loc().line >= 1);
    CHECK(std::string(e.what()).find("binary data") != std::string::npos);
  }
}

TEST_CASE("malformed: a number that underflows is zero, not an error") {
  TempDir dir;
  std::string p3 = lightObj(dir, "v 1e-999 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -3\n", "c.obj");
  CHECK(loadScene(p3).patches.size() == 2);
}

TEST_CASE("malformed: a missing MTL file names the MTL path and the mtllib line") {
  TempDir dir;
  std::string path = lightObj(dir, "mtllib missing.mtl\n");
  expectError(path, path, 7, "cannot open MTL file '" + dir.path("missing.mtl") + "'");
}

TEST_CASE("malformed: missing files, directories and unknown file types") {
  TempDir dir;
  std::string gone = dir.path("gone.obj");
  expectError(gone, gone, 0, "cannot open OBJ file");
  std::string d = dir.path("adir.obj");
  fs::create_directories(d);
  expectError(d, d, 0, "it is a directory");
  std::string ply = dir.write("x.ply", "ply\n");
  expectError(ply, ply, 0, "unknown scene file type '.ply'");
  std::string json = dir.path("gone.json");
  expectError(json, json, 0, "cannot open scene file");
}

TEST_CASE("malformed: a duplicate material keeps the first definition") {
  TempDir dir;
  dir.write("a.mtl", "newmtl light\nKe 1 1 1\nKd 0.5\nnewmtl light\nKe 9 9 9\nKd 0.5\n");
  std::string path =
      dir.write("a.obj", "mtllib a.mtl\nusemtl light\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  Scene s = loadScene(path);
  CHECK(material(s, "light").emission == RGB(1.0));
  REQUIRE(countCode(s, "duplicate-material") == 1);
  CHECK(findCode(s, "duplicate-material")->loc.line == 4);
}

// ---------------------------------------------------------------------------------------------
// The documentation's example

TEST_CASE("docs: the complete example of docs/scene-format.md loads as documented") {
  std::ifstream in(HRAD_SOURCE_DIR "/docs/scene-format.md");
  REQUIRE(in);
  TempDir dir;
  // Each "<!-- file: NAME -->" line is followed by a fenced block holding that file.
  std::string line, name, body;
  bool inBlock = false;
  int files = 0;
  while (std::getline(in, line)) {
    if (line.rfind("<!-- file: ", 0) == 0) {
      name = line.substr(11, line.find(" -->") - 11);
    } else if (line.rfind("```", 0) == 0 && !name.empty()) {
      if (inBlock) {
        dir.write(name, body);
        ++files;
        name.clear();
        body.clear();
      }
      inBlock = !inBlock;
    } else if (inBlock) {
      body += line + "\n";
    }
  }
  REQUIRE(files == 3);

  Scene obj = loadScene(dir.path("box.obj"));
  REQUIRE(facePatches(obj) == 3);
  CHECK(near(obj.patches[0].normal, Vec3(0, 1, 0)));   // floor, up
  CHECK(near(obj.patches[1].normal, Vec3(0, 0, 1)));   // wall, towards the camera
  CHECK(near(obj.patches[2].normal, Vec3(0, -1, 0)));  // lamp, down
  CHECK(countCode(obj, "ignored-key") == 1);
  CHECK(material(obj, "lamp").emission == RGB(17, 12, 4));

  Scene s = loadScene(dir.path("scene.json"));
  CHECK(s.input.faces.size() == 6);
  CHECK(facePatches(s) == 8);     // the two-sided red wall gets back copies
  CHECK(s.patches.size() == 10);  // and the lamps, hanging under the wall's top, black backs
  CHECK(material(s, "red").reflectance == RGB(0.5, 0.05, 0.05));
  CHECK(material(s, "lamp").emission == RGB(10.0));
  CHECK(s.objects == std::vector<std::string>{"floor", "wall", "lamp"});
  REQUIRE(s.findCamera("") != nullptr);
  CHECK(s.findCamera("")->name == "front");
  CHECK(s.findCamera("front")->width == 320);
  CHECK(s.solver.quality == std::string("medium"));
  CHECK(s.render.mode == std::string("smooth"));
  CHECK(s.emittedPower().r == doctest::Approx(kPi * 10 * (0.04 + 0.01)));
  CHECK(s.diagnostics.size() == 2);  // the ignored keys of 'white', and the lamps' backs
  CHECK(countCode(s, "emitter-back") == 1);
}

// ---------------------------------------------------------------------------------------------
// Real-world files

TEST_CASE("wild: McGuire's CornellBox-Original.obj") {
  std::string path =
      HRAD_SOURCE_DIR "/../shared/scenes-wild/cornell-box-mcguire/CornellBox-Original.obj";
  if (!fs::exists(path)) {
    MESSAGE("skipped: " << path << " is absent");
    return;
  }
  Scene s = loadScene(path);
  CHECK(s.input.faces.size() == 18);
  CHECK(s.input.positions.size() == 72);
  CHECK(readMaterials(s) == 8);
  CHECK(countCode(s, "ignored-key") == 8);  // once per material
  CHECK(countCode(s, "non-planar") >= 1);   // "the faces are imperfect"
  CHECK(countCode(s, "degenerate-face") == 0);
  // The blocks stand on the floor: it is cut along their feet (contact-split); no area is lost
  CHECK(countCode(s, "contact-split") == 1);
  CHECK(s.patches.size() > 18 + countCode(s, "non-planar"));
  CHECK(patchArea(s) == doctest::Approx(faceArea(s)).epsilon(1e-3).scale(0));
  for (const Patch &p : s.patches) checkPatch(p);
  const Material &light = material(s, "light");
  CHECK(light.emission == RGB(17, 12, 4));
  CHECK(light.reflectance == RGB(0.78));
  CHECK(material(s, "leftWall").reflectance == RGB(0.63, 0.065, 0.05));
  // The light quad: 0.47 x 0.38, facing down.
  bool found = false;
  for (const Patch &p : s.patches)
    if (s.materialOf(p).name == "light") {
      found = true;
      CHECK(p.area == doctest::Approx(0.47 * 0.38));
      CHECK(near(p.normal, Vec3(0, -1, 0), 1e-9));
    }
  CHECK(found);
  CHECK(s.emittedPower().r == doctest::Approx(kPi * 17 * 0.47 * 0.38));
}

TEST_CASE("wild: the reference cornell_box.obj") {
  std::string path = HRAD_SOURCE_DIR "/../shared/reference/cornell-box/cornell_box.obj";
  if (!fs::exists(path)) {
    MESSAGE("skipped: " << path << " is absent");
    return;
  }
  Scene s = loadScene(path);
  CHECK(s.input.faces.size() == 16);
  CHECK(readMaterials(s) == 4);
  CHECK(s.objects.size() == 8);
  CHECK(countCode(s, "ignored-key") == 4);
  REQUIRE(countCode(s, "non-planar") == 1);  // the red wall, as published
  CHECK(findCode(s, "non-planar")->object == "left_wall");
  CHECK(countCode(s, "contact-split") == 1);
  CHECK(s.patches.size() > 17);
  CHECK(patchArea(s) == doctest::Approx(faceArea(s)).epsilon(1e-3).scale(0));
  for (const Patch &p : s.patches) checkPatch(p);
  CHECK(material(s, "light").emission == RGB(17, 12, 4));
  CHECK(s.emittedPower().g == doctest::Approx(kPi * 12 * 130 * 105));
  CHECK(s.bounds.hi.y == doctest::Approx(548.8));
}
