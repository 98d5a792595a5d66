#include <doctest/doctest.h>

#include "core/error.h"
#include "image/exr.h"
#include "image/image.h"
#include "image/png.h"
#include "render/camera.h"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

#include <Imath/half.h>

using namespace hrad;

namespace {

std::string tempPath(const std::string &name) {
  std::filesystem::path dir = std::filesystem::path(HRAD_BINARY_DIR) / "test_render_tmp";
  std::filesystem::create_directories(dir);
  return (dir / name).string();
}

// A deterministic test image with values spanning several decades, and two layers.
Image makeTestImage(int w, int h) {
  Image img(w, h);
  img.addLayer("irradiance", 3);
  img.addLayer("element", 1, /*alwaysFloat=*/true);
  Layer &irradiance = *img.findLayer("irradiance");
  Layer &element = *img.findLayer("element");
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      double v = std::pow(10.0, -3.0 + 5.0 * (x + w * y) / double(w * h));
      img.setPixel(x, y, RGB(v, 0.5 * v, 0.1 + x * 1e-3));
      for (int c = 0; c < 3; ++c) irradiance.at(x, y, w, c) = float(kPi * v * (c + 1));
      element.at(x, y, w, 0) = float(100000 + x + w * y);
    }
  return img;
}

const std::string kReferenceDir = "/work/shared/reference/cornell-box/";

Camera cornellCamera() {
  Camera cam;
  cam.name = "cornell";
  cam.eye = Vec3(278.0, 273.0, -800.0);
  cam.target = Vec3(278.0, 273.0, 0.0);
  cam.up = Vec3(0.0, 1.0, 0.0);
  cam.vfovDeg = 39.3076;
  cam.width = 256;
  cam.height = 256;
  return cam;
}

double angleDeg(const Vec3 &a, const Vec3 &b) {
  return std::acos(std::clamp(glm::dot(glm::normalize(a), glm::normalize(b)), -1.0, 1.0)) * 180.0 /
         kPi;
}

}  // namespace

TEST_CASE("image: accessors, layers and mean") {
  Image img(4, 2);
  CHECK(img.rgb.size() == 24);
  img.setPixel(3, 1, RGB(8.0, 4.0, 2.0));
  CHECK(img.pixel(3, 1) == RGB(8.0, 4.0, 2.0));
  CHECK(img.rgb[3 * 7] == 8.0f);  // row-major, top row first
  CHECK(img.mean() == RGB(1.0, 0.5, 0.25));
  Layer &depth = img.addLayer("depth", 1);
  depth.at(1, 0, img.width, 0) = 8.0f;
  CHECK(img.layerMean("depth", 0) == doctest::Approx(1.0));
  img.addLayer("depth", 2);
  CHECK(img.layers.size() == 1);
  CHECK(img.findLayer("depth")->channels == 2);
  CHECK(img.findLayer("normal") == nullptr);
  CHECK_THROWS_AS(img.layerMean("normal", 0), Error);
}

TEST_CASE("exr: float round trip with layers is bit-exact") {
  Image img = makeTestImage(37, 21);
  img.addLayer("normal", 3).data.assign(3 * img.pixelCount(), -0.25f);
  std::string path = tempPath("float.exr");
  writeEXR(path, img, false);
  Image back = readEXR(path);
  REQUIRE(back.width == img.width);
  REQUIRE(back.height == img.height);
  CHECK(std::memcmp(back.rgb.data(), img.rgb.data(), img.rgb.size() * sizeof(float)) == 0);
  REQUIRE(back.layers.size() == img.layers.size());
  for (const Layer &l : img.layers) {
    const Layer *b = back.findLayer(l.name);
    REQUIRE(b != nullptr);
    CHECK(b->channels == l.channels);
    CHECK(b->data == l.data);
  }
  CHECK(!std::filesystem::exists(path + ".tmp"));
}

TEST_CASE("exr: half round trip is within half precision, alwaysFloat layers exact") {
  Image img = makeTestImage(16, 9);
  std::string path = tempPath("half.exr");
  writeEXR(path, img, true);
  Image back = readEXR(path);
  REQUIRE(back.width == 16);
  REQUIRE(back.height == 9);
  for (size_t i = 0; i < img.rgb.size(); ++i) {
    CHECK(back.rgb[i] == float(Imath::half(img.rgb[i])));
    CHECK(std::abs(back.rgb[i] - img.rgb[i]) <= 1.0f / 1024.0f * std::abs(img.rgb[i]));
  }
  const Layer *irr = back.findLayer("irradiance");
  REQUIRE(irr != nullptr);
  for (size_t i = 0; i < irr->data.size(); ++i)
    CHECK(std::abs(irr->data[i] - img.layers[0].data[i]) <= 1e-3f * img.layers[0].data[i]);
  const Layer *element = back.findLayer("element");
  REQUIRE(element != nullptr);
  CHECK(element->data == img.findLayer("element")->data);
  CHECK(std::filesystem::file_size(path) <
        std::filesystem::file_size(tempPath("float.exr")) + img.pixelCount() * 100);
}

TEST_CASE("exr: reads the Cycles reference") {
  Image ref = readEXR(kReferenceDir + "cycles_256_box_16384spp.exr");
  CHECK(ref.width == 256);
  CHECK(ref.height == 256);
  RGB mean = ref.mean();
  CHECK(isFinite(mean));
  CHECK(mean.r > 0.0);
  CHECK(mean.g > 0.0);
  CHECK(mean.b > 0.0);
  // The light (Ke 17 12 4, top centre) is the brightest thing in view
  RGB light = ref.pixel(128, 34);
  CHECK(light.r == doctest::Approx(17.0).epsilon(0.05));
  CHECK(light.g == doctest::Approx(12.0).epsilon(0.05));
  CHECK(light.b == doctest::Approx(4.0).epsilon(0.05));
}

TEST_CASE("exr: missing and corrupt files throw hrad::Error naming the path") {
  std::string missing = tempPath("does_not_exist.exr");
  try {
    readEXR(missing);
    FAIL("no exception");
  } catch (const Error &e) {
    CHECK(e.loc().file == missing);
  }
  std::string corrupt = tempPath("corrupt.exr");
  {
    std::ofstream out(corrupt, std::ios::binary);
    out << "this is not an EXR file, just some bytes";
  }
  try {
    readEXR(corrupt);
    FAIL("no exception");
  } catch (const Error &e) {
    CHECK(e.loc().file == corrupt);
  }
  // Truncated: a valid header without all its pixels
  std::string full = tempPath("full.exr"), truncated = tempPath("truncated.exr");
  writeEXR(full, makeTestImage(64, 64), false);
  std::filesystem::copy_file(full, truncated, std::filesystem::copy_options::overwrite_existing);
  std::filesystem::resize_file(truncated, std::filesystem::file_size(full) / 2);
  CHECK_THROWS_AS(readEXR(truncated), Error);
  CHECK_THROWS_AS(writeEXR(tempPath("no_such_dir/x.exr"), makeTestImage(2, 2), false), Error);
}

TEST_CASE("png: sRGB transfer at known points") {
  CHECK(linearToSRGB8(0.0) == 0);
  CHECK(linearToSRGB8(1.0) == 255);
  CHECK(linearToSRGB8(2.0) == 255);
  CHECK(linearToSRGB8(-1.0) == 0);
  CHECK(linearToSRGB8(std::nan("")) == 0);
  CHECK(linearToSRGB8(INFINITY) == 255);
  // Both pieces agree at the boundary (continuity), and known values
  CHECK(srgbEncode(0.0031308) == doctest::Approx(12.92 * 0.0031308).epsilon(1e-12));
  CHECK(1.055 * std::pow(0.0031308, 1.0 / 2.4) - 0.055 ==
        doctest::Approx(12.92 * 0.0031308).epsilon(1e-4));
  CHECK(srgbEncode(0.001) == doctest::Approx(0.01292));
  CHECK(srgbEncode(0.18) == doctest::Approx(0.46135).epsilon(1e-4));
  CHECK(linearToSRGB8(0.18) == 118);
  CHECK(linearToSRGB8(0.5) == 188);
  for (int k = 0; k <= 255; ++k) {
    CHECK(linearToSRGB8(srgbDecode(k / 255.0)) == k);
    CHECK(srgbEncode(srgbDecode(k / 255.0)) == doctest::Approx(k / 255.0).epsilon(1e-12));
  }
  // Monotonic
  for (int i = 0; i < 1000; ++i) CHECK(srgbEncode(i / 1000.0) < srgbEncode((i + 1) / 1000.0));
}

TEST_CASE("png: exposure +1 EV doubles linear values; auto exposure maps log-average to key") {
  Image img = makeTestImage(8, 8);
  ToneMap plus;
  plus.exposureEV = 1.0;
  CHECK(exposureScale(img, plus) == 2.0);
  Image doubled = img;
  for (float &v : doubled.rgb) v *= 2.0f;
  CHECK(toneMapToSRGB8(img, plus) == toneMapToSRGB8(doubled, ToneMap{}));

  ToneMap autoTm;
  autoTm.autoExposure = true;
  double scale = exposureScale(img, autoTm);
  double sumLog = 0.0;
  for (int y = 0; y < 8; ++y)
    for (int x = 0; x < 8; ++x) sumLog += std::log(scale * luminance(img.pixel(x, y)));
  CHECK(std::exp(sumLog / 64.0) == doctest::Approx(0.18));
  // Scale invariance: auto exposure of a 10x brighter image gives the same bytes
  Image bright = img;
  for (float &v : bright.rgb) v *= 16.0f;
  CHECK(toneMapToSRGB8(bright, autoTm) == toneMapToSRGB8(img, autoTm));
  CHECK(exposureScale(Image(3, 3), autoTm) == 1.0);
}

TEST_CASE("png: write and read back reproduces the bytes") {
  Image img = makeTestImage(33, 17);
  std::string path = tempPath("round.png");
  ToneMap tm;
  tm.exposureEV = -2.0;
  writePNG(path, img, tm);
  Image back = readPNG(path);
  REQUIRE(back.width == 33);
  REQUIRE(back.height == 17);
  CHECK(toneMapToSRGB8(back, ToneMap{}) == toneMapToSRGB8(img, tm));
  // Writing is deterministic
  std::string again = tempPath("round2.png");
  writePNG(again, img, tm);
  std::ifstream a(path, std::ios::binary), b(again, std::ios::binary);
  std::string sa((std::istreambuf_iterator<char>(a)), {}),
      sb((std::istreambuf_iterator<char>(b)), {});
  CHECK(sa == sb);
  CHECK_THROWS_AS(readPNG(tempPath("missing.png")), Error);
  CHECK_THROWS_AS(readPNG(kReferenceDir + "cornell_box.obj"), Error);
  CHECK_THROWS_AS(writePNG(path, Image(), ToneMap{}), Error);
}

TEST_CASE("png: the Cycles EXR tone-mapped at 0 EV matches the reference PNG") {
  Image exr = readEXR(kReferenceDir + "cycles_256_box_16384spp.exr");
  Image png = readPNG(kReferenceDir + "cycles_256_box_16384spp.png");
  std::vector<uint8_t> ours = toneMapToSRGB8(exr, ToneMap{}),
                       theirs = toneMapToSRGB8(png, ToneMap{});
  REQUIRE(ours.size() == theirs.size());
  int maxDiff = 0;
  for (size_t i = 0; i < ours.size(); ++i)
    maxDiff = std::max(maxDiff, std::abs(ours[i] - theirs[i]));
  CHECK(maxDiff <= 1);
}

TEST_CASE("png: the reference PNG has the red wall on the left") {
  Image ref = readPNG(kReferenceDir + "cycles_256_box_16384spp.png");
  REQUIRE(ref.width == 256);
  RGB left = ref.pixel(20, 128), right = ref.pixel(235, 128);
  CHECK(left.r > 2.0 * left.g);
  CHECK(right.g > 2.0 * right.r);
}

TEST_CASE("falseColor: a ramp is monotonic in the colormap, with a legend") {
  const int w = 200, h = 40;
  for (bool logScale : {false, true}) {
    std::vector<float> values(w * h);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        values[y * w + x] = logScale ? float(std::pow(10.0, -2.0 + 4.0 * x / (w - 1))) : float(x);
    double lo = logScale ? 0.01 : 0.0, hi = logScale ? 100.0 : w - 1.0;
    Image img = falseColor(values, w, h, lo, hi, logScale, "irradiance W/m^2");
    CHECK(img.width > w);
    CHECK(img.height >= h);
    double previous = -1.0;
    for (int x = 0; x < w; ++x) {
      RGB c = img.pixel(x, h / 2);
      RGB srgb(srgbEncode(c.r), srgbEncode(c.g), srgbEncode(c.b));
      double t = viridisInverse(srgb);
      CHECK(t >= previous - 1e-6);
      CHECK(t == doctest::Approx(double(x) / (w - 1)).epsilon(1e-3).scale(1.0));
      previous = t;
    }
    // Lightness increases along viridis
    for (int i = 0; i < 100; ++i)
      CHECK(luminance(viridis(i / 100.0)) < luminance(viridis((i + 1) / 100.0)));
    // The legend contains text (white pixels) and the bar (the top colour near the top)
    int white = 0;
    for (int y = 0; y < img.height; ++y)
      for (int x = w; x < img.width; ++x) white += img.pixel(x, y) == RGB(1.0) ? 1 : 0;
    CHECK(white > 50);
  }
  // Automatic range, NaN is black, log scale rejects a non-positive lower bound
  std::vector<float> v = {1.0f, 2.0f, NAN, 4.0f};
  Image img = falseColor(v, 2, 2, 0.0, 0.0, false, "links");
  CHECK(img.pixel(0, 1) == RGB(0.0));
  CHECK(viridisInverse(RGB(srgbEncode(img.pixel(0, 0).r), srgbEncode(img.pixel(0, 0).g),
                           srgbEncode(img.pixel(0, 0).b))) == doctest::Approx(0.0).scale(1.0));
  CHECK_THROWS_AS(falseColor(v, 2, 2, 0.0, 10.0, true, "lux"), Error);
  writePNG(tempPath("falsecolor.png"), falseColor(v, 2, 2, 1.0, 4.0, true, "W/m^2"), ToneMap{});
}

TEST_CASE("camera: Cornell camera centre ray, fov and handedness") {
  PinholeCamera cam(cornellCamera());
  CHECK(cam.width() == 256);
  Ray centre = cam.generateRay(128.0, 128.0);
  CHECK(centre.origin == Vec3(278.0, 273.0, -800.0));
  CHECK(centre.dir == Vec3(0.0, 0.0, 1.0));
  // Top edge centre makes vfov/2 with the axis; left/right edges the horizontal half-fov
  CHECK(angleDeg(cam.generateRay(128.0, 0.0).dir, centre.dir) == doctest::Approx(39.3076 / 2));
  CHECK(angleDeg(cam.generateRay(128.0, 256.0).dir, centre.dir) == doctest::Approx(39.3076 / 2));
  CHECK(angleDeg(cam.generateRay(0.0, 128.0).dir, centre.dir) == doctest::Approx(39.3076 / 2));
  CHECK(cam.generateRay(128.0, 0.0).dir.y > 0.0);  // y down in raster space
  // +x (the red wall at x = 556) is on the image left
  CHECK(cam.generateRay(0.5, 128.0).dir.x > 0.0);
  auto redWall = cam.project(Vec3(556.0, 273.0, 280.0));
  REQUIRE(redWall);
  CHECK(redWall->x < 128.0);
  CHECK(cam.right() == Vec3(-1.0, 0.0, 0.0));
  // Project inverts generateRay
  for (double px : {0.5, 17.25, 200.0})
    for (double py : {3.0, 128.0, 255.5}) {
      Ray r = cam.generateRay(px, py);
      auto raster = cam.project(r.origin + 1234.0 * r.dir);
      REQUIRE(raster);
      CHECK(raster->x == doctest::Approx(px));
      CHECK(raster->y == doctest::Approx(py));
    }
  CHECK(!cam.project(Vec3(278.0, 273.0, -900.0)));
  // Non-square: the horizontal fov widens with the aspect ratio
  PinholeCamera wide(cornellCamera(), 512, 256);
  double halfH = std::atan(2.0 * std::tan(39.3076 / 2 * kPi / 180.0)) * 180.0 / kPi;
  CHECK(angleDeg(wide.generateRay(0.0, 128.0).dir, Vec3(0, 0, 1)) == doctest::Approx(halfH));
}

TEST_CASE("camera: invalid parameters throw at the camera's location") {
  Camera bad = cornellCamera();
  bad.loc = FileLoc{"scene.json", 7};
  bad.target = bad.eye;
  CHECK_THROWS_AS(PinholeCamera{bad}, Error);
  bad = cornellCamera();
  bad.loc = FileLoc{"scene.json", 7};
  bad.up = Vec3(0.0, 0.0, 2.0);
  try {
    PinholeCamera c(bad);
    FAIL("no exception");
  } catch (const Error &e) {
    CHECK(e.loc().line == 7);
  }
  bad = cornellCamera();
  bad.vfovDeg = 180.0;
  CHECK_THROWS_AS(PinholeCamera{bad}, Error);
  bad = cornellCamera();
  bad.width = 0;
  CHECK_THROWS_AS(PinholeCamera{bad}, Error);
  CHECK_NOTHROW(PinholeCamera(bad, 64, 64));
}

TEST_CASE("camera: frameBounds sees the whole bounding box") {
  Bounds3 box;
  box.extend(Vec3(0.0, 0.0, 0.0));
  box.extend(Vec3(556.0, 548.8, 559.2));
  for (double aspect : {1.0, 16.0 / 9.0, 0.5}) {
    Camera params = frameBounds(box, aspect);
    CHECK(params.target == box.center());
    int h = 100, w = int(std::lround(100 * aspect));
    PinholeCamera cam(params, w, h);
    for (int i = 0; i < 8; ++i) {
      Vec3 corner((i & 1) ? box.hi.x : box.lo.x, (i & 2) ? box.hi.y : box.lo.y,
                  (i & 4) ? box.hi.z : box.lo.z);
      auto p = cam.project(corner);
      REQUIRE(p);
      CHECK(p->x >= 0.0);
      CHECK(p->x <= w);
      CHECK(p->y >= 0.0);
      CHECK(p->y <= h);
    }
    // Tight: the sphere touches the narrower fov, so the box is not tiny in the frame
    double span = glm::length(*cam.project(box.lo) - *cam.project(box.hi));
    CHECK(span > 0.3 * std::min(w, h));
  }
  Camera fallback = frameBounds(Bounds3{}, 1.0);
  CHECK_NOTHROW(PinholeCamera(fallback, 16, 16));
}

// ---- Renderer ----

#include "radiosity/formfactor.h"
#include "render/render.h"
#include "scene/scene.h"
#include "test_util.h"

#include <tbb/global_control.h>

namespace {

// A closed unit box whose six inward faces all have reflectance rho and emitted radiance Ke.
std::string furnaceBox(double rho, double Ke) {
  test::ObjBuilder b;
  b.material("wall", glm::dvec3(rho), glm::dvec3(Ke));
  test::addClosedBox(b, "wall", 1.0, 1);
  return b.write("render_furnace");
}

// A 10 x 10 floor (y = 0, facing up) under an a x b light (Ke 1, black) at height c centred
// over the floor centre (5, 0, 5), facing down.
std::string floorUnderLight(double rho, double a, double bLen, double c) {
  test::ObjBuilder b;
  b.material("floor", glm::dvec3(rho));
  b.material("light", glm::dvec3(0.0), glm::dvec3(1.0));
  b.rect("floor", glm::dvec3(0, 0, 0), glm::dvec3(0, 0, 10), glm::dvec3(10, 0, 0));
  b.rect("light", glm::dvec3(5 - a / 2, c, 5 - bLen / 2), glm::dvec3(a, 0, 0),
         glm::dvec3(0, 0, bLen));
  return b.write("render_floor");
}

// A closed 1 x 1 x 1 white box with a light below its ceiling (a small Cornell-like room).
std::string litRoom() {
  test::ObjBuilder b;
  b.material("white", glm::dvec3(0.6));
  b.material("light", glm::dvec3(0.0), glm::dvec3(5.0));
  test::addClosedBox(b, "white", 1.0, 2);
  b.rect("light", glm::dvec3(0.4, 0.999, 0.4), glm::dvec3(0.2, 0, 0), glm::dvec3(0, 0, 0.2));
  return b.write("render_room");
}

Camera insideCamera() {
  Camera cam;
  cam.eye = Vec3(0.5, 0.45, 0.1);
  cam.target = Vec3(0.5, 0.5, 1.0);
  cam.vfovDeg = 80.0;
  return cam;
}

Image renderWith(const Solver &solver, RenderMode mode, const Camera &cam, int w, int h,
                 int spp = 0) {
  RenderOptions o;
  o.mode = mode;
  o.spp = spp;
  o.progress = false;
  return Renderer(solver, o).render(PinholeCamera(cam, w, h));
}

}  // namespace

TEST_CASE("camera: frameScene looks into a closed room from inside, at an open box from outside") {
  // Closed: every face looks inwards, so from outside only back faces (black) would show
  test::ObjBuilder b;
  b.material("white", glm::dvec3(0.6), glm::dvec3(1.0));
  test::addClosedBox(b, "white", 2.0, 2);
  Scene closed = loadScene(b.write("camera_closed_room"));
  Visibility closedVis(closed);
  const Camera inside = frameScene(closedVis, closed.bounds, 4.0 / 3.0);
  CHECK(inside.name == "auto");
  for (int k = 0; k < 3; ++k) {
    CHECK(inside.eye[k] > closed.bounds.lo[k]);
    CHECK(inside.eye[k] < closed.bounds.hi[k]);
  }
  PinholeCamera cam(inside, 40, 30);
  int front = 0;
  for (int j = 0; j < 30; ++j)
    for (int i = 0; i < 40; ++i) {
      const Ray ray = cam.generateRay(i + 0.5, j + 0.5);
      const RayHit hit = closedVis.intersect(ray.origin, ray.dir);
      front += hit.hit && hit.frontFace;
    }
  CHECK(front == 40 * 30);
  // Open on one side: seen from outside through the opening. The bundled Cornell box opens
  // towards -z, away from frameBounds' view; McGuire's towards +z, which that view keeps.
  Scene open = loadScene(test::sourceDir() + "/scenes/cornell-box/cornell_box.obj");
  Visibility openVis(open);
  const Camera opening = frameScene(openVis, open.bounds, 1.0);
  CHECK(opening.eye.z < open.bounds.lo.z);
  CHECK(opening.target == open.bounds.center());
  const std::string mcguire =
      test::sourceDir() + "/../shared/scenes-wild/cornell-box-mcguire/CornellBox-Original.obj";
  if (std::filesystem::exists(mcguire)) {
    Scene other = loadScene(mcguire);
    Visibility otherVis(other);
    const Camera kept = frameScene(otherVis, other.bounds, 1.0);
    CHECK(kept.eye == frameBounds(other.bounds, 1.0).eye);
  }
}

TEST_CASE("render: closed furnace box shows Ke / (1 - rho) everywhere, in all modes") {
  const double rho = 0.5, Ke = 1.0;
  Scene scene = loadScene(furnaceBox(rho, Ke));
  Solver solver(scene, SolverOptions{});
  solver.solve();
  for (RenderMode mode : {RenderMode::Flat, RenderMode::Smooth, RenderMode::Gather}) {
    std::string name = renderModeName(mode);
    CAPTURE(name);
    Image img = renderWith(solver, mode, insideCamera(), 32, 32);
    for (size_t i = 0; i < img.rgb.size(); ++i) {
      CAPTURE(i / 3);
      CHECK(img.rgb[i] == doctest::Approx(Ke / (1.0 - rho)).epsilon(0.01));
    }
  }
}

TEST_CASE("render: gather radiance on a floor under a light is rho E F / pi (closed form)") {
  const double rho = 0.5, a = 2.0, bLen = 1.0, c = 1.0;
  Scene scene = loadScene(floorUnderLight(rho, a, bLen, c));
  Solver solver(scene, SolverOptions{});
  solver.solve();
  Camera cam;
  cam.eye = Vec3(8.0, 0.5, 5.0);
  cam.target = Vec3(5.0, 0.0, 5.0);
  cam.vfovDeg = 20.0;
  Image img = renderWith(solver, RenderMode::Gather, cam, 32, 32);
  // The 4 central pixels' footprint is centred on the optical axis, which hits (5, 0, 5)
  RGB centre =
      0.25 * (img.pixel(15, 15) + img.pixel(16, 15) + img.pixel(15, 16) + img.pixel(16, 16));
  double F = 4.0 * closedform::pointToRectangleCorner(a / 2, bLen / 2, c);
  double expected = rho * (kPi * 1.0) * F / kPi;
  CHECK(centre.r == doctest::Approx(expected).epsilon(0.005));
  CHECK(centre.g == doctest::Approx(expected).epsilon(0.005));
}

TEST_CASE("render: gather mode sees an emitter through thin glass at the pane's pass-through") {
  // The floor under the light with a black pane of transmittance 0.6 between them (y = 0.75,
  // above the camera): the emitter's direct light at the hits passes 0.6 of it, as the links do
  const double rho = 0.5, a = 2.0, bLen = 1.0, c = 1.0;
  {
    test::ObjBuilder b;
    b.material("floor", glm::dvec3(rho));
    b.material("light", glm::dvec3(0.0), glm::dvec3(1.0));
    b.material("pane", glm::dvec3(0.0));
    b.rect("floor", glm::dvec3(0, 0, 0), glm::dvec3(0, 0, 10), glm::dvec3(10, 0, 0));
    b.rect("light", glm::dvec3(5 - a / 2, c, 5 - bLen / 2), glm::dvec3(a, 0, 0),
           glm::dvec3(0, 0, bLen));
    b.rect("pane", glm::dvec3(0, 0.75, 0), glm::dvec3(0, 0, 10), glm::dvec3(10, 0, 0));
    b.write("render_floor_glass");
  }
  Scene scene = loadScene(test::writeFile("render_floor_glass.json", R"({"hrad_scene": 1,
    "geometry": [{"file": "render_floor_glass.obj"}],
    "materials": {"pane": {"transmittance": 0.6}}})"));
  Solver solver(scene, SolverOptions{});
  solver.solve();
  Camera cam;
  cam.eye = Vec3(8.0, 0.5, 5.0);
  cam.target = Vec3(5.0, 0.0, 5.0);
  cam.vfovDeg = 20.0;
  Image img = renderWith(solver, RenderMode::Gather, cam, 32, 32);
  RGB centre =
      0.25 * (img.pixel(15, 15) + img.pixel(16, 15) + img.pixel(15, 16) + img.pixel(16, 16));
  double F = 4.0 * closedform::pointToRectangleCorner(a / 2, bLen / 2, c);
  double expected = 0.6 * rho * (kPi * 1.0) * F / kPi;
  CHECK(test::relDiff(centre.r, expected) < 0.01);
  CHECK(test::relDiff(centre.b, expected) < 0.01);
  // and 0.6 of the same pixels without the pane (the direct light at the hits does not depend
  // on the mesh; the black pane adds no indirect light)
  Scene open = loadScene(floorUnderLight(rho, a, bLen, c));
  Solver openSolver(open, SolverOptions{});
  openSolver.solve();
  Image openImg = renderWith(openSolver, RenderMode::Gather, cam, 32, 32);
  RGB openCentre = 0.25 * (openImg.pixel(15, 15) + openImg.pixel(16, 15) + openImg.pixel(15, 16) +
                           openImg.pixel(16, 16));
  CHECK(test::relDiff(centre.g, 0.6 * openCentre.g) < 1e-6);  // (float pixels)
}

TEST_CASE("render: smooth radiosity is continuous across leaf edges inside a patch") {
  Scene scene = loadScene(floorUnderLight(0.5, 2.0, 1.0, 1.0));
  Solver solver(scene, SolverOptions{});
  solver.solve();
  SmoothRadiosity smooth(solver);
  const Hierarchy &h = solver.hierarchy();
  std::vector<uint32_t> leaves;
  h.leavesOf(0, leaves);  // the floor
  REQUIRE(leaves.size() > 16);
  const double step = 1e-9;
  int checked = 0, flatJumps = 0;
  for (uint32_t id : leaves) {
    const Bounds2 &cell = h[id].cell;
    Vec2 q(cell.hi.x, 0.5 * (cell.lo.y + cell.hi.y));
    if (q.x >= scene.patches[0].bounds2.hi.x - 1e-6) continue;
    uint32_t other = h.findLeaf(0, q + Vec2(step, 0.0));
    if (other == id || h.findLeaf(0, q - Vec2(step, 0.0)) != id) continue;
    RGB left = smooth.lookup(0, q - Vec2(step, 0.0)).radiosity;
    RGB right = smooth.lookup(0, q + Vec2(step, 0.0)).radiosity;
    CHECK(left.r == doctest::Approx(right.r).epsilon(1e-6));
    CHECK(left.b == doctest::Approx(right.b).epsilon(1e-6));
    flatJumps += std::abs(solver.radiosity(id).r - solver.radiosity(other).r) > 1e-4 * left.r;
    ++checked;
  }
  CHECK(checked > 8);
  CHECK(flatJumps > 4);  // the flat field does jump there: the check above means something
}

TEST_CASE("render: smooth radiosity blends across the shared edges of a tessellated floor") {
  // The 10 x 10 floor as 2 x 2 quads (patches 0-3: x < 5 first), the light over the left half
  test::ObjBuilder b;
  b.material("floor", glm::dvec3(0.5));
  b.material("light", glm::dvec3(0.0), glm::dvec3(1.0));
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j)
      b.rect("floor", glm::dvec3(5 * i, 0, 5 * j), glm::dvec3(0, 0, 5), glm::dvec3(5, 0, 0));
  b.rect("light", glm::dvec3(3, 1, 4.5), glm::dvec3(2, 0, 0), glm::dvec3(0, 0, 1));
  Scene scene = loadScene(b.write("render_tessellated_floor"));
  SolverOptions o;
  o.eps = 2e-4;
  Solver solver(scene, o);
  solver.solve();
  SmoothRadiosity smooth(solver);
  const Hierarchy &h = solver.hierarchy();
  auto at = [&](uint32_t patch, const Vec3 &x) {
    return smooth.lookup(patch, scene.patches[patch].to2D(x)).radiosity.r;
  };
  auto flat = [&](uint32_t patch, const Vec3 &x) {
    return solver.radiosity(h.findLeaf(patch, scene.patches[patch].to2D(x))).r;
  };
  // Across x = 5 (patch 0 | patch 2 and 1 | 3) and z = 5 (0 | 1 and 2 | 3)
  const double d = 1e-7;
  double worstSmooth = 0.0, worstFlat = 0.0;
  for (int k = 1; k < 40; ++k) {
    const double t = 10.0 * k / 40.0;
    if (std::abs(t - 5.0) < 1e-9) continue;
    const uint32_t lo = t < 5.0 ? 0 : 1;
    const Vec3 left(5.0 - d, 0.0, t), right(5.0 + d, 0.0, t);
    worstSmooth = std::max(worstSmooth, test::relDiff(at(lo, left), at(lo + 2, right)));
    worstFlat = std::max(worstFlat, test::relDiff(flat(lo, left), flat(lo + 2, right)));
    const uint32_t a = t < 5.0 ? 0 : 2;
    const Vec3 below(t, 0.0, 5.0 - d), above(t, 0.0, 5.0 + d);
    worstSmooth = std::max(worstSmooth, test::relDiff(at(a, below), at(a + 1, above)));
  }
  MESSAGE("largest jump across patch edges: smooth " << worstSmooth << ", flat " << worstFlat);
  CHECK(worstFlat > 0.02);    // the leaves differ across the edge...
  CHECK(worstSmooth < 1e-5);  // ...the smooth field does not jump there
}

TEST_CASE("render: smooth radiosity stays sharp under a wall standing on a shared edge") {
  // Two floor quads meeting at x = 5, a black wall standing on that edge, light on the left
  test::ObjBuilder b;
  b.material("floor", glm::dvec3(0.5));
  b.material("wall", glm::dvec3(0.0));
  b.material("light", glm::dvec3(0.0), glm::dvec3(1.0));
  b.rect("floor", glm::dvec3(0, 0, 0), glm::dvec3(0, 0, 10), glm::dvec3(5, 0, 0));
  b.rect("floor", glm::dvec3(5, 0, 0), glm::dvec3(0, 0, 10), glm::dvec3(5, 0, 0));
  b.rect("wall", glm::dvec3(5, 0, 0), glm::dvec3(0, 3, 0), glm::dvec3(0, 0, 10));  // faces -x
  b.rect("wall", glm::dvec3(5, 0, 0), glm::dvec3(0, 0, 10), glm::dvec3(0, 3, 0));  // faces +x
  b.rect("light", glm::dvec3(2, 2, 4.5), glm::dvec3(1, 0, 0), glm::dvec3(0, 0, 1));
  Scene scene = loadScene(b.write("render_wall_on_edge"));
  Solver solver(scene, SolverOptions{});
  solver.solve();
  SmoothRadiosity smooth(solver);
  for (double z : {2.5, 5.0, 7.5}) {
    CAPTURE(z);
    const Vec3 left(5.0 - 1e-7, 0.0, z), right(5.0 + 1e-7, 0.0, z);
    const double l = smooth.lookup(0, scene.patches[0].to2D(left)).radiosity.r;
    const double r = smooth.lookup(1, scene.patches[1].to2D(right)).radiosity.r;
    CHECK(l > 0.0);
    CHECK(r < 0.3 * l);  // the dark side's light does not mix with the lit side's
  }
}

TEST_CASE("render: EXR round trip of a render with layers is bit-exact") {
  Scene scene = loadScene(litRoom());
  Solver solver(scene, SolverOptions{});
  solver.solve();
  RenderOptions o;
  o.mode = RenderMode::Smooth;
  o.progress = false;
  o.irradianceLayer = o.elementLayer = o.depthLayer = o.normalLayer = true;
  Image img = Renderer(solver, o).render(PinholeCamera(insideCamera(), 24, 16));
  std::string path = tempPath("render_roundtrip.exr");
  writeEXR(path, img, false);
  Image back = readEXR(path);
  REQUIRE(back.width == 24);
  CHECK(back.rgb == img.rgb);
  for (const char *name : {"irradiance", "element", "depth", "normal"}) {
    REQUIRE(back.findLayer(name) != nullptr);
    CHECK(back.findLayer(name)->data == img.findLayer(name)->data);
  }
  CHECK(img.layerMean("depth", 0) > 0.5);
  CHECK(img.findLayer("element")->at(12, 8, 24, 0) >= 0.0f);
}

TEST_CASE("render: flat, smooth and gather agree on the mean radiance of a converged room") {
  Scene scene = loadScene(litRoom());
  Solver solver(scene, SolverOptions{});
  solver.solve();
  RGB flat = renderWith(solver, RenderMode::Flat, insideCamera(), 32, 32).mean();
  RGB smooth = renderWith(solver, RenderMode::Smooth, insideCamera(), 32, 32).mean();
  RGB gather = renderWith(solver, RenderMode::Gather, insideCamera(), 32, 32).mean();
  CHECK(smooth.g == doctest::Approx(flat.g).epsilon(0.03));
  CHECK(gather.g == doctest::Approx(flat.g).epsilon(0.03));
  CHECK(flat.g > 0.01);
}

TEST_CASE("render: identical across runs and across 1 and 2 threads") {
  Scene scene = loadScene(litRoom());
  Solver solver(scene, SolverOptions{});
  solver.solve();
  auto once = [&](int threads) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, size_t(threads));
    RenderOptions o;
    o.progress = false;
    o.irradianceLayer = true;
    Image img = Renderer(solver, o).render(PinholeCamera(insideCamera(), 40, 24));
    return std::make_pair(img.rgb, img.findLayer("irradiance")->data);
  };
  auto a = once(2), b = once(2), c = once(1);
  CHECK(a == b);
  CHECK(a == c);
}

TEST_CASE("render: penumbrae take more shadow rays, and only penumbrae") {
  // A black plate halfway between the light and the floor casts a shadow with wide penumbrae
  test::ObjBuilder b;
  b.material("floor", glm::dvec3(0.5));
  b.material("light", glm::dvec3(0.0), glm::dvec3(1.0));
  b.material("plate", glm::dvec3(0.0));
  b.rect("floor", glm::dvec3(0, 0, 0), glm::dvec3(0, 0, 10), glm::dvec3(10, 0, 0));
  b.rect("light", glm::dvec3(4, 1, 4.5), glm::dvec3(2, 0, 0), glm::dvec3(0, 0, 1));
  b.rect("plate", glm::dvec3(4.7, 0.5, 4.7), glm::dvec3(0, 0, 0.6), glm::dvec3(0.6, 0, 0));
  Scene scene = loadScene(b.write("render_penumbra"));
  Solver solver(scene, SolverOptions{});
  solver.solve();
  Camera cam;
  cam.eye = Vec3(5.0, 3.0, 3.0);
  cam.target = Vec3(5.0, 0.0, 5.0);
  cam.vfovDeg = 60.0;
  auto render = [&](int shadowRays, int penumbraRays, uint64_t &rays) {
    RenderOptions o;
    o.progress = false;
    o.shadowRays = shadowRays;
    o.penumbraRays = penumbraRays;
    RenderStats stats;
    Image img = Renderer(solver, o).render(PinholeCamera(cam, 48, 48), &stats);
    rays = stats.rays;
    return img;
  };
  uint64_t raysRef = 0, raysPlain = 0, raysAdaptive = 0, raysUniform = 0;
  // The gather rays are drawn alike in all four: the images differ by their direct light only
  const Image ref = render(1024, 0, raysRef);
  const Image plain = render(16, 0, raysPlain);
  const Image adaptive = render(16, 64, raysAdaptive);
  const Image uniform = render(64, 0, raysUniform);
  auto rms = [&](const Image &img) {
    double sum = 0.0;
    for (size_t i = 0; i < img.rgb.size(); ++i)
      sum += (img.rgb[i] - ref.rgb[i]) * (img.rgb[i] - ref.rgb[i]);
    return std::sqrt(sum / double(img.rgb.size()));
  };
  size_t same = 0, changed = 0;
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x < 48; ++x) (adaptive.pixel(x, y) == plain.pixel(x, y) ? same : changed)++;
  CAPTURE(same);
  CAPTURE(changed);
  CHECK(changed > 48u);   // the penumbrae
  CHECK(same > changed);  // lit and shadowed pixels keep their 16 rays, bit for bit
  CAPTURE(rms(plain));
  CAPTURE(rms(adaptive));
  CAPTURE(rms(uniform));
  CHECK(rms(adaptive) < 0.6 * rms(plain));
  CHECK(rms(adaptive) < 1.3 * rms(uniform));
  CHECK(raysAdaptive > raysPlain);
  CHECK(raysAdaptive - raysPlain < (raysUniform - raysPlain) / 2);
}

TEST_CASE("render: the indirect filter smooths pixels on creases as it does inside patches") {
  Scene scene = loadScene(litRoom());
  Solver solver(scene, SolverOptions{});
  solver.solve();
  // Looking into a corner: the creases between floor, walls and ceiling cross the image
  Camera cam;
  cam.eye = Vec3(0.8, 0.55, 0.8);
  cam.target = Vec3(0.1, 0.4, 0.1);
  cam.vfovDeg = 70.0;
  const PinholeCamera pin(cam, 64, 48);
  RenderOptions o;
  o.progress = false;
  o.elementLayer = true;
  const Image img = Renderer(solver, o).render(pin);
  o.gatherRays = 1024;
  o.filterRadius = 0;
  const Image ref = Renderer(solver, o).render(pin);
  // Pixels whose centre's patch differs from a neighbour's are on a crease
  const Layer &id = *img.findLayer("element");
  auto patchAt = [&](int x, int y) {
    const float leaf = id.at(x, y, pin.width(), 0);
    return leaf < 0.0f ? kInvalidId : solver.hierarchy()[uint32_t(leaf)].patch;
  };
  double creaseErr = 0.0, insideErr = 0.0;
  int crease = 0, inside = 0;
  for (int y = 1; y + 1 < pin.height(); ++y)
    for (int x = 1; x + 1 < pin.width(); ++x) {
      const uint32_t p = patchAt(x, y);
      const bool edge = patchAt(x - 1, y) != p || patchAt(x + 1, y) != p ||
                        patchAt(x, y - 1) != p || patchAt(x, y + 1) != p;
      const double d = img.pixel(x, y).g - ref.pixel(x, y).g;
      (edge ? creaseErr : insideErr) += d * d;
      ++(edge ? crease : inside);
    }
  REQUIRE(crease > 50);
  REQUIRE(inside > 1000);
  creaseErr = std::sqrt(creaseErr / crease), insideErr = std::sqrt(insideErr / inside);
  MESSAGE("RMS against 1024 gather rays: creases " << creaseErr << ", inside patches "
                                                   << insideErr);
  // Half of a crease pixel's window lies on the other patch, and the light changes fastest
  // there: 2.5 times the error inside patches (3.6 times when crease pixels kept their own)
  CHECK(creaseErr < 3.0 * insideErr);
}

TEST_CASE("render: back faces and misses are black; bad options throw") {
  Scene scene = loadScene(floorUnderLight(0.5, 2.0, 1.0, 1.0));
  Solver solver(scene, SolverOptions{});
  solver.solve();
  RenderOptions o;
  o.progress = false;
  Renderer r(solver, o);
  // From below the floor: its back face; looking sideways: nothing
  CHECK(r.trace(Ray{Vec3(5, -1, 5), Vec3(0, 1, 0)}).radiance == RGB(0.0));
  CHECK(r.trace(Ray{Vec3(5, -1, 5), Vec3(0, 1, 0)}).hit);
  CHECK(!r.trace(Ray{Vec3(5, 0.5, 5), Vec3(0, 0.2, 1)}).hit);
  // The light seen from below shows Ke (it does not reflect)
  CHECK(r.trace(Ray{Vec3(5, 0.5, 5), Vec3(0, 1, 0)}).radiance.r == doctest::Approx(1.0));
  o.spp = -1;
  CHECK_THROWS_AS(Renderer(solver, o), Error);
  o.spp = 0;
  o.penumbraRays = -1;
  CHECK_THROWS_AS(Renderer(solver, o), Error);
  CHECK_THROWS_AS(parseRenderMode("phong"), Error);
}
