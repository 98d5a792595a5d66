// Textures: image decoding, the loader's texture cache and its warnings, MTL texture statements,
// texture coordinates through patch building, textured reflectance per element, cut-outs, and
// textured stills.
#include <doctest/doctest.h>

#include "test_util.h"

#include "core/error.h"
#include "image/texture_file.h"
#include "radiosity/formfactor.h"
#include "radiosity/solver.h"
#include "render/render.h"
#include "scene/readers.h"
#include "scene/scene.h"
#include "scene/texturing.h"

#include <stb/stb_image_write.h>

#include <cmath>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

using namespace hrad;

namespace {

struct TempDir : test::TempDir {
  TempDir() : test::TempDir("hrad-test-texture") {}
};

double srgbToLinear(double v) {
  return v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4);
}

// Writes an 8-bit PNG with `channels` channels per pixel (row 0 on top).
std::string writePng(const std::string &path, int w, int h, int channels,
                     const std::vector<unsigned char> &bytes) {
  REQUIRE(bytes.size() == size_t(w * h * channels));
  REQUIRE(stbi_write_png(path.c_str(), w, h, channels, bytes.data(), w * channels) != 0);
  return path;
}

const Diagnostic *findDiagnostic(const Scene &scene, const std::string &code) {
  for (const Diagnostic &d : scene.diagnostics)
    if (d.code == code) return &d;
  return nullptr;
}

// An n x n checkerboard of 8-bit grey values `dark` and `light`, dark in the top-left texel.
std::vector<unsigned char> checker(int n, unsigned char dark, unsigned char light) {
  std::vector<unsigned char> px(size_t(n * n));
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) px[size_t(y * n + x)] = (x + y) % 2 == 0 ? dark : light;
  return px;
}

// An emitting triangle far below the model (every scene needs light to load), its MTL written
// to dir/light.mtl: appended to an OBJ file's text.
std::string withLight(const TempDir &dir, const std::string &obj) {
  dir.write("light.mtl", "newmtl lamp\nKd 0 0 0\nKe 1 1 1\n");
  return obj + "mtllib light.mtl\nv 0 -50 0\nv 1 -50 0\nv 0 -50 1\nusemtl lamp\nf -3 -2 -1\n";
}

bool hasDiagnostic(const Scene &scene, const std::string &code, const std::string &text = {}) {
  for (const Diagnostic &d : scene.diagnostics)
    if (d.code == code && d.message.find(text) != std::string::npos) return true;
  return false;
}

}  // namespace

TEST_CASE("texture decoding: 8-bit colour sRGB to linear, alpha linear, grey to RGB") {
  TempDir dir;
  // 2x1 RGBA: (255, 128, 0, 64), (10, 20, 30, 255)
  std::string path = writePng(dir.path("rgba.png"), 2, 1, 4, {255, 128, 0, 64, 10, 20, 30, 255});
  TextureImage img = decodeTextureFile(path);
  REQUIRE(img.width == 2);
  REQUIRE(img.height == 1);
  CHECK(img.hasAlpha);
  REQUIRE(img.rgba.size() == 8);
  CHECK(img.rgba[0] == doctest::Approx(1.0));
  CHECK(img.rgba[1] == doctest::Approx(srgbToLinear(128 / 255.0)));
  CHECK(img.rgba[2] == doctest::Approx(0.0));
  CHECK(img.rgba[3] == doctest::Approx(64 / 255.0));
  CHECK(img.rgba[4] == doctest::Approx(srgbToLinear(10 / 255.0)));
  CHECK(img.rgba[7] == doctest::Approx(1.0));

  // Grey without alpha: all three channels alike, alpha 1; rows top first
  std::string grey = writePng(dir.path("grey.png"), 1, 2, 1, {200, 50});
  TextureImage g = decodeTextureFile(grey);
  CHECK_FALSE(g.hasAlpha);
  CHECK(g.rgba[0] == doctest::Approx(srgbToLinear(200 / 255.0)));
  CHECK(g.rgba[1] == g.rgba[0]);
  CHECK(g.rgba[2] == g.rgba[0]);
  CHECK(g.rgba[3] == 1.0f);
  CHECK(g.rgba[4] == doctest::Approx(srgbToLinear(50 / 255.0)));

  // The same bytes from memory; a truncated or empty image is an error naming it
  std::string bytes = [&] {
    std::ifstream in(path, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  }();
  TextureImage m = decodeTextureMemory(reinterpret_cast<const unsigned char *>(bytes.data()),
                                       bytes.size(), "model.glb#image0");
  CHECK(m.rgba == img.rgba);
  CHECK_THROWS_WITH_AS(decodeTextureMemory(reinterpret_cast<const unsigned char *>(bytes.data()),
                                           10, "model.glb#image1"),
                       doctest::Contains("model.glb#image1"), Error);
  CHECK_THROWS_WITH_AS(decodeTextureFile(dir.path("none.png")), doctest::Contains("no such file"),
                       Error);
  std::string junk = dir.write("junk.png", "this is not an image");
  CHECK_THROWS_WITH_AS(decodeTextureFile(junk), doctest::Contains("cannot decode"), Error);
}

TEST_CASE("texture loading: one decode per file, a missing file is a warning at its line") {
  TempDir dir;
  writePng(dir.path("a.png"), 1, 1, 3, {255, 255, 255});
  dir.write("junk.png", "not an image");
  Scene scene;
  detail::Loader loader(scene);
  FileLoc at{dir.path("m.mtl"), 3};
  int32_t a = loader.textureFromFile(dir.path("a.png"), at);
  CHECK(a == 0);
  // Another spelling of the same file: the same texture
  CHECK(loader.textureFromFile(dir.path("sub/../a.png"), FileLoc{dir.path("m.mtl"), 7}) == a);
  REQUIRE(scene.textures.size() == 1);
  CHECK(scene.textures[0].width == 1);
  CHECK(scene.textures[0].loc.line == 3);
  CHECK(scene.diagnostics.empty());

  CHECK(loader.textureFromFile(dir.path("missing.png"), FileLoc{dir.path("m.mtl"), 9}) == -1);
  CHECK(loader.textureFromFile(dir.path("junk.png"), FileLoc{dir.path("m.mtl"), 11}) == -1);
  CHECK(loader.textureFromFile(dir.path("missing.png"), FileLoc{dir.path("m.mtl"), 12}) == -1);
  REQUIRE(scene.diagnostics.size() == 3);
  for (const Diagnostic &d : scene.diagnostics) {
    CHECK(d.code == "missing-texture");
    CHECK(d.severity == Severity::Warning);
    CHECK(d.loc.file == dir.path("m.mtl"));
  }
  CHECK(scene.diagnostics[0].loc.line == 9);
  CHECK(scene.diagnostics[0].message.find("missing.png") != std::string::npos);
  CHECK(scene.diagnostics[0].message.find("no such file") != std::string::npos);
  CHECK(scene.diagnostics[1].message.find("junk.png") != std::string::npos);
  CHECK(scene.diagnostics[2].loc.line == 12);
  CHECK(scene.textures.size() == 1);
  CHECK(hasDiagnostic(scene, "missing-texture", "flat reflectance"));
}

TEST_CASE("mtl: map_Kd and map_d with -s and -o, other options ignored once, names with blanks") {
  TempDir dir;
  writePng(dir.path("tex.png"), 2, 2, 3, std::vector<unsigned char>(12, 128));
  writePng(dir.path("my alpha.png"), 2, 2, 1, {0, 255, 255, 0});
  dir.write("m.mtl",
            "newmtl a\n"
            "Kd 0.3 0.4 0.5\n"
            "map_Kd -s 2 3 -o 0.5 0.25 tex.png\n"
            "map_d -clamp on -imfchan m my alpha.png\n"
            "newmtl b\n"
            "Kd 0.3 0.4 0.5\n"
            "map_Kd -s 4 -bm 0.5 -clamp off -foo tex.png\n"
            "newmtl c\n"
            "Kd 0.3 0.4 0.5\n"
            "map_Kd missing.png\n");
  std::string obj = dir.write("m.obj", withLight(dir,
                                                 "mtllib m.mtl\n"
                                                 "v 0 0 0\nv 1 0 0\nv 1 1 0\n"
                                                 "vt 0 0\nvt 1 0\nvt 1 1\n"
                                                 "usemtl a\nf 1/1 2/2 3/3\n"
                                                 "usemtl b\nf 1/1 2/2 3/3\n"
                                                 "usemtl c\nf 1/1 2/2 3/3\n"));
  Scene scene = loadScene(obj);
  REQUIRE(scene.materials.size() == 5);  // a, b, c, the light and the light's black back
  CHECK(scene.materials.back().emitterBack);
  REQUIRE(scene.textures.size() == 2);  // one decode of tex.png for two materials
  const Material &a = scene.materials[0], &b = scene.materials[1], &c = scene.materials[2];
  CHECK(a.diffuseMap.present());
  CHECK(a.diffuseMap.scale == Vec2(2.0, 3.0));
  CHECK(a.diffuseMap.offset == Vec2(0.5, 0.25));
  REQUIRE(a.alphaMap.present());
  CHECK(scene.textures[size_t(a.alphaMap.texture)].file.find("my alpha.png") != std::string::npos);
  CHECK_FALSE(a.alphaFromDiffuse);
  // With a texture, Kd is not applied on top of it (it is the fallback)
  CHECK(a.reflectance == RGB(1.0));
  CHECK(b.diffuseMap.texture == a.diffuseMap.texture);
  CHECK(b.diffuseMap.scale == Vec2(4.0, 4.0));  // one -s value scales both axes
  CHECK(b.diffuseMap.offset == Vec2(0.0, 0.0));
  // The texture that cannot be read: a warning at its line, and Kd kept
  CHECK_FALSE(c.diffuseMap.present());
  CHECK(c.reflectance == RGB(0.3, 0.4, 0.5));
  const Diagnostic *missing = findDiagnostic(scene, "missing-texture");
  REQUIRE(missing != nullptr);
  CHECK(missing->loc.file == dir.path("m.mtl"));
  CHECK(missing->loc.line == 10);
  CHECK(missing->message.find("missing.png") != std::string::npos);
  // Each ignored option once, at its first line
  std::vector<std::pair<std::string, int>> ignored;
  for (const Diagnostic &d : scene.diagnostics)
    if (d.code == "ignored-texture-option") ignored.emplace_back(d.message, d.loc.line);
  REQUIRE(ignored.size() == 4);  // -clamp, -imfchan, -bm, -foo
  CHECK(ignored[0].first.find("-clamp") != std::string::npos);
  CHECK(ignored[0].second == 4);
  CHECK(ignored[1].first.find("-imfchan") != std::string::npos);
  CHECK(ignored[2].first.find("-bm") != std::string::npos);
  CHECK(ignored[2].second == 7);
  CHECK(ignored[3].first.find("-foo") != std::string::npos);

  // Errors name the line
  dir.write("bad.mtl", "newmtl a\nKd 1 1 1\nmap_Kd -s\n");
  std::string bad = dir.write(
      "bad.obj", withLight(dir, "mtllib bad.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n"));
  CHECK_THROWS_WITH_AS(loadScene(bad), doctest::Contains("bad.mtl:3"), Error);
  dir.write("bad3.mtl", "newmtl a\nKd 1 1 1\nmap_Kd -s 0 1 x.png\n");
  std::string bad3 =
      dir.write("bad3.obj",
                withLight(dir, "mtllib bad3.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n"));
  CHECK_THROWS_WITH_AS(loadScene(bad3), doctest::Contains("bad3.mtl:3"), Error);
}

TEST_CASE("obj: vt per face corner reach the patches through splits, copies and mirrors") {
  TempDir dir;
  // A planar quad, a non-planar quad (split into triangles), a quad with texture coordinates on
  // some corners only, and a planar quad whose corners do not map affinely (a trapezoid in uv)
  std::string obj =
      dir.write("uv.obj", withLight(dir,
                                    "v 0 0 0\nv 2 0 0\nv 2 1 0\nv 0 1 0\n"
                                    "v 0 0 5\nv 2 0 5\nv 2 1 5.5\nv 0 1 5\n"
                                    "v 0 0 9\nv 1 0 9\nv 1 1 9\nv 0 1 9\n"
                                    "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvt 0.75 1\nvt 0.25 1\n"
                                    "f 1/1 2/2 3/3 4/4\n"
                                    "f 5/1 6/2 7/3 8/4\n"
                                    "f 9/1 10 11/3 12/4\n"
                                    "f 9/1 10/2 11/5 12/6\n"));
  Scene scene = loadScene(obj);
  REQUIRE(scene.input.uvs.size() == 6);
  REQUIRE(scene.input.faces.size() == 5);
  CHECK(scene.input.faces[0].uvs == std::vector<uint32_t>{0, 1, 2, 3});
  CHECK(scene.input.faces[2].uvs.empty());
  CHECK(hasDiagnostic(scene, "partial-texcoords"));
  auto patchesOf = [&](uint32_t face) {
    std::vector<const Patch *> out;
    for (const Patch &p : scene.patches)
      if (p.face == face) out.push_back(&p);
    return out;
  };
  // Every patch's map reproduces its corners and, on the planar quad, the expected uv anywhere
  for (const Patch &p : scene.patches) {
    if (p.face == 4) continue;  // the light
    if (p.face == 2) {
      CHECK_FALSE(p.hasUvs());
      continue;
    }
    REQUIRE(p.uvs.size() == p.vertices.size());
    for (size_t i = 0; i < p.vertices.size(); ++i) {
      CHECK(p.uvAt(p.vertices[i]).x == doctest::Approx(p.uvs[i].x));
      CHECK(p.uvAt(p.vertices[i]).y == doctest::Approx(p.uvs[i].y));
    }
  }
  REQUIRE(patchesOf(0).size() == 1);
  const Patch &quad = *patchesOf(0)[0];
  CHECK(quad.uvAt(Vec3(1.0, 0.5, 0.0)).x == doctest::Approx(0.5));
  CHECK(quad.uvAt(Vec3(1.0, 0.5, 0.0)).y == doctest::Approx(0.5));
  CHECK(quad.uvAt(Vec3(1.5, 0.25, 0.0)).x == doctest::Approx(0.75));
  CHECK(patchesOf(1).size() == 2);  // non-planar: two triangles, each with its corners' uvs
  CHECK(patchesOf(3).size() == 2);  // not affine in uv: two triangles

  // Two-sided copies and mirroring instances keep the uvs on the same points
  std::string mtl = dir.write("two.mtl", "newmtl t\nKd 0.5 0.5 0.5\nnewmtl lamp\nKe 1 1 1\n");
  (void)mtl;
  std::string two = dir.write("two.obj",
                              "mtllib two.mtl\nv 0 0 0\nv 2 0 0\nv 2 1 0\nv 0 1 0\n"
                              "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl t\nf 1/1 2/2 3/3 4/4\n"
                              "v 0 -50 0\nv 1 -50 0\nv 0 -50 1\nusemtl lamp\nf 5 6 7\n");
  std::string json = dir.write("two.json",
                               R"({"hrad_scene": 1,
  "materials": {"t": {"two_sided": true}},
  "geometry": [{"file": "two.obj"},
               {"file": "two.obj", "transform": {"scale": [-1, 1, 1], "translate": [10, 0, 0]}}]})");
  Scene s2 = loadScene(json);
  REQUIRE(s2.patches.size() == 8);  // and the two lamps' black backs, which have no texture
  for (const Patch &p : s2.patches) {
    if (s2.materialOf(p).isEmitter() || s2.materialOf(p).emitterBack) continue;
    REQUIRE(p.hasUvs());
    // A point's uv does not depend on which copy it is read from: u = x / 2 (or mirrored)
    const bool mirrored = p.vertices[0].x > 5.0;
    const Vec3 at = mirrored ? Vec3(10.0 - 1.5, 0.25, 0.0) : Vec3(1.5, 0.25, 0.0);
    CHECK(p.uvAt(at).x == doctest::Approx(0.75));
    CHECK(p.uvAt(at).y == doctest::Approx(0.25));
  }
}

TEST_CASE("obj: contact splits keep the texture coordinates of the split patch") {
  TempDir dir;
  // A textured floor with a wall standing on it across the middle
  std::string obj = dir.write("contact.obj", withLight(dir,
                                                       "v 0 0 0\nv 4 0 0\nv 4 0 -4\nv 0 0 -4\n"
                                                       "v 2 0 0\nv 2 0 -4\nv 2 2 -4\nv 2 2 0\n"
                                                       "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
                                                       "f 1/1 2/2 3/3 4/4\n"
                                                       "f 5 6 7 8\n"));
  Scene scene = loadScene(obj);
  size_t floorPieces = 0;
  for (const Patch &p : scene.patches) {
    if (p.face != 0) continue;
    ++floorPieces;
    REQUIRE(p.uvs.size() == p.vertices.size());
    for (size_t i = 0; i < p.vertices.size(); ++i) {
      // u = x / 4, v = -z / 4 on the whole floor
      CHECK(p.uvs[i].x == doctest::Approx(p.vertices[i].x / 4.0));
      CHECK(p.uvs[i].y == doctest::Approx(-p.vertices[i].z / 4.0));
    }
  }
  CHECK(floorPieces == 2);
}

namespace {

// A 1 x 1 floor (z = 0, facing +z, u along x and v along y) with an n x n checkerboard, under a
// square light of side 0.5 at height 1 facing down.
std::string checkerFloor(const TempDir &dir, int n, unsigned char dark, unsigned char light,
                         const std::string &extraMtl = {}) {
  writePng(dir.path("checker.png"), n, n, 1, checker(n, dark, light));
  dir.write("floor.mtl", "newmtl floor\nKd 0.8 0.8 0.8\nmap_Kd checker.png\n" + extraMtl +
                             "newmtl light\nKd 0 0 0\nKe 1 1 1\n");
  return dir.write("floor.obj",
                   "mtllib floor.mtl\n"
                   "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
                   "v 0.25 0.25 1\nv 0.75 0.25 1\nv 0.75 0.75 1\nv 0.25 0.75 1\n"
                   "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
                   "usemtl floor\nf 1/1 2/2 3/3 4/4\n"
                   "usemtl light\nf 8 7 6 5\n");
}

// The mean over the rectangle [x0, x1] x [y0, y1] (uv) of an n x n checkerboard with linear
// values a (texels with x + y even, counted from the top-left) and b: separable overlaps.
double checkerMean(int n, double a, double b, double x0, double x1, double y0, double y1) {
  double sum = 0.0;
  for (int i = 0; i < n; ++i) {
    const double ox = std::max(0.0, std::min(x1, (i + 1.0) / n) - std::max(x0, double(i) / n));
    for (int j = 0; j < n; ++j) {
      // Row j (top first) covers v in [1 - (j + 1) / n, 1 - j / n]
      const double oy =
          std::max(0.0, std::min(y1, 1.0 - double(j) / n) - std::max(y0, 1.0 - (j + 1.0) / n));
      sum += ox * oy * ((i + j) % 2 == 0 ? a : b);
    }
  }
  return sum / ((x1 - x0) * (y1 - y0));
}

}  // namespace

TEST_CASE("solver: each element reflects the analytic mean of the checkerboard over it") {
  TempDir dir;
  const int n = 8;
  Scene scene = loadScene(checkerFloor(dir, n, 40, 220));
  // (texels are stored as floats)
  const double a = float(srgbToLinear(40 / 255.0)), b = float(srgbToLinear(220 / 255.0));
  SolverOptions options;
  Solver solver(scene, options);
  solver.solve();
  const Hierarchy &h = solver.hierarchy();
  REQUIRE(scene.patches[0].material == 0);
  size_t checked = 0, fine = 0;
  for (uint32_t id = 0; id < h.size(); ++id) {
    if (h[id].patch != 0) continue;
    const Bounds2 &cell = h[id].cell;
    // The floor's frame: origin (0, 0, 0), tangent +x, bitangent +y, so the cell is the uv box
    const double expected = checkerMean(n, a, b, cell.lo.x, cell.hi.x, cell.lo.y, cell.hi.y);
    const RGB rho = solver.reflectance(id);
    CHECK(rho.r == doctest::Approx(expected).epsilon(1e-9));
    CHECK(rho.g == rho.r);
    CHECK(solver.coverage(id) == 1.0);
    ++checked;
    if (cell.hi.x - cell.lo.x < 1.0 / n) ++fine;
    if (h[id].isLeaf()) {
      // B = rho H on the leaves, with the leaf's own rho
      CHECK(solver.radiosity(id).r == doctest::Approx(rho.r * solver.irradiance(id).r));
    }
  }
  CHECK(checked > 20);
  CHECK(fine > 0);  // elements smaller than a texel, and...
  // ...the root: the whole texture's mean
  CHECK(solver.reflectance(0).r == doctest::Approx(0.5 * (a + b)).epsilon(1e-9));
}

TEST_CASE("solver: a textured MTL material of opacity d reflects d times its texels") {
  TempDir dir;
  const int n = 8;
  Scene scene = loadScene(checkerFloor(dir, n, 40, 220, "d 0.25\nTf 1 0.8 0.6\n"));
  const double a = float(srgbToLinear(40 / 255.0)), b = float(srgbToLinear(220 / 255.0));
  const Material &floor = scene.materials[scene.patches[0].material];
  CHECK(floor.reflectance == RGB(0.25));  // the texture's factor
  CHECK(glm::length(floor.transmittance - RGB(0.75, 0.6, 0.45)) < 1e-12);
  CHECK(hasDiagnostic(scene, "mtl-transmittance", "reflecting 0.25 times its texture"));
  Solver solver(scene, SolverOptions{});
  CHECK(solver.reflectance(0).r == doctest::Approx(0.25 * 0.5 * (a + b)).epsilon(1e-9));
}

TEST_CASE("texturing: footprint means at coarse mip levels, repeats and the scale/offset map") {
  TempDir dir;
  const int n = 64;
  Scene scene = loadScene(checkerFloor(dir, n, 0, 255));
  SurfaceTextures textures(scene);
  const Patch &floor = scene.patches[0];
  REQUIRE(textures.textured(floor));
  // The whole floor covers 64 x 64 texels: integrated at a coarser level, still exactly 1/2
  std::vector<std::vector<Vec2>> all = {floor.polygon};
  CHECK(textures.mean(floor, all).reflectance.r == doctest::Approx(0.5 * double(0.999f)));
  // A box of 3 x 5 texels, aligned with them: exact at level 0
  const double t = 1.0 / n;
  std::vector<std::vector<Vec2>> box = {{{0, 0}, {3 * t, 0}, {3 * t, 5 * t}, {0, 5 * t}}};
  const double m = checkerMean(n, 0.0, double(0.999f), 0, 3 * t, 0, 5 * t);
  CHECK(textures.mean(floor, box).reflectance.r == doctest::Approx(m).epsilon(1e-9));
  // A triangle over half a texel: the texel's value
  std::vector<std::vector<Vec2>> tri = {
      {{0.1 * t, 0.1 * t}, {0.9 * t, 0.1 * t}, {0.1 * t, 0.9 * t}}};
  const double bottomLeft = ((0 + (n - 1)) % 2 == 0) ? 0.0 : double(0.999f);
  CHECK(textures.mean(floor, tri).reflectance.r == doctest::Approx(bottomLeft));
  CHECK(textures.at(floor, Vec2(0.5 * t, 0.5 * t)).reflectance.r == doctest::Approx(bottomLeft));
}

TEST_CASE("render: the still shows the checker texel by texel, E + rho(x) H / pi") {
  TempDir dir;
  const int n = 4;
  Scene scene = loadScene(checkerFloor(dir, n, 40, 220));
  const double a = float(srgbToLinear(40 / 255.0)), b = float(srgbToLinear(220 / 255.0));
  Solver solver(scene, SolverOptions{});
  solver.solve();
  for (RenderMode mode : {RenderMode::Flat, RenderMode::Smooth, RenderMode::Gather}) {
    CAPTURE(renderModeName(mode));
    RenderOptions o;
    o.mode = mode;
    o.progress = false;
    Renderer renderer(solver, o);
    // Straight down onto texel centres (between the light and the floor's edge)
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        const double u = (i + 0.5) / n, v = 1.0 - (j + 0.5) / n;
        if (u > 0.2 && u < 0.8 && v > 0.2 && v < 0.8) continue;  // under the light's back
        Ray ray{Vec3(u, v, 0.5), Vec3(0.0, 0.0, -1.0)};
        Renderer::Sample s = renderer.trace(ray, 7);
        REQUIRE(s.hit);
        const double rho = (i + j) % 2 == 0 ? a : b;
        CHECK(s.radiance.r == doctest::Approx(rho * s.irradiance.r / kPi).epsilon(1e-9));
        CHECK(s.irradiance.r > 0.0);
      }
    // Rendered image: across a texel edge the radiance jumps by the texels' ratio (the
    // irradiance is continuous in the smooth and gather modes)
    if (mode == RenderMode::Flat) continue;
    Ray left{Vec3(0.25 - 1e-4, 0.1, 0.5), Vec3(0.0, 0.0, -1.0)};
    Ray right{Vec3(0.25 + 1e-4, 0.1, 0.5), Vec3(0.0, 0.0, -1.0)};
    const double L0 = renderer.trace(left, 1).radiance.r, L1 = renderer.trace(right, 1).radiance.r;
    // texel column 0 of the bottom row (j = 3) is light (0 + 3 odd), column 1 dark
    CHECK(L0 / L1 == doctest::Approx(b / a).epsilon(0.02));
  }
}

TEST_CASE("cut-outs: a grille's holes let light and rays through, its shadow matches them") {
  TempDir dir;
  // Stripes along v: texel columns 0 and 2 are holes (alpha 0), 1 and 3 opaque
  writePng(dir.path("grille.png"), 4, 1, 4,
           {255, 255, 255, 0, 255, 255, 255, 255, 255, 255, 255, 0, 255, 255, 255, 255});
  dir.write("g.mtl",
            "newmtl floor\nKd 0.5 0.5 0.5\n"
            "newmtl grille\nKd 0.5 0.5 0.5\nmap_Kd grille.png\n"
            "newmtl light\nKd 0 0 0\nKe 1 1 1\n");
  std::string obj = dir.write("g.obj",
                              "mtllib g.mtl\n"
                              "v -1 -1 0\nv 2 -1 0\nv 2 2 0\nv -1 2 0\n"
                              "v 0 0 0.1\nv 1 0 0.1\nv 1 1 0.1\nv 0 1 0.1\n"
                              "v 0.45 0.45 3\nv 0.55 0.45 3\nv 0.55 0.55 3\nv 0.45 0.55 3\n"
                              "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
                              "usemtl floor\nf 1 2 3 4\n"
                              "usemtl grille\nf 5/1 6/2 7/3 8/4\n"
                              "usemtl light\nf 12 11 10 9\n");
  Scene scene = loadScene(obj);
  REQUIRE(scene.materials[1].alphaFromDiffuse);
  Solver solver(scene, SolverOptions{});
  const Visibility &vis = solver.visibility();
  REQUIRE(vis.hasCutOuts());
  const Vec3 lamp(0.5, 0.5, 2.99);
  // Through a hole (u in (0, 1/4)) and through a bar (u in (1/4, 1/2))
  CHECK(vis.visible(Vec3(0.125, 0.5, 0.0), lamp));
  CHECK_FALSE(vis.visible(Vec3(0.375, 0.5, 0.0), lamp));
  CHECK(vis.transmittance(Vec3(0.625, 0.5, 0.0), lamp) == RGB(1.0));
  CHECK(vis.transmittance(Vec3(0.875, 0.5, 0.0), lamp) == RGB(0.0));
  // Primary rays: through a hole onto the floor, onto the bar
  RayHit hole = vis.intersect(Vec3(0.125, 0.5, 1.0), Vec3(0, 0, -1));
  RayHit bar = vis.intersect(Vec3(0.375, 0.5, 1.0), Vec3(0, 0, -1));
  REQUIRE(hole.hit);
  REQUIRE(bar.hit);
  CHECK(hole.patch == 0);
  CHECK(bar.patch == 1);

  solver.solve();
  // The grille's elements reflect and absorb on their opaque half only
  CHECK(solver.coverage(1) == doctest::Approx(0.5));
  // (a white texture: the reflectance is capped at 0.999)
  CHECK(solver.reflectance(1).r == doctest::Approx(0.5 * double(0.999f)));
  // The floor's shadow: lit under the holes, dark under the bars (gather: shadow rays)
  RenderOptions o;
  o.mode = RenderMode::Gather;
  o.progress = false;
  o.shadowRays = 64;
  Renderer renderer(solver, o);
  for (int k = 0; k < 4; ++k) {
    const double x = 0.125 + 0.25 * k;
    const Vec3 p(x, 0.5, 0.0);
    Renderer::Sample s = renderer.trace(Ray{Vec3(x, 0.5, 0.05), Vec3(0, 0, -1)}, 3);
    REQUIRE(s.hit);
    const std::vector<Vec3> light = {Vec3(0.45, 0.45, 3), Vec3(0.45, 0.55, 3), Vec3(0.55, 0.55, 3),
                                     Vec3(0.55, 0.45, 3)};
    const double open = kPi * pointToPolygon(p, Vec3(0, 0, 1), light, Vec3(0, 0, -1));
    CAPTURE(k);
    if (k % 2 == 0)
      CHECK(s.irradiance.r == doctest::Approx(open).epsilon(0.02));
    else
      CHECK(s.irradiance.r < 0.05 * open);
  }
  // The solved floor too: the leaf under a hole's centre gets several times the light of the
  // leaf under a bar's
  const Hierarchy &h = solver.hierarchy();
  const double underHole =
      solver.irradiance(h.findLeaf(0, scene.patches[0].to2D(Vec3(0.625, 0.5, 0)))).r;
  const double underBar =
      solver.irradiance(h.findLeaf(0, scene.patches[0].to2D(Vec3(0.875, 0.5, 0)))).r;
  CHECK(underHole > 3.0 * underBar);
}

TEST_CASE("cut-outs: the textured room balances its energy with light passing the grille") {
  Scene scene = loadScene(test::sourceDir() + "/scenes/textured-room/textured-room.json");
  Solver solver(scene, SolverOptions{});
  REQUIRE(solver.visibility().hasCutOuts());
  solver.solve();
  const EnergyBalance &e = solver.energy();
  for (int c = 0; c < 3; ++c) {
    CAPTURE(c);
    // A closed room: nearly all of it absorbed, and the books balanced (a cut-out counted with
    // its whole area in the enclosure sums left 7% unaccounted)
    CHECK(e.absorbed[c] > 0.99 * e.emitted[c]);
    CHECK(std::abs(e.emitted[c] - e.absorbed[c] - e.escaped[c]) < 0.005 * e.emitted[c]);
  }
}
