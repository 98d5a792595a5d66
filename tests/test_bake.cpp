// hrad_bake: texel density, packing without overlap, dilation of the padding, texel values equal
// to the smooth solution at the texel's point, seam agreement, no leaks at a wall's foot, and the
// glTF re-read by assimp with both UV sets.
#include <doctest/doctest.h>

#include "bake/bake.h"
#include "render/render.h"
#include "render/smooth.h"
#include "scene/scene.h"
#include "test_util.h"

#include <assimp/scene.h>
#include <assimp/Importer.hpp>
#include <nlohmann/json.hpp>

#include <fstream>
#include <iomanip>
#include <memory>

using namespace hrad;
using V = glm::dvec3;

namespace {

struct Solved {
  std::unique_ptr<Scene> scene;
  std::unique_ptr<Solver> solver;
};

Solved solve(const std::string &path) {
  Solved r;
  r.scene = std::make_unique<Scene>(loadScene(path));
  SolverOptions o;
  o.eps = 1e-3;
  o.minArea = 1e-4;
  r.solver = std::make_unique<Solver>(*r.scene, o);
  r.solver->solve();
  return r;
}

// A 1 x 2 floor (normal +y) under a small square light
std::string quadScene() {
  test::ObjBuilder b;
  b.material("white", V(0.5));
  b.material("light", V(0.0), V(10.0));
  b.rect("white", V(0, 0, 0), V(0, 0, 2), V(1, 0, 0));
  b.rect("light", V(0.4, 1, 0.9), V(0.2, 0, 0), V(0, 0, 0.2));
  return b.write("bake-quad");
}

// A 2 x 2 floor made of four 1 x 1 quads, a light above
std::string fourQuadScene() {
  test::ObjBuilder b;
  b.material("white", V(0.5));
  b.material("light", V(0.0), V(10.0));
  for (int i = 0; i < 2; ++i)
    for (int k = 0; k < 2; ++k) b.rect("white", V(i, 0, k), V(0, 0, 1), V(1, 0, 0));
  b.rect("light", V(0.8, 1.5, 0.8), V(0.4, 0, 0), V(0, 0, 0.4));
  return b.write("bake-four");
}

// Two perpendicular walls meeting along the y axis (x = 0 facing +x, z = 0 facing +z), lit by a
// light symmetric under x <-> z, so the irradiance along the shared edge is the same on both
std::string cornerScene() {
  test::ObjBuilder b;
  b.material("white", V(0.5));
  b.material("light", V(0.0), V(10.0));
  b.rect("white", V(0, 0, 0), V(0, 1, 0), V(0, 0, 1));
  b.rect("white", V(0, 0, 0), V(1, 0, 0), V(0, 1, 0));
  b.rect("light", V(0.3, 0.9, 0.3), V(0.4, 0, 0), V(0, 0, 0.4));
  return b.write("bake-corner");
}

// A one-sided wall (x = 0, facing +x) standing on a 2 x 2 floor; the light is on the +x side,
// so the floor at x < 0 receives nothing at all
std::string wallScene() {
  test::ObjBuilder b;
  b.material("white", V(0.5));
  b.material("light", V(0.0), V(10.0));
  b.rect("white", V(-1, 0, -1), V(0, 0, 2), V(2, 0, 0));
  b.rect("white", V(0, 0, -1), V(0, 1, 0), V(0, 0, 2));
  b.rect("light", V(0.3, 0.8, -0.2), V(0.4, 0, 0), V(0, 0, 0.4));
  return b.write("bake-wall");
}

// A closed box (five faces, no bottom) standing on a lit floor, turned 30 degrees so its foot
// crosses the texel grid
std::string boxScene() {
  test::ObjBuilder b;
  b.material("white", V(0.5));
  b.material("light", V(0.0), V(10.0));
  b.rect("white", V(-1, 0, -1), V(0, 0, 2), V(2, 0, 0));
  b.rect("light", V(-0.2, 1.5, -0.2), V(0.4, 0, 0), V(0, 0, 0.4));
  const double c = std::cos(0.5236), s = std::sin(0.5236);
  const V u(0.6 * c, 0, 0.6 * s), w(-0.6 * s, 0, 0.6 * c), h(0, 0.4, 0), o(-0.1, 0, -0.35);
  b.rect("white", o + h, w, u);  // top, +y
  b.rect("white", o, h, u);      // the four sides, facing out
  b.rect("white", o + u, h, w);
  b.rect("white", o + u + w, h, -u);
  b.rect("white", o + w, h, -w);
  return b.write("bake-box");
}

uint32_t chartWithNormal(const Atlas &atlas, const V &n) {
  for (uint32_t c = 0; c < atlas.charts.size(); ++c)
    if (glm::dot(atlas.charts[c].normal, n) > 0.999) return c;
  FAIL("no chart with that normal");
  return 0;
}

}  // namespace

TEST_CASE("a 1 x 2 quad at texel size 0.1 is a 10 x 20 texel chart plus padding") {
  Scene scene = loadScene(quadScene());
  Atlas atlas = buildAtlas(scene, 0.1, 2, 2048);
  REQUIRE(atlas.charts.size() == 2);
  const Chart &floor = atlas.charts[chartWithNormal(atlas, V(0, 1, 0))];
  Vec2 size(floor.width, floor.height);
  if (size.x > size.y) std::swap(size.x, size.y);
  CHECK(size == Vec2(10, 20));
  CHECK(floor.x >= 2);
  CHECK(floor.y >= 2);
  // Page coordinates: the chart's frame corner is its top-left or bottom-left texel corner, and
  // fromPage inverts toPage
  const uint32_t fc = chartWithNormal(atlas, V(0, 1, 0));
  CHECK(atlas.toPage(fc, floor.bounds.lo) == Vec2(floor.x, floor.y + floor.height));
  Vec2 q(0.37, 0.81);
  CHECK(glm::length(atlas.fromPage(fc, atlas.toPage(fc, q)) - q) < 1e-12);
  // The smallest power of two holding 14 x 24 plus the light's 6 x 6
  CHECK(atlas.pageSizes == std::vector<int>{32});
  // A texel size twice as large halves the texel counts
  Atlas coarse = buildAtlas(scene, 0.2, 2, 2048);
  const Chart &c2 = coarse.charts[chartWithNormal(coarse, V(0, 1, 0))];
  CHECK(c2.width * c2.height == 50);
}

TEST_CASE("charts do not overlap and stay inside their page") {
  Scene scene = loadScene(test::sourceDir() + "/scenes/cornell-box/cornell_box.obj");
  for (auto [texel, maxPage] : {std::pair{10.0, 128}, {10.0, 256}, {5.0, 2048}}) {
    Atlas atlas = buildAtlas(scene, texel, 2, maxPage);
    INFO("max page " << maxPage << ", pages " << atlas.pageSizes.size());
    if (maxPage == 128) CHECK(atlas.pageSizes.size() > 1);
    for (int side : atlas.pageSizes) {
      CHECK(side <= maxPage);
      CHECK((side & (side - 1)) == 0);
    }
    const int p = atlas.padding;
    for (size_t a = 0; a < atlas.charts.size(); ++a) {
      const Chart &A = atlas.charts[a];
      REQUIRE(A.page >= 0);
      const int side = atlas.pageSizes[size_t(A.page)];
      CHECK(A.x - p >= 0);
      CHECK(A.y - p >= 0);
      CHECK(A.x + A.width + p <= side);
      CHECK(A.y + A.height + p <= side);
      for (size_t b = a + 1; b < atlas.charts.size(); ++b) {
        const Chart &B = atlas.charts[b];
        if (B.page != A.page) continue;
        bool apart = A.x + A.width + p <= B.x - p || B.x + B.width + p <= A.x - p ||
                     A.y + A.height + p <= B.y - p || B.y + B.height + p <= A.y - p;
        CHECK(apart);
      }
    }
  }
}

TEST_CASE("a chart larger than a page is an error suggesting a texel size") {
  Scene scene = loadScene(quadScene());
  try {
    buildAtlas(scene, 0.01, 2, 128);
    FAIL("expected an error");
  } catch (const Error &e) {
    CHECK(std::string(e.what()).find("texel size of") != std::string::npos);
    CHECK(std::string(e.what()).find("chart") != std::string::npos);
  }
}

TEST_CASE("charts join coplanar neighbours, but not across a wall standing between them") {
  Scene four = loadScene(fourQuadScene());
  std::vector<Chart> charts = buildCharts(four);
  CHECK(charts.size() == 2);
  CHECK(charts[0].patches.size() == 4);
  for (const auto &outline : charts[0].outline) {
    int interior = 0;
    for (uint8_t o : outline) interior += o == 0;
    CHECK(interior == 2);  // each quad shares two edges with its neighbours
  }
  // The wall's foot cuts the floor in two; the wall stands on their shared edge: two charts
  Scene wall = loadScene(wallScene());
  std::vector<uint32_t> floorCharts;
  Atlas atlas = buildAtlas(wall, 0.1, 2, 2048);
  for (uint32_t c = 0; c < atlas.charts.size(); ++c)  // (the lamp's black back faces up too)
    if (atlas.charts[c].normal.y > 0.999 &&
        !wall.materialOf(wall.patches[atlas.charts[c].patches[0]]).emitterBack)
      floorCharts.push_back(c);
  REQUIRE(floorCharts.size() == 2);
  for (uint32_t c : floorCharts) CHECK(atlas.charts[c].patches.size() == 1);
  // A box cuts the floor along the chords through its foot: the pieces around it join along the
  // chords' free parts, the piece under the box stays apart
  Scene box = loadScene(boxScene());
  size_t floorPatches = 0;
  for (const Patch &P : box.patches) floorPatches += P.normal.y > 0.999 && P.vertices[0].y < 1e-9;
  CHECK(floorPatches >= 5);
  std::vector<size_t> sizes;
  for (const Chart &c : buildCharts(box))
    if (c.normal.y > 0.999 && c.origin.y < 1e-9) sizes.push_back(c.patches.size());
  std::sort(sizes.begin(), sizes.end());
  CHECK(sizes == std::vector<size_t>{1, floorPatches - 1});
}

TEST_CASE("smooth texels equal SmoothRadiosity at the texel's world point") {
  Solved s = solve(fourQuadScene());
  SmoothRadiosity smooth(*s.solver);
  for (BakeQuantity quantity : {BakeQuantity::Irradiance, BakeQuantity::Radiosity}) {
    BakeOptions o;
    o.texelSize = 0.05;
    o.quantity = quantity;
    LightMap map = bakeLightMap(*s.solver, o);
    size_t covered = 0;
    for (uint32_t c = 0; c < map.atlas.charts.size(); ++c) {
      const Chart &C = map.atlas.charts[c];
      for (int j = 0; j < C.height; ++j)
        for (int i = 0; i < C.width; ++i) {
          const TexelSample &t = map.sample(c, i, j);
          if (t.patch == kInvalidId) continue;
          ++covered;
          const Patch &P = s.scene->patches[t.patch];
          SmoothRadiosity::Value v = smooth.lookup(t.patch, P.to2D(t.p));
          RGB want = quantity == BakeQuantity::Irradiance ? v.irradiance : v.radiosity;
          RGB got = map.pages[size_t(C.page)].pixel(map.pixelX(c, i), map.pixelY(c, j));
          INFO(std::setprecision(17)
               << "chart " << c << " texel " << i << "," << j << " got " << got.x << " " << got.y
               << " " << got.z << " want " << want.x << " " << want.y << " " << want.z);
          const bool same = got == RGB(glm::vec3(want));
          REQUIRE(same);
          // The sample lies on the patch plane, within the texel's reach of its centre
          CHECK(std::abs(glm::dot(t.p - P.origin, P.normal)) < 1e-9);
          CHECK(glm::length(C.to2D(t.p) - map.atlas.texelCenter(c, i, j)) <=
                0.71 * o.texelSize + 1e-12);
        }
    }
    // The floor is 40 x 40 texels, the light 8 x 8
    CHECK(covered == 40 * 40 + 8 * 8);
  }
}

TEST_CASE("dilation fills the padding ring of a lit chart") {
  Solved s = solve(quadScene());
  BakeOptions o;
  o.texelSize = 0.1;
  o.padding = 3;
  LightMap map = bakeLightMap(*s.solver, o);
  const uint32_t c = chartWithNormal(map.atlas, V(0, 1, 0));
  const Chart &C = map.atlas.charts[c];
  const Image &page = map.pages[size_t(C.page)];
  const auto &state = map.state[size_t(C.page)];
  size_t ring = 0;
  for (int y = C.y - o.padding; y < C.y + C.height + o.padding; ++y)
    for (int x = C.x - o.padding; x < C.x + C.width + o.padding; ++x) {
      bool inside = x >= C.x && x < C.x + C.width && y >= C.y && y < C.y + C.height;
      if (inside) {
        CHECK(state[page.index(x, y)] == kTexelCovered);
        continue;
      }
      ++ring;
      CHECK(state[page.index(x, y)] == kTexelDilated);
      CHECK(luminance(page.pixel(x, y)) > 0.0);
    }
  CHECK(ring == size_t((C.width + 6) * (C.height + 6) - C.width * C.height));
}

TEST_CASE("texels on both sides of a seam agree") {
  Solved s = solve(cornerScene());
  BakeOptions o;
  o.texelSize = 0.05;
  LightMap map = bakeLightMap(*s.solver, o);
  const uint32_t a = chartWithNormal(map.atlas, V(1, 0, 0)),
                 b = chartWithNormal(map.atlas, V(0, 0, 1));
  // Texels sampling the shared edge (x = z = 0) on each wall
  auto edgeTexels = [&](uint32_t c) {
    std::vector<std::pair<Vec3, RGB>> out;
    const Chart &C = map.atlas.charts[c];
    for (int j = 0; j < C.height; ++j)
      for (int i = 0; i < C.width; ++i) {
        const TexelSample &t = map.sample(c, i, j);
        if (t.patch != kInvalidId && std::abs(t.p.x) + std::abs(t.p.z) < 1e-2 * o.texelSize)
          out.push_back({t.p, map.pages[size_t(C.page)].pixel(map.pixelX(c, i), map.pixelY(c, j))});
      }
    return out;
  };
  auto ea = edgeTexels(a), eb = edgeTexels(b);
  CHECK(ea.size() == 20);
  CHECK(eb.size() == 20);
  double worst = 0.0;
  for (const auto &[p, value] : ea) {
    const std::pair<Vec3, RGB> *best = nullptr;
    for (const auto &q : eb)
      if (!best || glm::length(q.first - p) < glm::length(best->first - p)) best = &q;
    REQUIRE(best);
    CHECK(glm::length(best->first - p) < 0.75 * o.texelSize);
    double la = luminance(value), lb = luminance(best->second);
    worst = std::max(worst, std::abs(la - lb) / std::max(la, lb));
  }
  INFO("worst relative difference across the seam " << worst);
  CHECK(worst < 0.05);
}

TEST_CASE("no texel behind a wall picks up light") {
  Solved s = solve(wallScene());
  for (BakeMode mode : {BakeMode::Smooth, BakeMode::Gather}) {
    BakeOptions o;
    o.texelSize = mode == BakeMode::Smooth ? 0.05 : 0.2;
    o.mode = mode;
    LightMap map = bakeLightMap(*s.solver, o);
    double litMax = 0.0, darkMax = 0.0, darkLookup = 0.0;
    size_t dark = 0;
    for (uint32_t c = 0; c < map.atlas.charts.size(); ++c) {
      const Chart &C = map.atlas.charts[c];
      if (C.normal.y < 0.999) continue;
      for (int j = 0; j < C.height; ++j)
        for (int i = 0; i < C.width; ++i) {
          const TexelSample &t = map.sample(c, i, j);
          if (t.patch == kInvalidId) continue;
          double l = luminance(map.pages[size_t(C.page)].pixel(map.pixelX(c, i), map.pixelY(c, j)));
          Vec3 centre = C.to3D(map.atlas.texelCenter(c, i, j));
          if (centre.x < 0.0) {
            ++dark;
            darkMax = std::max(darkMax, l);
            CHECK(t.p.x < 0.0);
          } else {
            litMax = std::max(litMax, l);
          }
        }
    }
    // Bilinear lookups just behind the wall's foot see no light either
    const uint32_t floorPatch = [&] {
      for (uint32_t p = 0; p < s.scene->patches.size(); ++p)
        if (s.scene->patches[p].normal.y > 0.999 && s.scene->patches[p].vertices[0].x < 0.0 &&
            s.scene->patches[p].vertices[1].x < 0.0)
          return p;
      return kInvalidId;
    }();
    REQUIRE(floorPatch != kInvalidId);
    for (double z = -0.95; z < 1.0; z += 0.1)
      for (double x : {-1e-3, -0.25 * o.texelSize, -0.5 * o.texelSize, -o.texelSize})
        darkLookup =
            std::max(darkLookup, luminance(sampleLightMap(map, floorPatch, Vec3(x, 0.0, z))));
    INFO("mode " << std::string(bakeModeName(mode)) << ": lit max " << litMax << ", dark max "
                 << darkMax << ", lookups behind the wall " << darkLookup);
    CHECK(dark > 0);
    CHECK(litMax > 0.0);
    CHECK(darkMax <= 1e-6 * litMax);
    CHECK(darkLookup <= 1e-6 * litMax);
  }
}

TEST_CASE("floor texels at a box's foot take the visible floor's value") {
  Solved s = solve(boxScene());
  BakeOptions o;
  o.texelSize = 0.05;
  LightMap map = bakeLightMap(*s.solver, o);
  // The floor chart around the box (the one with the most patches)
  uint32_t c = kInvalidId;
  for (uint32_t k = 0; k < map.atlas.charts.size(); ++k)
    if (map.atlas.charts[k].normal.y > 0.999 &&
        (c == kInvalidId ||
         map.atlas.charts[k].patches.size() > map.atlas.charts[c].patches.size()))
      c = k;
  REQUIRE(c != kInvalidId);
  const Chart &C = map.atlas.charts[c];
  REQUIRE(C.patches.size() >= 4);
  double minLit = std::numeric_limits<double>::infinity();
  size_t covered = 0;
  for (int j = 0; j < C.height; ++j)
    for (int i = 0; i < C.width; ++i) {
      const TexelSample &t = map.sample(c, i, j);
      if (t.patch == kInvalidId) continue;
      ++covered;
      minLit = std::min(
          minLit, luminance(map.pages[size_t(C.page)].pixel(map.pixelX(c, i), map.pixelY(c, j))));
    }
  CHECK(covered > 1000);
  // Every sampled floor point sees part of the light: none is black, not even at the box's foot
  CHECK(minLit > 0.0);
}

TEST_CASE("bake output: EXR and PNG pages, manifest, glTF re-read by assimp with both UV sets") {
  Solved s = solve(quadScene());
  BakeOptions o;
  o.texelSize = 0.1;
  LightMap map = bakeLightMap(*s.solver, o);
  LightMap again = bakeLightMap(*s.solver, o);
  REQUIRE(map.pages.size() == again.pages.size());
  for (size_t p = 0; p < map.pages.size(); ++p) CHECK(map.pages[p].rgb == again.pages[p].rgb);

  const std::string dir = (test::tempDir() / "bake-out").string();
  std::vector<std::string> files = writeLightMap(map, *s.solver, dir);
  for (const std::string &f : files) CHECK(std::filesystem::file_size(f) > 0);
  CHECK(std::filesystem::exists(dir + "/page_0.exr"));
  CHECK(std::filesystem::exists(dir + "/page_0.png"));

  nlohmann::json manifest = nlohmann::json::parse(std::ifstream(dir + "/manifest.json"));
  CHECK(manifest["quantity"] == "irradiance");
  CHECK(manifest["texel_size"] == 0.1);
  REQUIRE(manifest["patches"].size() == s.scene->patches.size());
  for (const auto &p : manifest["patches"]) {
    CHECK(p["uv"]["u0"].get<double>() >= 0.0);
    CHECK(p["uv"]["u1"].get<double>() <= 1.0);
    CHECK(p["uv"]["v0"].get<double>() >= 0.0);
    CHECK(p["uv"]["v1"].get<double>() <= 1.0);
  }

  Assimp::Importer importer;
  const aiScene *scene = importer.ReadFile(dir + "/scene.gltf", 0);
  INFO(importer.GetErrorString());
  REQUIRE(scene != nullptr);
  REQUIRE((scene->mFlags & AI_SCENE_FLAGS_INCOMPLETE) == 0);
  CHECK(scene->mNumMeshes == s.scene->patches.size());
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh *mesh = scene->mMeshes[m];
    REQUIRE(mesh->HasTextureCoords(0));
    REQUIRE(mesh->HasTextureCoords(1));
    for (unsigned v = 0; v < mesh->mNumVertices; ++v) {
      const aiVector3D &uv = mesh->mTextureCoords[1][v];
      // assimp flips v on import (1 - v)
      CHECK(uv.x >= 0.0f);
      CHECK(uv.x <= 1.0f);
      CHECK(uv.y >= 0.0f);
      CHECK(uv.y <= 1.0f);
    }
  }
}

TEST_CASE("bilinear light-map lookups match the smooth solution at visible points") {
  Solved s = solve(test::sourceDir() + "/scenes/cornell-box/cornell-box.json");
  REQUIRE(s.scene->findCamera("") != nullptr);
  PinholeCamera camera(*s.scene->findCamera(""), 64, 64);
  SmoothRadiosity smooth(*s.solver);
  for (BakeQuantity quantity : {BakeQuantity::Irradiance, BakeQuantity::Radiosity}) {
    BakeOptions o;
    o.texelSize = 5.0;
    o.quantity = quantity;
    LightMap map = bakeLightMap(*s.solver, o);
    double sum = 0.0;
    size_t n = 0, far = 0;
    for (int y = 0; y < camera.height(); ++y)
      for (int x = 0; x < camera.width(); ++x) {
        Ray ray = camera.generateRay(x + 0.5, y + 0.5);
        RayHit hit = s.solver->visibility().intersect(ray.origin, ray.dir);
        if (!hit.hit || !hit.frontFace ||
            s.scene->materialOf(s.scene->patches[hit.patch]).isEmitter())
          continue;
        SmoothRadiosity::Value v =
            smooth.lookup(hit.patch, s.scene->patches[hit.patch].to2D(hit.point));
        double want = luminance(quantity == BakeQuantity::Irradiance ? v.irradiance : v.radiosity);
        double got = luminance(sampleLightMap(map, hit.patch, hit.point));
        double rel = std::abs(got - want) / std::max(want, 1e-12);
        sum += rel, ++n, far += rel > 0.1;
      }
    INFO(std::string(bakeQuantityName(quantity))
         << ": mean relative difference " << sum / double(n) << ", " << far << " of " << n
         << " points beyond 10%");
    CHECK(n > 2000);
    CHECK(sum / double(n) < 0.02);
    CHECK(double(far) < 0.02 * double(n));
  }
  // The view through the camera shows those lookups: its mean is that of the smooth render
  // within the antialiasing differences at the light's edges
  RenderOptions ro;
  ro.mode = RenderMode::Smooth;
  ro.spp = 4;
  ro.progress = false;
  BakeOptions o;
  o.texelSize = 5.0;
  Image view = renderLightMapView(bakeLightMap(*s.solver, o), *s.solver, camera, 4);
  Image reference = Renderer(*s.solver, ro).render(camera);
  CHECK(std::abs(luminance(view.mean()) / luminance(reference.mean()) - 1.0) < 0.1);
}
