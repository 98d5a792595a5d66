// The spatial indexes behind hrad check and contact splitting: every pair a brute-force search
// finds, the index finds too (and nothing else), on random soups of boxes and triangles.
#include "check/check.h"
#include "core/box_tree.h"
#include "mesh/intersect3d.h"

#include <doctest/doctest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <set>
#include <vector>

using namespace hrad;

namespace {

bool overlap(const Bounds3 &a, const Bounds3 &b) {
  if (a.empty() || b.empty()) return false;
  for (int k = 0; k < 3; ++k)
    if (a.lo[k] > b.hi[k] || b.lo[k] > a.hi[k]) return false;
  return true;
}

// Random boxes on a coarse grid, so that many touch exactly; some flat, some empty.
std::vector<Bounds3> randomBoxes(std::mt19937 &rng, size_t n) {
  std::uniform_int_distribution<int> cell(0, 20), size(0, 4);
  std::vector<Bounds3> boxes(n);
  for (size_t i = 0; i < n; ++i) {
    if (i % 17 == 0) continue;  // empty
    Vec3 lo(cell(rng), cell(rng), cell(rng));
    boxes[i].extend(0.1 * lo);
    boxes[i].extend(0.1 * (lo + Vec3(size(rng), size(rng), size(rng))));
  }
  return boxes;
}

// Triangles and quads of random size and place in the unit cube; every 5th face shares an edge
// or a vertex with the previous one, every 7th lies in the plane of the previous one.
std::vector<std::vector<Vec3>> randomSoup(std::mt19937 &rng, size_t n) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  auto point = [&]() { return Vec3(u(rng), u(rng), u(rng)); };
  std::vector<std::vector<Vec3>> faces;
  for (size_t f = 0; f < n; ++f) {
    Vec3 c = point();
    const double r = 0.05 + 0.25 * u(rng);
    std::vector<Vec3> face;
    if (f % 7 == 6 && !faces.empty()) {
      // Coplanar with the previous face, shifted within its plane
      const std::vector<Vec3> &prev = faces.back();
      Vec3 d1 = prev[1] - prev[0], d2 = prev[2] - prev[0];
      for (const Vec3 &p : prev) face.push_back(p + 0.3 * u(rng) * d1 + 0.3 * u(rng) * d2);
    } else {
      const size_t count = f % 3 == 0 ? 4 : 3;
      for (size_t k = 0; k < count; ++k) face.push_back(c + r * (point() - Vec3(0.5)));
      if (count == 4) {
        // A planar quad: the fourth corner completes a parallelogram
        face[3] = face[0] + (face[2] - face[1]);
        std::swap(face[2], face[3]);
        std::swap(face[1], face[2]);
      }
      if (f % 5 == 4 && !faces.empty()) {
        const std::vector<Vec3> &prev = faces.back();
        face[0] = prev[1];
        if (f % 2 == 0) face[1] = prev[0];
      }
    }
    faces.push_back(face);
  }
  return faces;
}

std::vector<mesh::FaceTriangle> trianglesOf(const std::vector<std::vector<Vec3>> &faces,
                                            const std::vector<uint32_t> &ids) {
  std::vector<mesh::FaceTriangle> tris;
  for (uint32_t f : ids) {
    auto t = mesh::triangulateFace(faces[f], f);
    tris.insert(tris.end(), t.begin(), t.end());
  }
  return tris;
}

std::set<std::pair<uint32_t, uint32_t>> crossingPairs(
    const std::vector<mesh::FaceCrossing> &crossings) {
  std::set<std::pair<uint32_t, uint32_t>> out;
  for (const auto &c : crossings) out.insert({c.a, c.b});
  return out;
}

}  // namespace

TEST_CASE("index: BoxTree of any size, and the same tree for any number of threads") {
  // Every size up to a few leaves' worth (the node count is computed before the build), and one
  // large enough for the subtrees built in parallel (16 k boxes and more)
  std::mt19937 rng(5);
  for (size_t n = 0; n <= 70; ++n) {
    CAPTURE(n);
    const std::vector<Bounds3> boxes = randomBoxes(rng, n);
    const BoxTree tree(boxes);
    std::vector<uint32_t> found;
    Bounds3 all;
    all.extend(Vec3(-1.0)), all.extend(Vec3(10.0));
    tree.query(all, [&](uint32_t i) { found.push_back(i); });
    std::sort(found.begin(), found.end());
    std::vector<uint32_t> expected;
    for (uint32_t i = 0; i < n; ++i)
      if (!boxes[i].empty()) expected.push_back(i);
    REQUIRE(found == expected);
  }
  const std::vector<Bounds3> boxes = randomBoxes(rng, 100000), queries = randomBoxes(rng, 200);
  auto walk = [&](const BoxTree &tree) {  // the answers in the order the tree gives them
    std::vector<uint32_t> order;
    for (const Bounds3 &q : queries) tree.query(q, [&](uint32_t i) { order.push_back(i); });
    return order;
  };
  std::vector<uint32_t> one, two;
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    one = walk(BoxTree(boxes));
  }
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 2);
    two = walk(BoxTree(boxes));
  }
  CHECK(one.size() > 10000);
  CHECK(one == two);
}

TEST_CASE("index: BoxTree finds exactly the overlapping boxes") {
  std::mt19937 rng(11);
  std::vector<Bounds3> boxes = randomBoxes(rng, 600), queries = randomBoxes(rng, 300);
  const BoxTree tree(boxes);
  size_t hits = 0;
  for (const Bounds3 &q : queries) {
    std::vector<uint32_t> found;
    tree.query(q, [&](uint32_t i) { found.push_back(i); });
    std::sort(found.begin(), found.end());
    std::vector<uint32_t> expected;
    for (uint32_t i = 0; i < boxes.size(); ++i)
      if (overlap(boxes[i], q)) expected.push_back(i);
    REQUIRE(found == expected);
    hits += found.size();
  }
  CHECK(hits > 1000);  // the soup is dense enough to test something
  CHECK(BoxTree().size() == 0);

  // Pruning the nodes wholly above a plane z = c keeps every box that reaches below it
  for (const Bounds3 &q : queries) {
    const double c = q.lo.z + 0.5 * (q.hi.z - q.lo.z);
    std::vector<uint32_t> found;
    tree.query(
        q, [&](const Bounds3 &b) { return b.lo.z > c; }, [&](uint32_t i) { found.push_back(i); });
    std::vector<uint32_t> wanted, expected;
    for (uint32_t i : found)
      if (boxes[i].lo.z <= c) wanted.push_back(i);
    std::sort(wanted.begin(), wanted.end());
    for (uint32_t i = 0; i < boxes.size(); ++i)
      if (overlap(boxes[i], q) && boxes[i].lo.z <= c) expected.push_back(i);
    REQUIRE(wanted == expected);
  }
}

TEST_CASE("index: overlappingBoxes finds exactly the overlapping pairs") {
  std::mt19937 rng(12);
  std::vector<Bounds3> a = randomBoxes(rng, 400), b = randomBoxes(rng, 300);
  std::vector<mesh::IndexPair> self, expectedSelf, cross, expectedCross;
  self = mesh::overlappingBoxes(a);
  cross = mesh::overlappingBoxes(a, b);
  for (uint32_t i = 0; i < a.size(); ++i) {
    for (uint32_t j = i + 1; j < a.size(); ++j)
      if (overlap(a[i], a[j])) expectedSelf.push_back({i, j});
    for (uint32_t j = 0; j < b.size(); ++j)
      if (overlap(a[i], b[j])) expectedCross.push_back({i, j});
  }
  CHECK(self == expectedSelf);
  CHECK(cross == expectedCross);
  CHECK(expectedSelf.size() > 500);
}

TEST_CASE("index: crossing faces of a random soup agree with a test of every pair of triangles") {
  std::mt19937 rng(13);
  std::vector<std::vector<Vec3>> faces = randomSoup(rng, 120);
  // Two large tilted disks through the soup and through each other: their many triangles take
  // the index's other path (a face against the triangles near it)
  for (int d = 0; d < 2; ++d) {
    std::vector<Vec3> disk;
    for (int i = 0; i < 100; ++i) {
      double t = 2.0 * kPi * i / 100.0;
      Vec3 p(0.4 * std::cos(t), 0.4 * std::sin(t), 0.0);
      disk.push_back(d == 0 ? Vec3(0.5 + p.x, 0.5 + p.y, 0.5 + 0.3 * p.x)
                            : Vec3(0.5 + 0.2 * p.y, 0.5 + p.x, 0.5 + p.y));
    }
    faces.push_back(disk);
  }
  std::vector<uint32_t> all(faces.size());
  for (uint32_t f = 0; f < all.size(); ++f) all[f] = f;
  const std::vector<mesh::FaceTriangle> tris = trianglesOf(faces, all);
  const auto indexed = crossingPairs(mesh::crossingFaces(tris));

  std::set<std::pair<uint32_t, uint32_t>> brute;
  for (size_t i = 0; i < tris.size(); ++i)
    for (size_t j = i + 1; j < tris.size(); ++j) {
      if (tris[i].face == tris[j].face) continue;
      for (const auto &c : mesh::crossingFaces({tris[i], tris[j]})) brute.insert({c.a, c.b});
    }
  CHECK(indexed == brute);
  CHECK(brute.size() > 30);
  CHECK(brute.count({120, 121}) == 1);  // the disks cross each other

  // The same soup scaled by 1024 (exactly, so degenerate contacts stay degenerate): the same
  // pairs, no length scale hides in the test
  std::vector<std::vector<Vec3>> scaled = faces;
  for (auto &face : scaled)
    for (Vec3 &p : face) p *= 1024.0;
  CHECK(crossingPairs(mesh::crossingFaces(trianglesOf(scaled, all))) == indexed);
}

TEST_CASE("index: a large face is triangulated in near-linear time and covers its area") {
  // A convex 20000-gon: ear clipping gives a fan whose triangles all meet at its apex
  const size_t n = 20000;
  std::vector<Vec3> circle;
  for (size_t i = 0; i < n; ++i) {
    double t = 2.0 * kPi * double(i) / double(n);
    circle.push_back({std::cos(t), std::sin(t), 0.25 * std::cos(t)});  // a tilted plane
  }
  auto tris = mesh::triangulateFace(circle, 3);
  double area = 0.0;
  size_t outline = 0;
  for (const auto &t : tris) {
    CHECK(t.face == 3);
    area += 0.5 * glm::length(glm::cross(t.v[1] - t.v[0], t.v[2] - t.v[0]));
    outline += size_t(t.outline[0]) + t.outline[1] + t.outline[2];
  }
  CHECK(tris.size() == n - 2);
  CHECK(outline == n);
  double expected = 0.5 * double(n) * std::sin(2.0 * kPi / double(n)) * std::sqrt(1.0 + 0.0625);
  CHECK(area == doctest::Approx(expected).epsilon(1e-9));
  // Two copies side by side in one plane: the overlap sum stays exact and fast
  std::vector<mesh::FaceTriangle> shifted = tris;
  for (auto &t : shifted)
    for (Vec3 &p : t.v) p += Vec3(1.0, 0.0, 0.25);
  const Vec3 normal = mesh::newellNormal(circle);
  CHECK(mesh::coplanarOverlapArea(tris, tris, normal) == doctest::Approx(expected).epsilon(1e-9));
  // In its plane the face is an ellipse, shifted by one semi-axis: the overlap of two unit disks
  // one radius apart, 2 pi / 3 - sqrt(3) / 2, stretched by the same factor
  double lens = mesh::coplanarOverlapArea(tris, shifted, normal);
  CHECK(lens == doctest::Approx(std::sqrt(1.0 + 0.0625) * (2.0 * kPi / 3.0 - std::sqrt(3.0) / 2.0))
                    .epsilon(1e-3));
}

namespace {

double orient(const Vec3 &a, const Vec3 &b, const Vec3 &c) {
  return (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
}

// v inside segment ab (collinear, strictly between), exact for small integers
bool insideSegment(const Vec3 &v, const Vec3 &a, const Vec3 &b) {
  return orient(a, b, v) == 0.0 && glm::dot(v - a, b - a) > 0.0 && glm::dot(v - b, a - b) > 0.0;
}

// The definition outlineCrossesItself implements, pair by pair: two edges meeting at one point
// inside both that is none of the polygon's vertices
bool bruteForceCrossing(const std::vector<Vec3> &p) {
  const size_t n = p.size();
  for (size_t i = 0; i < n; ++i)
    for (size_t j = i + 1; j < n; ++j) {
      const Vec3 &a = p[i], &b = p[(i + 1) % n], &c = p[j], &d = p[(j + 1) % n];
      if (!(orient(a, b, c) * orient(a, b, d) < 0.0 && orient(c, d, a) * orient(c, d, b) < 0.0))
        continue;
      bool atVertex = false;
      for (const Vec3 &v : p)
        atVertex = atVertex || (insideSegment(v, a, b) && insideSegment(v, c, d));
      if (!atVertex) return true;
    }
  return false;
}

// Face scenes built in code (no loader): each polygon a face of its own
Scene faceScene(const std::vector<std::vector<Vec3>> &polygons) {
  Scene scene;
  scene.path = "generated.obj";
  scene.objects = {"generated"};
  scene.materials.push_back({});
  for (const auto &polygon : polygons) {
    InputFace face;
    for (const Vec3 &p : polygon) {
      face.vertices.push_back(uint32_t(scene.input.positions.size()));
      scene.input.positions.push_back(p);
    }
    face.loc = FileLoc{"generated.obj", int(scene.input.faces.size()) + 1};
    scene.input.faces.push_back(face);
  }
  return scene;
}

size_t countCode(const CheckReport &r, const std::string &code) {
  return size_t(std::count_if(r.findings.begin(), r.findings.end(),
                              [&](const Diagnostic &d) { return d.code == code; }));
}

// The star polygon {n/2} in the XY plane: every second point of a regular n-gon, round twice;
// each edge crosses nearly every other
std::vector<Vec3> star(size_t n) {
  std::vector<Vec3> p;
  for (size_t i = 0; i < n; ++i) {
    const double t = 2.0 * kPi * double(2 * i % n) / double(n);
    p.push_back({std::cos(t), std::sin(t), 0.0});
  }
  return p;
}

// A square ring of 4 x k vertices around a square hole, joined by a cut walked both ways: it
// uses two vertices twice and two edges overlap, but no edges cross
std::vector<Vec3> keyhole(size_t k) {
  auto square = [&](double r, bool ccw) {
    std::vector<Vec3> ring;
    for (size_t side = 0; side < 4; ++side)
      for (size_t i = 0; i < k; ++i) {
        const double s = -r + 2.0 * r * double(i) / double(k);
        const Vec3 q[4] = {{s, -r, 0}, {r, s, 0}, {-s, r, 0}, {-r, -s, 0}};
        ring.push_back(q[side]);
      }
    if (!ccw) std::reverse(ring.begin() + 1, ring.end());
    return ring;
  };
  std::vector<Vec3> outer = square(1.0, true), inner = square(0.5, false), p = outer;
  p.push_back(outer[0]);  // back at the outer ring's first corner, (-1, -1)
  p.insert(p.end(), inner.begin(), inner.end());
  p.push_back(inner[0]);  // the hole's first corner again, (-0.5, -0.5), then the cut back
  return p;
}

}  // namespace

TEST_CASE("mesh: outlineCrossesItself agrees with the pairwise definition") {
  std::mt19937 rng(11);
  size_t crossing = 0, touching = 0, clean = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    // Small integer coordinates: repeated vertices, vertices on edges, collinear overlaps and
    // crossings through vertices abound, and the orientations are exact
    const int n = 4 + int(rng() % 9), range = 3 + int(rng() % 5);
    std::vector<Vec3> p;
    for (int i = 0; i < n; ++i) p.push_back({double(rng() % range), double(rng() % range), 0.0});
    if (trial % 2 == 0) {
      Vec3 c(0.0);
      for (const Vec3 &q : p) c += q / double(n);
      std::sort(p.begin(), p.end(), [&](const Vec3 &a, const Vec3 &b) {
        return std::atan2(a.y - c.y, a.x - c.x) < std::atan2(b.y - c.y, b.x - c.x);
      });
    }
    const bool expected = bruteForceCrossing(p);
    CAPTURE(trial);
    REQUIRE(mesh::outlineCrossesItself(p) == expected);
    std::reverse(p.begin(), p.end());
    REQUIRE(mesh::outlineCrossesItself(p) == expected);
    bool touches = false;
    for (size_t i = 0; i < p.size(); ++i)
      for (size_t j = i + 1; j < p.size(); ++j) touches = touches || p[i] == p[j];
    (expected ? crossing : touches ? touching : clean)++;
  }
  CHECK(crossing > 300);
  CHECK(touching > 300);  // vertices used twice, without a crossing
  CHECK(clean > 100);
  // Large ones
  CHECK(mesh::outlineCrossesItself(star(4097)));
  CHECK_FALSE(mesh::outlineCrossesItself(keyhole(50)));
  std::vector<Vec3> eight;  // two circles meeting at a vertex both use
  for (int loop = 0; loop < 2; ++loop)
    for (int i = 0; i < 100; ++i) {
      const double t = 2.0 * kPi * i / 100.0;
      eight.push_back({(loop ? 1.0 : -1.0) * (1.0 - std::cos(t)), std::sin(t), 0.0});
    }
  CHECK_FALSE(mesh::outlineCrossesItself(eight));
  eight[150].x = -0.5;  // a vertex of the second circle pushed into the first
  CHECK(mesh::outlineCrossesItself(eight));
}

TEST_CASE("check: a large face crossing itself is reported and not triangulated") {
  // A 4097-vertex star: triangulating it adds a vertex at each of its ~2 million crossings
  // (minutes and gigabytes). It is reported and left out; the emitter above it is checked
  std::vector<Vec3> light = {{-0.1, -0.1, 2}, {0.1, -0.1, 2}, {0.1, 0.1, 2}, {-0.1, 0.1, 2}};
  CheckReport report = checkScene(faceScene({light, star(4097)}));
  REQUIRE(countCode(report, "self-intersecting-face") == 1);
  const Diagnostic &d =
      *std::find_if(report.findings.begin(), report.findings.end(),
                    [](const Diagnostic &x) { return x.code == "self-intersecting-face"; });
  CHECK(d.face == 1);
  CHECK(d.loc.line == 2);
  CHECK(d.message.find("crosses itself") != std::string::npos);
  CHECK(report.triangles == 2);  // the emitter's: none of the star's

  // A spiral going round twice crosses itself once: the same
  std::vector<Vec3> spiral;
  for (uint32_t i = 0; i < 5000; ++i) {
    double t = 4.0 * kPi * i / 5000.0, r = 1.0 + t / (4.0 * kPi);
    spiral.push_back({r * std::cos(t), r * std::sin(t), 0.0});
  }
  report = checkScene(faceScene({spiral}));
  CHECK(countCode(report, "self-intersecting-face") == 1);
  CHECK(report.triangles == 0);
  // triangulateFace itself still covers such a face: its crossings get CDT vertices
  auto tris = mesh::triangulateFace(spiral, 0);
  CHECK(tris.size() > 1000);
  CHECK(tris.size() < 3 * 5000);
}

TEST_CASE("check: a large face that uses a vertex twice is still triangulated and checked") {
  // The keyhole touches itself (two vertices used twice along its cut) but does not cross
  // itself: it is triangulated as before, and a quad piercing its ring is found
  const std::vector<Vec3> ring = keyhole(50);
  const std::vector<Vec3> pierce = {{0.75, 0, -1}, {0.75, 0, 1}, {0.8, 0.1, 1}, {0.8, 0.1, -1}};
  CheckReport report = checkScene(faceScene({ring, pierce}));
  CHECK(countCode(report, "self-intersecting-face") == 0);
  CHECK(countCode(report, "repeated-vertex") == 1);
  CHECK(countCode(report, "intersecting-faces") == 1);
  CHECK(report.triangles == 400 + 2);  // V + 2 holes - 2 for the keyhole, 2 for the quad
  // A quad through the hole crosses nothing
  const std::vector<Vec3> hole = {{0, 0, -1}, {0, 0, 1}, {0.1, 0.1, 1}, {0.1, 0.1, -1}};
  report = checkScene(faceScene({ring, hole}));
  CHECK(countCode(report, "intersecting-faces") == 0);
}
