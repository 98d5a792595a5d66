// Clusters (src/radiosity/cluster.h): the tree over the root patches, and links between groups
// of patches against linking every pair of patches.
#include "core/log.h"
#include "radiosity/exact.h"
#include "radiosity/formfactor.h"
#include "radiosity/shooting.h"
#include "radiosity/solution_file.h"
#include "radiosity/solver.h"
#include "scene/readers.h"
#include "test_util.h"

#include <doctest/doctest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <map>

using namespace hrad;
using V = glm::dvec3;

namespace {

// A closed unit room, every face n x n quads (coloured walls), lit by a small square light
// facing down just below the ceiling.
// With `lampUp` the light faces up, 1 mm below the ceiling.
std::string subdividedRoom(const std::string &name, int n, double scale = 1.0,
                           double reflectance = 0.7, bool lampUp = false) {
  test::ObjBuilder b;
  b.setScale(scale);
  b.material("white", V(reflectance));
  b.material("red", V(reflectance, 0.1, 0.1));
  b.material("light", V(0.0), V(10.0));
  if (lampUp)
    b.rect("light", V(0.4, 0.999, 0.4), V(0, 0, 0.2), V(0.2, 0, 0));
  else
    b.rect("light", V(0.4, 0.95, 0.4), V(0.2, 0, 0), V(0, 0, 0.2));
  struct Face {
    V o, u, v;
    const char *material;
  };
  const Face faces[6] = {
      {V(0, 0, 0), V(0, 0, 1), V(1, 0, 0), "white"}, {V(0, 1, 0), V(1, 0, 0), V(0, 0, 1), "white"},
      {V(0, 0, 0), V(1, 0, 0), V(0, 1, 0), "red"},   {V(0, 0, 1), V(0, 1, 0), V(1, 0, 0), "white"},
      {V(0, 0, 0), V(0, 1, 0), V(0, 0, 1), "white"}, {V(1, 0, 0), V(0, 0, 1), V(0, 1, 0), "white"},
  };
  for (const Face &f : faces)
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j)
        b.rect(f.material, f.o + f.u * (double(i) / n) + f.v * (double(j) / n), f.u / double(n),
               f.v / double(n));
  return b.write(name);
}

// Irradiance luminance times area, per root patch (the patch's absorbed-and-reflected share)
std::vector<double> patchPower(const Solver &s) {
  const Hierarchy &h = s.hierarchy();
  std::vector<double> out(h.patchCount(), 0.0);
  for (uint32_t id = 0; id < h.size(); ++id)
    if (h[id].isLeaf()) out[h[id].patch] += h[id].area * luminance(s.irradiance(id));
  return out;
}

// sum |a - b| / sum b over patches
double patchDifference(const std::vector<double> &a, const std::vector<double> &b) {
  double num = 0.0, den = 0.0;
  for (size_t p = 0; p < a.size(); ++p) num += std::abs(a[p] - b[p]), den += b[p];
  return num / den;
}

double balanceError(const Solver &s) {
  const EnergyBalance &e = s.energy();
  return luminance(e.emitted - e.absorbed - e.escaped) / luminance(e.emitted);
}

SolverOptions roomOptions(bool clusters, bool groups = false) {
  SolverOptions o;
  o.eps = 1e-3;
  o.minArea = 1e-4;
  o.visibilitySamples = 4;
  o.clusters = clusters;
  o.clusterGroups = groups;
  return o;
}

// Links land on groups of patches exactly when the options let them (and a test's scene has
// some to make)
void requireGroups(const Solver &s, bool groups) {
  CAPTURE(groups);
  REQUIRE((s.clusterLinkData().groupLinkCount(s.clusterLinks()) > 0) == groups);
}

}  // namespace

TEST_CASE("cluster tree: every patch in one leaf, nodes bound their patches") {
  Scene scene = loadScene(subdividedRoom("cluster_tree", 4));
  Hierarchy h(scene);
  ClusterTree t(scene, h);
  const uint32_t n = uint32_t(scene.patches.size());
  REQUIRE(t.spatialSize() == 2 * size_t(n) - 1);
  // A room's six walls: nodes of several walls have class nodes, one per wall they reach
  REQUIRE(t.size() > t.spatialSize());
  REQUIRE(t.bottomUp().size() == t.size());
  std::vector<uint32_t> at(t.size());
  for (size_t k = 0; k < t.size(); ++k) at[t.bottomUp()[k]] = uint32_t(k);
  std::vector<int> seen(n, 0);
  for (uint32_t id = 0; id < t.size(); ++id) {
    const ClusterNode &node = t[id];
    double area = 0.0;
    for (uint32_t p : t.patches(id)) {
      area += scene.patches[p].area;
      for (const Vec3 &v : scene.patches[p].vertices) {
        CHECK(glm::all(glm::greaterThanEqual(v, node.bounds.lo)));
        CHECK(glm::all(glm::lessThanEqual(v, node.bounds.hi)));
      }
      // The normal cone holds every normal
      if (node.coneCos > -1.0)
        CHECK(glm::dot(scene.patches[p].normal, node.coneAxis) >= node.coneCos);
    }
    CHECK(test::relDiff(area, node.area) < 1e-12);
    // Which nodes hold which patches, as the patch lists say
    for (uint32_t p = 0; p < n; ++p) {
      const std::span<const uint32_t> list = t.patches(id);
      CHECK(t.contains(id, p) == (std::find(list.begin(), list.end(), p) != list.end()));
    }
    if (id >= t.spatialSize()) {
      // A class node: its patches share a normal, and its children split them
      for (uint32_t p : t.patches(id)) CHECK(t.classOf(p) == t.nodeClass(id));
      CHECK(node.oneNormal());
      REQUIRE(!node.isLeaf());
      CHECK(t[node.child[0]].count + t[node.child[1]].count == node.count);
      for (uint32_t c : node.child) CHECK(t.nodeClass(c) == t.nodeClass(id));
      continue;
    }
    // A node's classes hold its patches between them, each patch once
    const std::span<const uint32_t> classes = t.classes(id);
    if (!classes.empty()) {
      CHECK(classes.size() <= size_t(ClusterTree::kMaxClasses));
      uint32_t held = 0;
      for (uint32_t c : classes) held += t[c].count;
      CHECK(held == node.count);
      for (uint32_t p : t.patches(id))
        CHECK(std::count_if(classes.begin(), classes.end(),
                            [&](uint32_t c) { return t.contains(c, p); }) == 1);
    }
    // Children come before their parents bottom up
    if (!node.isLeaf())
      for (uint32_t c : node.child) CHECK(at[c] < at[id]);
    if (node.isLeaf()) {
      REQUIRE(node.count == 1);
      const uint32_t p = t.patches(id)[0];
      ++seen[p];
      CHECK(t.leafOf(p) == id);
    } else {
      for (uint32_t c : node.child) {
        CHECK(t[c].parent == id);
        CHECK(t[c].count < node.count);
      }
      CHECK(t[node.child[0]].count + t[node.child[1]].count == node.count);
    }
  }
  for (uint32_t p = 0; p < n; ++p) CHECK(seen[p] == 1);
  CHECK(t.boxDistance(t.leafOf(0), t.leafOf(0)) == 0.0);
}

TEST_CASE("second moments of polygons, and the far field to second order") {
  // A 2 x 1 rectangle and an L of two such rectangles: moments against the closed forms
  Patch rect, ell;
  REQUIRE(detail::makePatch({V(0, 0, 0), V(2, 0, 0), V(2, 1, 0), V(0, 1, 0)}, 0.0, rect));
  REQUIRE(detail::makePatch(
      {V(0, 0, 0), V(2, 0, 0), V(2, 1, 0), V(1, 1, 0), V(1, 3, 0), V(0, 3, 0)}, 0.0, ell));
  Vec3 c;
  double A;
  glm::dmat3 M = polygonSecondMoment(rect, c, A);
  CHECK(A == doctest::Approx(2.0));
  CHECK(glm::length(c - Vec3(1.0, 0.5, 0.0)) < 1e-12);
  CHECK(M[0][0] == doctest::Approx(1.0 * 8.0 / 12.0));  // b h^3 / 12 about the centroid
  CHECK(M[1][1] == doctest::Approx(2.0 * 1.0 / 12.0));
  CHECK(std::abs(M[0][1]) < 1e-12);
  CHECK(std::abs(M[2][2]) < 1e-12);
  // The L: its two rectangles [0,2]x[0,1] and [0,1]x[1,3] moved to the L's centroid
  M = polygonSecondMoment(ell, c, A);
  CHECK(A == doctest::Approx(4.0));
  const Vec3 c1(1.0, 0.5, 0.0), c2(0.5, 2.0, 0.0), cl = 0.5 * (c1 + c2);
  CHECK(glm::length(c - cl) < 1e-12);
  const Vec3 d1 = c1 - cl, d2 = c2 - cl;
  CHECK(M[0][0] == doctest::Approx(8.0 / 12.0 + 2.0 / 12.0 + 2.0 * (d1.x * d1.x + d2.x * d2.x)));
  CHECK(M[1][1] == doctest::Approx(2.0 / 12.0 + 8.0 / 12.0 + 2.0 * (d1.y * d1.y + d2.y * d2.y)));
  CHECK(M[0][1] == doctest::Approx(2.0 * (d1.x * d1.y + d2.x * d2.y)));

  // The second-order far field of a tilted square against the closed form, from receivers at
  // several distances and orientations: the error falls as the fourth power of radius over
  // distance (the square is symmetric about its centre), and is below 1e-4 at
  // kFarFieldQuadrupole
  Patch sq;
  const V u = glm::normalize(V(1, 0.2, 0)), w = glm::normalize(glm::cross(V(0.3, 0.1, 1), u));
  const V v = glm::cross(w, u), o(0.3, -0.2, 0.1);
  REQUIRE(detail::makePatch({o, o + u, o + u + v, o + v}, 0.0, sq));
  M = polygonSecondMoment(sq, c, A);
  const double radius = std::sqrt(0.5);
  const V dirs[] = {glm::normalize(V(0.2, 0.3, 1.0)), glm::normalize(V(-0.5, 0.1, 0.8)),
                    glm::normalize(V(0.6, -0.6, 0.5))};
  for (const V &dir0 : dirs) {
    const V dir = glm::dot(dir0, sq.normal) > 0.0 ? dir0 : -dir0;
    double previous = 0.0;
    for (double ratio : {0.2, 0.1, 0.05}) {
      const Vec3 x = c + dir * (radius / ratio);
      const Vec3 nr = glm::normalize(-dir + Vec3(0.1, -0.2, 0.05));
      const double exact = pointToPolygon(x, nr, sq.vertices, sq.normal);
      const double err = test::relDiff(quadrupoleFactor(x, nr, c, A, sq.normal, M), exact);
      // ... against the first-order far field's
      const Vec3 d = c - x;
      const double dd = glm::dot(d, d);
      const double mono = glm::dot(nr, d) * -glm::dot(sq.normal, d) * A / (kPi * dd * dd);
      CHECK(err < 0.2 * test::relDiff(mono, exact));
      if (ratio <= kFarFieldQuadrupole) CHECK(err < 1e-4);
      if (previous > 0.0) CHECK(err < previous / 10.0);  // halving the ratio: 16x
      previous = err;
    }
  }
}

TEST_CASE("cluster pieces: every patch facing the receiver is counted, pieces sum as patches") {
  // Mixed orientations: a tessellated ball, a back-to-back pair of panels (opposite normals in
  // one node: a cone that is the whole sphere) and a floor
  test::ObjBuilder b;
  b.material("grey", V(0.5));
  b.material("light", V(0.0), V(1.0));
  b.rect("light", V(-1, 2, -1), V(0.1, 0, 0), V(0, 0, 0.1));
  const int U = 16, W = 8;
  auto ball = [&](int i, int j) {
    const double th = kPi * j / W, ph = 2.0 * kPi * i / U;
    return V(0.5 + 0.3 * std::sin(th) * std::cos(ph), 0.5 + 0.3 * std::cos(th),
             0.5 + 0.3 * std::sin(th) * std::sin(ph));
  };
  for (int i = 0; i < U; ++i)
    for (int j = 0; j < W; ++j) {
      const V a = ball(i, j), c = ball(i + 1, j), d = ball(i + 1, j + 1), e = ball(i, j + 1);
      if (j == 0)
        b.polygon("grey", {a, d, e});
      else if (j == W - 1)
        b.polygon("grey", {a, c, e});
      else
        b.polygon("grey", {a, c, d, e});
    }
  for (int k = 0; k < 4; ++k) {
    const V o(1.2 + 0.2 * k, 0.0, 0.0);
    b.rect("grey", o, V(0.2, 0, 0), V(0, 1, 0));  // faces +z
    b.rect("grey", o, V(0, 1, 0), V(0.2, 0, 0));  // faces -z
  }
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j)
      b.rect("grey", V(-1 + 0.5 * i, -0.2, -1 + 0.5 * j), V(0, 0, 0.5), V(0.5, 0, 0));
  Scene scene = loadScene(b.write("cluster_pieces"));
  Hierarchy h(scene);
  ClusterTree t(scene, h);
  const Vec3 points[] = {Vec3(0.5, 3.0, 0.5), Vec3(4.0, 0.5, 0.5), Vec3(0.5, 0.5, -3.0),
                         Vec3(1.6, 0.5, 4.0), Vec3(-3.0, 1.0, 2.0)};
  int checked = 0, linearClamped = 0;
  for (const Vec3 &x : points)
    for (uint32_t node = 0; node < t.size(); ++node) {
      const ClusterNode &S = t[node];
      const double dist = glm::length(S.center - x);
      if (S.isLeaf() || S.radius > 0.2 * dist) continue;  // far field only
      const Vec3 n = glm::normalize(S.center - x);        // the receiver faces the group
      std::map<uint32_t, double> f;
      forEachSourcePatch(t, scene, node, x, n, [&](uint32_t s, double w) { f[s] += w; });
      // Every patch that clearly faces x is there, once
      for (uint32_t s : t.patches(node)) {
        const Patch &P = scene.patches[s];
        const Vec3 c = h[s].centroid;
        if (glm::dot(P.normal, glm::normalize(x - c)) > 0.3 &&
            glm::dot(n, glm::normalize(c - x)) > 0.3) {
          CHECK(f.count(s) == 1);
        }
      }
      // Pieces through their moments give the patch-by-patch sum of the first-order factors
      // (their patches all face u); the patches' factors are those, where positive
      double sumPatches = 0.0, sumPieces = 0.0, sumLinear = 0.0;
      for (auto [s, w] : f) sumPatches += w;
      bool clamped = false;
      forEachSourcePiece(t, node, x, n, [&](uint32_t q, const PieceKernel &K) {
        sumPieces += K.sum(t[q].areaNormal, t.firstMoment(q));
        for (uint32_t s : t.patches(q)) {
          const Patch &P = scene.patches[s];
          const double fs = K.patch(P.area, P.normal, t[t.leafOf(s)].center - t[q].center);
          sumLinear += fs;
          clamped = clamped || !(fs > 0.0);
          if (fs > 0.0) CHECK(f[s] == fs);
        }
      });
      CHECK(test::relDiff(sumPieces, sumLinear) < 1e-12);
      CHECK(test::relDiff(farFieldSum(t, node, x, n), sumLinear) < 1e-12);
      // A patch nearly edge-on to x, at the side of a piece, may get a first-order factor
      // below 0 (it is left out): at most a small part of the whole
      CHECK(test::relDiff(sumPatches, sumLinear) < (clamped ? 2e-3 : 1e-12));
      linearClamped += clamped;
      // One patch's factor alone, as shooting finds it: the same float
      for (uint32_t s : t.patches(node)) {
        auto it = f.find(s);
        CHECK(sourcePatchFactor(t, scene, node, s, x, n) == (it == f.end() ? 0.0 : it->second));
      }
      // ... and nothing for a patch outside the source
      const std::span<const uint32_t> inside = t.patches(node);
      for (uint32_t s = 0; s < scene.patches.size(); ++s)
        if (std::find(inside.begin(), inside.end(), s) == inside.end()) {
          CHECK(sourcePatchFactor(t, scene, node, s, x, n) == 0.0);
          break;
        }
      // The closed-form sum, exact near x and far-field far from it, against every patch's
      // closed form
      double exact = 0.0;
      for (uint32_t s : t.patches(node)) {
        const Patch &P = scene.patches[s];
        if (glm::dot(P.normal, x - P.vertices[0]) > 0.0)
          exact += pointToPolygon(x, n, P.vertices, P.normal);
      }
      CHECK(test::relDiff(closedFormSum(t, scene, node, x, n), exact) < 5e-4);
      // Drawing a patch down a piece by its weights gives each patch its share of f
      forEachSourcePiece(t, node, x, n, [&](uint32_t q, const PieceKernel &K) {
        if (t[q].isLeaf()) return;
        const Vec3 &u = K.u;
        std::map<uint32_t, int> drawn;
        constexpr int kDraws = 4096;
        for (int i = 0; i < kDraws; ++i)
          ++drawn[drawPatch(t, q, (i + 0.5) / kDraws,
                            [&](uint32_t c) { return glm::dot(t[c].areaNormal, u); })];
        const double total = glm::dot(t[q].areaNormal, u);
        for (uint32_t s : t.patches(q)) {
          const Patch &P = scene.patches[s];
          const double share = P.area * glm::dot(P.normal, u) / total;
          CHECK(std::abs(drawn[s] / double(kDraws) - share) < 2.0 / kDraws);
        }
      });
      ++checked;
    }
  CHECK(checked > 20);
  MESSAGE(linearClamped << " of " << checked << " sources with a patch left out");
  CHECK(linearClamped * 10 < checked);
}

TEST_CASE("closed-form sums: blocks seen from their own tops and sides, all points at once") {
  // A terrain of blocks (tops facing up at four heights, and their sides): most of it lies
  // below a top's plane or faces the way a top faces, and gives it nothing; the rest is summed
  // as patch by patch, and every point of a set gets the very sum it gets alone
  test::ObjBuilder b;
  b.material("grey", V(0.5));
  b.material("light", V(0.0), V(1.0));
  b.rect("light", V(0, 4, 0), V(0.1, 0, 0), V(0, 0, 0.1));
  auto height = [](int i, int j) { return 0.25 * double((i * 7 + j * 3) % 4); };
  constexpr int kN = 8;
  for (int i = 0; i < kN; ++i)
    for (int j = 0; j < kN; ++j) {
      const double y = height(i, j);
      b.rect("grey", V(i, y, j), V(0, 0, 1), V(1, 0, 0));  // top, faces +y
      if (y == 0.0) continue;
      b.rect("grey", V(i + 1, 0, j), V(0, y, 0), V(0, 0, 1));  // faces +x
      b.rect("grey", V(i, 0, j), V(0, 0, 1), V(0, y, 0));      // faces -x
      b.rect("grey", V(i, 0, j + 1), V(1, 0, 0), V(0, y, 0));  // faces +z
      b.rect("grey", V(i, 0, j), V(0, y, 0), V(1, 0, 0));      // faces -z
    }
  Scene scene = loadScene(b.write("closed_form_blocks"));
  Hierarchy h(scene);
  ClusterTree t(scene, h);
  auto exactSum = [&](uint32_t node, const Vec3 &x, const Vec3 &n) {
    double sum = 0.0;
    for (uint32_t s : t.patches(node)) {
      const Patch &P = scene.patches[s];
      if (glm::dot(P.normal, x - P.vertices[0]) > 0.0)
        sum += pointToPolygon(x, n, P.vertices, P.normal);
    }
    return sum;
  };
  int checked = 0, nothing = 0;
  for (uint32_t r = 0; r < scene.patches.size(); ++r) {
    const Patch &R = scene.patches[r];
    if (scene.materialOf(R).emission != RGB(0.0) || r % 3 != 0) continue;
    std::vector<Vec3> xs;
    h.quadrature(r, 4, xs);
    xs.push_back(h[r].centroid);
    for (uint32_t node = 0; node < t.size(); ++node) {
      double together[kMaxClosedFormPoints];
      closedFormSums(t, scene, node, xs, R.normal, together);
      for (size_t i = 0; i < xs.size(); ++i) {
        const double alone = closedFormSum(t, scene, node, xs[i], R.normal);
        CHECK(together[i] == alone);
        const double exact = exactSum(node, xs[i], R.normal);
        if (exact == 0.0) {
          CHECK(alone == 0.0);
          ++nothing;
        } else {
          CHECK(test::relDiff(alone, exact) < 5e-4);
        }
        ++checked;
      }
    }
  }
  CHECK(checked > 10000);
  CHECK(nothing > checked / 4);
  // Draws in lockstep give the patches drawn one by one, from nodes of every depth
  for (uint32_t base = 0; base + 16 <= t.size(); base += 7) {
    uint32_t q[16], out[16];
    double v[16];
    auto weight = [&](uint32_t c) { return glm::dot(t[c].areaNormal, Vec3(0.3, 0.9, -0.2)); };
    for (int k = 0; k < 16; ++k) q[k] = base + uint32_t(k), v[k] = (k + 0.37) / 16.0;
    drawPatches(
        t, 16, q, v, [&](int, uint32_t c) { return weight(c); }, out);
    for (int k = 0; k < 16; ++k)
      CHECK(out[k] == drawPatch(t, base + uint32_t(k), (k + 0.37) / 16.0, weight));
  }
  // Every node of tops alone, seen from above a top: nothing
  REQUIRE(scene.patches[1].normal.y == doctest::Approx(1.0));
  for (uint32_t node = 0; node < t.size(); ++node) {
    if (!t[node].oneNormal() || !(t[node].coneAxis.y > 0.99)) continue;
    CHECK(closedFormSum(t, scene, node, h[1].centroid + Vec3(0.0, 0.5, 0.0),
                        scene.patches[1].normal) == 0.0);
  }
}

TEST_CASE("cluster pieces: the far field to first order follows light across a grazing piece") {
  // The far wall of a corridor (8 x 8 quads, normal +x) seen from a point on the floor 4.3 m
  // away, the wall's radiosity growing with height as under a ceiling lamp: the receiver's
  // cosine varies across a piece as much as its value. Against each patch's point kernel at
  // its own centroid, the light sent through the pieces' first moments, and through their
  // centers alone
  test::ObjBuilder b;
  b.material("grey", V(0.5));
  b.material("light", V(0.0), V(1.0));
  for (int i = 0; i < 8; ++i)
    for (int j = 0; j < 8; ++j)
      b.rect("grey", V(0.0, i / 8.0, j / 8.0), V(0, 1 / 8.0, 0), V(0, 0, 1 / 8.0));
  b.rect("light", V(-1.0, 0.0, 0.0), V(0, 0, 0.1), V(0, 0.1, 0));  // behind, apart
  Scene scene = loadScene(b.write("cluster_grazing"));
  Hierarchy h(scene);
  ClusterTree t(scene, h);
  REQUIRE(scene.patches[0].normal.x > 0.99);
  auto radiosity = [&](uint32_t s) { return 0.05 + h[s].centroid.y * h[s].centroid.y; };
  // Light sums of every node: m = sum A B n, N = sum A B n (y - c)^T
  std::vector<Vec3> m(t.size(), Vec3(0.0));
  std::vector<glm::dmat3> N(t.size(), glm::dmat3(0.0));
  for (uint32_t q = 0; q < t.size(); ++q)
    for (uint32_t s : t.patches(q)) {
      const Patch &P = scene.patches[s];
      const Vec3 an = P.area * radiosity(s) * P.normal;
      m[q] += an;
      N[q] += glm::outerProduct(an, t[t.leafOf(s)].center - t[q].center);
    }
  // The link scales the far field to the closed form (ClusterLink::scale), so what the pieces
  // must get right is the light's share: the mean radiosity the kernel weighs
  for (double z : {0.5, 0.1}) {
    const Vec3 x(4.3, 0.0, z), nr(0.0, 1.0, 0.0);
    double light = 0.0, geometry = 0.0;
    for (uint32_t s = 0; s < scene.patches.size(); ++s) {
      const Patch &P = scene.patches[s];
      const Vec3 r = x - h[s].centroid;
      const double d2 = glm::dot(r, r);
      if (!(glm::dot(P.normal, r) > 0.0)) continue;  // the light, facing away
      const double f = P.area * glm::dot(P.normal, r) * glm::dot(nr, -r) / (kPi * d2 * d2);
      light += radiosity(s) * f, geometry += f;
    }
    const double truth = light / geometry;
    double first = 0.0, firstF = 0.0, center = 0.0, centerF = 0.0;
    int pieces = 0;
    forEachSourcePiece(t, ClusterTree::root(), x, nr, [&](uint32_t q, const PieceKernel &K) {
      first += K.sum(m[q], N[q]), firstF += pieceFormFactor(t, q, K);
      center += K.k * glm::dot(K.u, m[q]), centerF += K.k * glm::dot(K.u, t[q].areaNormal);
      ++pieces;
    });
    const double e1 = test::relDiff(first / firstF, truth),
                 e0 = test::relDiff(center / centerF, truth);
    MESSAGE("z " << z << ": " << pieces << " pieces, mean radiosity off by " << e1
                 << " to first order, " << e0 << " from the centers");
    CHECK(pieces >= 4);
    CHECK(e1 < 1e-3);
    CHECK(e1 < 0.05 * e0);
  }
}

TEST_CASE("cluster pieces: a group's weights are linear in the normal, with the derivative in x") {
  // What a piece sends toward a point is n . normalWeight for the kernel of any normal n there,
  // and normalWeightAndDerivative's J is the derivative of that weight in the point
  const Vec3 c(0.3, -0.2, 0.1), m(0.4, -1.1, 0.7);
  const glm::dmat3 N(0.2, -0.1, 0.05, 0.3, 0.1, -0.2, -0.07, 0.4, 0.15);
  const Vec3 x(1.5, 2.0, -0.8);
  glm::dmat3 J;
  const Vec3 W = normalWeightAndDerivative(x, c, m, N, J);
  const PieceKernel K = pointKernel(x, c);
  CHECK(glm::length(W - K.normalWeight(m, N)) < 1e-14 * glm::length(W));
  for (const Vec3 &n : {Vec3(0, 0, 1), glm::normalize(Vec3(-1, -1.2, 0.5))}) {
    const PieceKernel Kn = K.withNormal(n);
    CHECK(std::abs(glm::dot(n, W) - Kn.sum(m, N)) < 1e-12 * glm::length(W));
  }
  for (int axis = 0; axis < 3; ++axis) {
    Vec3 h(0.0);
    h[axis] = 1e-5;
    const Vec3 fd =
        (pointKernel(x + h, c).normalWeight(m, N) - pointKernel(x - h, c).normalWeight(m, N)) /
        2e-5;
    CAPTURE(axis);
    CHECK(glm::length(J[axis] - fd) < 1e-7 * glm::length(fd) + 1e-12);
  }
  // The flat form is the general one with m = n S, N = n D^T
  const Vec3 ns = glm::normalize(Vec3(0.2, 0.9, -0.3)), D(0.05, -0.02, 0.1);
  CHECK(glm::length(K.flatNormalWeight(ns, 2.0, D) -
                    K.normalWeight(2.0 * ns, glm::outerProduct(ns, D))) < 1e-14);
}

TEST_CASE("clusters: far fewer links than pairwise linking, the same light") {
  Scene scene = loadScene(subdividedRoom("cluster_room", 8));
  Solver pairwise(scene, roomOptions(false));
  pairwise.solve();
  for (bool grouped : {false, true}) {
    CAPTURE(grouped);
    Solver clustered(scene, roomOptions(true, grouped));
    clustered.solve();
    MESSAGE("pairwise: " << pairwise.links().size()
                         << " links; clustered: " << clustered.links().size() << " links and "
                         << clustered.clusterLinks().size() << " cluster links");
    REQUIRE(pairwise.clusterLinks().empty());
    REQUIRE(!clustered.clusterLinks().empty());
    CHECK(clustered.links().size() + clustered.clusterLinks().size() <
          pairwise.links().size() * 3 / 5);
    const double diff = patchDifference(patchPower(clustered), patchPower(pairwise));
    MESSAGE("patch irradiance difference " << diff);
    CHECK(diff < 5e-3);
    CHECK(std::abs(balanceError(clustered)) < 5e-3);
    // Every cluster link comes from a group and lands on one patch or on a group whose every
    // patch faces the source's center, or comes from one patch to a group
    const ClusterTree &tree = clustered.clusters();
    size_t groups = 0;
    for (const ClusterLink &l : clustered.clusterLinks()) {
      CHECK(!(tree[l.source].isLeaf() && tree[l.receiver].isLeaf()));
      CHECK(l.source < tree.spatialSize());
      if (!tree[l.receiver].isLeaf()) {
        ++groups;
        for (uint32_t p : tree.patches(l.receiver))
          CHECK(glm::dot(scene.patches[p].normal,
                         tree[l.source].center - clustered.hierarchy()[p].centroid) > 0.0);
      }
      CHECK(l.visibility >= 0.0f);
      CHECK(l.visibility <= 1.0f);
      CHECK(l.geometricVisibility >= 0.0f);
      CHECK(l.geometricVisibility <= 1.0f);
    }
    MESSAGE(groups << " cluster links land on groups");
    CHECK((groups > 0) == grouped);
    CHECK(groups == clustered.clusterLinkData().groupLinkCount(clustered.clusterLinks()));
  }
}

TEST_CASE("clusters: a lamp facing the ceiling 1 mm below it lights the room as without them") {
  // The lamp lights a spot of ceiling that it hides from the rest of the room. The patches of
  // that spot gather on cluster links whose form factor reaches all their leaves alike, also
  // those the lamp covers, whose whole (direct) irradiance is normalised by their form-factor
  // sum: partly occluded cluster links that would move it by more than the threshold are split
  // (12-14% too little light everywhere, and 12% of the emitted power lost, before).
  // The ceiling is cut along the lamp's outline (contact-split across a narrow gap): elements
  // straddling it sent the light trapped in the gap into the room, which was 25-31 times too
  // bright (floor 0.126-0.163). A photon tracer of this scene (bench/lamp_gap.py, 2e7 photons)
  // gives a mean irradiance of 1.26069 +- 0.00002 on the ceiling, of which 1.2566 comes
  // straight from the lamp, and 0.00505 +- 0.00002 on the floor: the floor gets 0.4% of the
  // emitted power, all through the gap, and hrad resolves that slot only in part (0.0020 at this
  // eps). That light is a few 1e-3 of the emitted power: eps 2e-4 resolved it to 20%, and the two
  // solves differed by 2%, so this solves at the default eps
  Scene scene = loadScene(subdividedRoom("cluster_lamp_up", 8, 1.0, 0.7, true));
  SolverOptions o = roomOptions(true);
  o.eps = 5e-5;
  Solver clustered(scene, o);
  o.clusters = false;
  Solver pairwise(scene, o);
  clustered.solve();
  pairwise.solve();
  REQUIRE(!clustered.clusterLinks().empty());
  // Mean irradiance of the floor and of the ceiling
  auto mean = [&](const Solver &s, double y, double ny) {
    const Hierarchy &h = s.hierarchy();
    double a = 0.0, ah = 0.0;
    for (uint32_t id = 0; id < h.size(); ++id) {
      const Patch &P = h.patchOf(id);
      if (!h[id].isLeaf() || std::abs(h[id].centroid.y - y) > 1e-9 || P.normal.y != ny) continue;
      a += h[id].area, ah += h[id].area * luminance(s.irradiance(id));
    }
    return ah / a;
  };
  const double floorC = mean(clustered, 0.0, 1.0), floorP = mean(pairwise, 0.0, 1.0);
  const double ceilC = mean(clustered, 1.0, -1.0), ceilP = mean(pairwise, 1.0, -1.0);
  MESSAGE("floor " << floorC << " vs " << floorP << ", ceiling " << ceilC << " vs " << ceilP);
  CHECK(test::relDiff(floorC, floorP) < 0.01);
  CHECK(test::relDiff(ceilC, ceilP) < 0.01);
  CHECK(test::relDiff(ceilC, 1.26069) < 5e-3);  // the photon tracer's
  CHECK(test::relDiff(ceilP, 1.26069) < 5e-3);
  const EnergyBalance &e = clustered.energy(), &ep = pairwise.energy();
  CHECK(test::relDiff(luminance(e.absorbed + e.escaped), luminance(ep.absorbed + ep.escaped)) <
        0.01);
}

TEST_CASE("clusters: a black receiver far from a fan of triangles gets the closed form") {
  // Two coaxial 64-gon disks of radius 0.5 given as triangle fans, 4 apart; the lower one black
  // (it reflects nothing, yet its irradiance is an output) receives along cluster links only.
  // Howell C-41 for disks of the polygons' area.
  test::ObjBuilder b;
  b.material("black", V(0.0));
  b.material("light", V(0.0), V(1.0));
  const int n = 64;
  const double r = 0.5, d = 4.0;
  auto rim = [&](int i, double y) {
    const double a = 2.0 * kPi * i / n;
    return V(r * std::cos(a), y, r * std::sin(a));
  };
  for (int i = 0; i < n; ++i) {
    b.polygon("black", {V(0, 0, 0), rim(i + 1, 0), rim(i, 0)});  // faces +y
    b.polygon("light", {V(0, d, 0), rim(i, d), rim(i + 1, d)});  // faces -y
  }
  Scene scene = loadScene(b.write("cluster_disks"));
  Solver s(scene, SolverOptions{});
  s.solve();
  CHECK(!s.clusterLinks().empty());
  double area = 0.0, power = 0.0;
  const Hierarchy &h = s.hierarchy();
  for (uint32_t id = 0; id < h.size(); ++id)
    if (h[id].isLeaf() && scene.materials[scene.patches[h[id].patch].material].name == "black") {
      area += h[id].area;
      power += h[id].area * s.irradiance(id).g;
    }
  const double re = r * std::sqrt(n / (2.0 * kPi) * std::sin(2.0 * kPi / n));
  const double expected = kPi * closedform::coaxialDisks(re, re, d);
  MESSAGE("fan disks: mean irradiance " << power / area << ", closed form " << expected);
  CHECK(test::relDiff(power / area, expected) < 5e-4);
}

TEST_CASE("clusters: the exact solve and shooting solve the same operator as the gather") {
  Scene scene = loadScene(subdividedRoom("cluster_solvers", 5));
  for (bool groups : {false, true}) {
    Solver gather(scene, roomOptions(true, groups));
    gather.solve();
    REQUIRE(!gather.clusterLinks().empty());
    requireGroups(gather, groups);
    const std::vector<double> reference = patchPower(gather);

    Solver exact(scene, roomOptions(true, groups));
    exact.solve();
    ExactSolver::solve(exact, ExactOptions{});
    CHECK(patchDifference(patchPower(exact), reference) < 2e-4);

    Solver shoot(scene, roomOptions(true, groups));
    ShootOptions so;
    so.tolerance = 1e-6;
    ShootingSolver::solve(shoot, so);
    CHECK(shoot.clusterLinks().size() == gather.clusterLinks().size());
    CHECK(patchDifference(patchPower(shoot), reference) < 2e-4);
  }
}

TEST_CASE("clusters: a link whose far field cannot stand for its closed form is split") {
  // Floor tiles under a row of wall panels whose plane passes within 1e-7 of the tiles'
  // centroids: from a centroid the panels are edge-on (their far field nearly 0), from the
  // tiles' quadrature points on one side they are not (the closed form is not), so the
  // closed form over the far field is unbounded. Such pairs are linked finer instead
  test::ObjBuilder b;
  b.material("white", V(0.6));
  b.material("light", V(0.0), V(20.0));
  for (int i = 0; i < 4; ++i)  // tiles facing up, centroids at x = 0
    b.rect("white", V(-0.25, 0.0, 0.5 * i), V(0, 0, 0.5), V(0.5, 0, 0));
  for (int j = 0; j < 8; ++j)  // panels facing +x, 6 m up, in the plane x = -1e-7
    b.rect("white", V(-1e-7, 6.0, 0.25 * j), V(0, 0.5, 0), V(0, 0, 0.25));
  b.rect("light", V(3.0, 7.0, 0.5), V(0.5, 0, 0), V(0, 0, 0.5));       // facing down
  b.rect("white", V(-4.0, -1.0, -4.0), V(10.0, 0, 0), V(0, 0, 10.0));  // a floor below, lit
  Scene scene = loadScene(b.write("cluster_edge_on"));
  SolverOptions o = roomOptions(true);
  o.eps = 2e-3;
  SolverOptions op = o;
  op.clusters = false;
  Solver clustered(scene, o), pairwise(scene, op);
  clustered.solve();
  pairwise.solve();
  float lo = 1.0f, hi = 1.0f;
  for (const ClusterLink &l : clustered.clusterLinks())
    lo = std::min(lo, l.scale), hi = std::max(hi, l.scale);
  MESSAGE(clustered.clusterLinks().size() << " cluster links, scales " << lo << " .. " << hi);
  CHECK(lo >= 0.5f);
  CHECK(hi <= 2.0f);
  const std::vector<double> a = patchPower(clustered), c = patchPower(pairwise);
  for (uint32_t p = 0; p < 4; ++p) CHECK(test::relDiff(a[p], c[p]) < 1e-2);
}

TEST_CASE("clusters: a furnace stays exact") {
  // A closed box of 8 x 8 quads per face, all emitting E with reflectance 0.5: B = 2E
  test::ObjBuilder b;
  b.material("glow", V(0.5), V(1.0));
  test::addClosedBox(b, "glow", 1.0, 8);
  Scene scene = loadScene(b.write("cluster_furnace"));
  // Groups of receivers too: their form-factor sums and light come through the same fields
  for (bool groups : {false, true}) {
    Solver s(scene, roomOptions(true, groups));
    s.solve();
    REQUIRE(!s.clusterLinks().empty());
    requireGroups(s, groups);
    const double expected = 2.0 * kPi;  // E = pi * Ke
    double worst = 0.0;
    const Hierarchy &h = s.hierarchy();
    for (uint32_t id = 0; id < h.size(); ++id)
      if (h[id].isLeaf()) worst = std::max(worst, test::relDiff(s.radiosity(id).g, expected));
    CHECK(worst < 1e-8);
    // Uniform radiosities in every pass: each link's visibility is drawn once, the geometric
    // one, and the transfer takes it
    CHECK(s.stats().clusterVisibilityDraws == s.clusterLinks().size());
    for (const ClusterLink &l : s.clusterLinks()) CHECK(l.visibility == l.geometricVisibility);
  }
}

TEST_CASE("clusters: a link's visibility is drawn again only where its source's light changed") {
  // The lit room: the first pass draws by a guess of the radiosities, the second again where the
  // lamp's light changed them, the later ones hardly at all. Against drawing every link's two
  // visibilities in every pass
  Scene scene = loadScene(subdividedRoom("cluster_redraw", 8));
  Solver s(scene, roomOptions(true));
  s.solve();
  REQUIRE(s.stats().refinePasses >= 2);
  const uint64_t links = s.clusterLinks().size(), draws = s.stats().clusterVisibilityDraws;
  MESSAGE(draws << " draws for " << links << " cluster links in " << s.stats().refinePasses
                << " passes");
  CHECK(double(draws) < 2.5 * double(links));  // 3 links' worth, drawing them all again
  CHECK(draws > links);  // the lamp's light is not uniform: some are drawn by the light sent
}

TEST_CASE("clusters: identical across thread counts and at any scale") {
  const std::string path = subdividedRoom("cluster_room_unit", 5);
  Scene scene = loadScene(path);
  Scene big = loadScene(subdividedRoom("cluster_room_big", 5, 1000.0));
  for (bool groups : {false, true}) {
    auto solveWith = [&](const Scene &sc, int threads) {
      tbb::global_control c(tbb::global_control::max_allowed_parallelism, size_t(threads));
      auto s = std::make_unique<Solver>(sc, roomOptions(true, groups));
      s->solve();
      return s;
    };
    auto one = solveWith(scene, 1), two = solveWith(scene, 2);
    REQUIRE(!one->clusterLinks().empty());
    requireGroups(*one, groups);
    REQUIRE(one->clusterLinks().size() == two->clusterLinks().size());
    for (size_t k = 0; k < one->clusterLinks().size(); ++k) {
      const ClusterLink &a = one->clusterLinks()[k], &b2 = two->clusterLinks()[k];
      CHECK(a.receiver == b2.receiver);
      CHECK(a.source == b2.source);
      CHECK(a.visibility == b2.visibility);
    }
    CHECK(patchPower(*one) == patchPower(*two));

    // Scaled by 1000: the same links, the same irradiance (power grows with the area)
    auto scaled = solveWith(big, 2);
    CHECK(scaled->clusterLinks().size() == one->clusterLinks().size());
    CHECK(scaled->links().size() == one->links().size());
    const std::vector<double> a = patchPower(*one), c = patchPower(*scaled);
    double worst = 0.0;
    for (size_t p = 0; p < a.size(); ++p) worst = std::max(worst, test::relDiff(c[p] * 1e-6, a[p]));
    CHECK(worst < 1e-6);
  }
}

TEST_CASE("clusters: saved and loaded with the solution") {
  Scene scene = loadScene(subdividedRoom("cluster_saved", 5));
  Solver s(scene, roomOptions(true));
  s.solve();
  REQUIRE(!s.clusterLinks().empty());
  const std::string path = (test::tempDir() / "cluster_saved.hrad").string();
  saveSolution(s, path);
  std::unique_ptr<Solver> loaded = loadSolution(path, scene);
  REQUIRE(loaded->clusterLinks().size() == s.clusterLinks().size());
  for (size_t k = 0; k < s.clusterLinks().size(); ++k) {
    CHECK(loaded->clusterLinks()[k].source == s.clusterLinks()[k].source);
    CHECK(loaded->clusterLinks()[k].visibility == s.clusterLinks()[k].visibility);
    CHECK(loaded->clusterLinks()[k].geometricVisibility == s.clusterLinks()[k].geometricVisibility);
  }
  // Relit the same way, the two give the same radiosities
  uint32_t light = 0;
  while (scene.materials[light].name != "light") ++light;
  s.setMaterialEmission(light, RGB(20.0));
  loaded->setMaterialEmission(light, RGB(20.0));
  s.iterateOnly();
  loaded->iterateOnly();
  CHECK(patchPower(s) == patchPower(*loaded));

  // A file of version 3 (cluster links over the far field at the pieces' centers) is refused
  // if it holds cluster links
  const std::string older = (test::tempDir() / "cluster_saved_v3.hrad").string();
  {
    std::ofstream out(older, std::ios::binary);
    out << SolutionFile::encode(s, 3);
  }
  try {
    loadSolution(older, scene);
    FAIL("a version-3 file with cluster links was read");
  } catch (const Error &e) {
    CHECK(std::string(e.what()).find("solve the scene again") != std::string::npos);
  }
}

TEST_CASE("clusters: links to groups of patches are saved and loaded, and refused in old files") {
  Scene scene = loadScene(subdividedRoom("cluster_groups_saved", 5));
  Solver s(scene, roomOptions(true, true));
  s.solve();
  requireGroups(s, true);
  const std::string path = (test::tempDir() / "cluster_groups_saved.hrad").string();
  saveSolution(s, path);
  std::unique_ptr<Solver> loaded = loadSolution(path, scene);
  CHECK(loaded->options().clusterGroups);
  REQUIRE(loaded->clusterLinks().size() == s.clusterLinks().size());
  for (size_t k = 0; k < s.clusterLinks().size(); ++k)
    CHECK(loaded->clusterLinks()[k].receiver == s.clusterLinks()[k].receiver);
  s.iterateOnly();
  loaded->iterateOnly();
  CHECK(patchPower(s) == patchPower(*loaded));
  // Version 5 has no word for groups: such a file is inconsistent
  const std::string older = (test::tempDir() / "cluster_groups_v5.hrad").string();
  {
    std::ofstream out(older, std::ios::binary);
    out << SolutionFile::encode(s, 5);
  }
  try {
    loadSolution(older, scene);
    FAIL("a version-5 file with links to groups was read");
  } catch (const Error &e) {
    CHECK(std::string(e.what()).find("group of patches") != std::string::npos);
  }
}

TEST_CASE("clusters: a long patch gathers from groups of the small faces beside it") {
  // A strip 4 m long and 2 cm wide on the floor (one patch: a skirting board, or a sliver of a
  // tessellated model), and a sheet of 16 x 16 small quads 0.8 m above one end of it, facing
  // down, lit from below by a lamp facing up beyond the strip's end: the strip sees nothing but
  // the sheet. The sheet's groups are small against the distance to the strip's center and
  // against the strip, the strip is not small against the distance, so only the rule for small
  // sources links them
  test::ObjBuilder b;
  b.material("white", V(0.7));
  b.material("grey", V(0.5));
  b.material("light", V(0.0), V(10.0));
  b.rect("white", V(-2, 0, -0.01), V(0, 0, 0.02), V(4, 0, 0));
  b.rect("light", V(2.25, 0.3, -0.15), V(0, 0, 0.3), V(0.3, 0, 0));
  constexpr int kSheet = 16;
  for (int i = 0; i < kSheet; ++i)
    for (int j = 0; j < kSheet; ++j)
      b.rect("grey", V(0.5 + 0.1 * i, 0.8, -0.8 + 0.1 * j), V(0.1, 0, 0), V(0, 0, 0.1));
  Scene scene = loadScene(b.write("cluster_strip_sheet"));
  // (the strip, the lamp, the sheet's quads, and the black back of the one-sided lamp, which
  // faces the strip)
  REQUIRE(scene.patches.size() == 3 + kSheet * kSheet);
  REQUIRE(scene.patches[0].area == doctest::Approx(0.08));
  const Patch &strip = scene.patches[0];
  Solver pairwise(scene, roomOptions(false));
  pairwise.solve();
  Solver clustered(scene, roomOptions(true));
  clustered.solve();
  const Hierarchy &h = clustered.hierarchy();
  // The closed form by reciprocity, A_strip F(strip <- q) = A_q F(q -> strip), from each
  // quad's 3x3 points (each 0.1 m quad is small against its 0.8 m height)
  std::vector<Vec3> points;
  auto toStrip = [&](uint32_t q) {
    h.quadrature(q, 9, points);
    double f = 0.0;
    for (const Vec3 &x : points)
      f += pointToPolygon(x, scene.patches[q].normal, strip.vertices, strip.normal);
    return f * scene.patches[q].area / double(points.size()) / strip.area;
  };
  const ClusterTree &tree = clustered.clusters();
  size_t small = 0;
  for (const ClusterLink &l : clustered.clusterLinks()) {
    const ClusterNode &R = tree[l.receiver], &S = tree[l.source];
    const double dc = glm::length(R.center - S.center);
    if (R.radius + S.radius <= ClusterTree::kFarField * dc) continue;
    // Linked by the rule for small sources alone: the strip receives from a group small
    // against both the strip and the distance, with the form factor of the closed form
    ++small;
    REQUIRE(l.receiver == tree.leafOf(0));
    CHECK(!S.isLeaf());
    CHECK(S.radius <= ClusterTree::kSmallSource * R.radius);
    CHECK(S.radius <= ClusterTree::kFarField * dc);
    double closed = 0.0;
    for (uint32_t q : tree.patches(l.source)) closed += toStrip(q);
    CHECK(clustered.clusterLinkData().formFactor(l) == doctest::Approx(closed).epsilon(2e-3));
    // What it carries, against its source's quads each by the closed form: their light is
    // weighed as the strip's centroid sees them, not as the whole strip does, so a group whose
    // radiosity varies across it (brighter toward the lamp, farther from the centroid) is
    // weighed somewhat toward its dim side (0.02% to 5.7% under, as measured)
    double carried = 0.0, exact = 0.0;
    for (const Link &e : clustered.clusterLinkData().expand({l})) {
      carried += double(e.F) * luminance(clustered.radiosity(e.source));
      exact += toStrip(e.source) * luminance(clustered.radiosity(e.source));
    }
    CHECK(std::abs(carried / exact - 1.0) < 0.1);
  }
  // The strip's links from the sheet are its groups', not one per quad
  size_t stripFromSheet = 0;
  for (const Link &l : clustered.links())
    if (h[l.receiver].patch == 0 && h[l.source].patch >= 2 &&
        h[l.source].patch < 2 + kSheet * kSheet)
      ++stripFromSheet;
  MESSAGE("pairwise: " << pairwise.links().size()
                       << " links; clustered: " << clustered.links().size() << " links and "
                       << clustered.clusterLinks().size() << " cluster links, " << small
                       << " of them from small groups to the strip, which has " << stripFromSheet
                       << " element links from the sheet");
  CHECK(small > 0);
  CHECK(stripFromSheet + small < size_t(kSheet * kSheet) * 3 / 4);  // 166 measured
  // What the strip gathers against the closed form from each solve's own radiosities
  auto gatheredOff = [&](const Solver &s) {
    double expected = 0.0;
    for (uint32_t q = 2; q < scene.patches.size(); ++q)
      expected += toStrip(q) * luminance(s.radiosity(q));
    return patchPower(s)[0] / (strip.area * expected) - 1.0;
  };
  // Pairwise linking's element links, 2x2 points each over the strip's elements, integrate the
  // kernel poorly along 4 m (+3.6%, measured); the groups' form factors are closed forms (+0.6%
  // with the element links left and the weighing above)
  const double off = gatheredOff(clustered), offPairwise = gatheredOff(pairwise);
  MESSAGE("the strip's irradiance against the closed form: " << off << " (pairwise linking "
                                                             << offPairwise << ")");
  CHECK(std::abs(off) < 1e-2);
  CHECK(std::abs(off) < std::abs(offPairwise) / 3.0);
  CHECK(patchDifference(patchPower(clustered), patchPower(pairwise)) < 5e-3);
  CHECK(std::abs(balanceError(clustered)) < 1e-3);
}

TEST_CASE("clusters: a balance off by a lamp's light on groups that hide surfaces names them") {
  // At eps 1e-3 the far quads of a 24 x 24 room gather the lamp 5 cm under the ceiling on
  // links from groups that hold it, its black back and the ceiling just above it, which the
  // back hides: the transfer's visible fraction (drawn by the light sent) is the lamp's, the
  // form factor's is lower, and the send scales, found from the form factors, scale the lamp's
  // light up. This pins the diagnosis the balance warning gives (apps/hrad/solve_args.cpp);
  // when the cause is removed, the balance check below must go with it
  Scene scene = loadScene(subdividedRoom("cluster_room_lamp_groups", 24));
  SolverOptions o = roomOptions(true);
  o.visibilitySamples = 2;
  Solver s(scene, o);
  s.solve();
  const BalanceCause c = s.balanceCause();
  const double emitted = luminance(s.energy().emitted);
  MESSAGE("balance " << balanceError(s) << ", created by the lamp " << c.createdByPatch / emitted
                     << ", on links of mixed visibility " << c.createdMixed / emitted);
  REQUIRE(balanceError(s) < -0.01);
  CHECK(c.createdPatch == 0);  // the lamp
  CHECK(c.createdMixed >= c.createdByPatch);
  // and a smaller eps, which links the lamp on its own, closes the balance
  o.eps = 2e-4;
  Solver fine(scene, o);
  fine.solve();
  CHECK(std::abs(balanceError(fine)) < 5e-3);
}

TEST_CASE("clusters: scenes whose patches all exchange light form none") {
  // The Cornell box: every pair of patches matters at the default threshold, so clustering
  // changes nothing, bit for bit
  Scene scene = loadScene(test::sourceDir() + "/scenes/cornell-box/cornell_box.obj");
  SolverOptions on, off;
  off.clusters = false;
  Solver a(scene, on), b(scene, off);
  a.solve();
  b.solve();
  CHECK(a.clusterLinks().empty());
  REQUIRE(a.hierarchy().size() == b.hierarchy().size());
  REQUIRE(a.links().size() == b.links().size());
  CHECK(patchPower(a) == patchPower(b));
}

namespace {
std::vector<ProgressStage> gLinkingStages;
void recordLinkingStage(const ProgressStage &s) {
  gLinkingStages.push_back(s);
}
}  // namespace

TEST_CASE("linking progress: every round of estimates and of cluster links reaches its total") {
  Scene scene = loadScene(subdividedRoom("cluster_progress", 8));
  SolverOptions o;
  gLinkingStages.clear();
  setProgressObserver(recordLinkingStage);
  Solver s(scene, o);
  s.solve();
  setProgressObserver(nullptr);
  REQUIRE_FALSE(s.clusterLinks().empty());
  REQUIRE(s.stats().refinePasses >= 2);
  uint64_t estimates = 0;
  size_t rounds = 0, clusterStages = 0, laterPasses = 0;
  for (const ProgressStage &st : gLinkingStages) {
    CAPTURE(st.label);
    const bool round = st.label.find(", round ") != std::string::npos;
    const bool cluster = st.label.find(" cluster links") != std::string::npos;
    if (round || cluster) {
      CHECK(st.total > 0);
      CHECK(st.done == st.total);
    }
    if (round) {
      ++rounds;
      estimates += st.total;
      CHECK(st.label.find(" pairs") != std::string::npos);
    }
    clusterStages += cluster;
    laterPasses += st.label.rfind("refining pass ", 0) == 0;
  }
  CHECK(rounds > 0);
  CHECK(clusterStages > 0);
  CHECK(laterPasses > 0);
  // The rounds' totals are the solve's estimates, each counted once
  CHECK(estimates == s.stats().linkEstimates);
  CHECK(gLinkingStages.front().label.rfind("linking", 0) == 0);
}

TEST_CASE("clusters: links through a glass partition carry its pass-through as element links do") {
  // The unit room of 8 x 8 quads per face, split at x = 0.5 by a two-sided pane of 8 x 8 quads
  // (pass-through 0.6), the lamp in the half x < 0.5: the cluster links between the halves see
  // through the pane (their visible fractions are the panes' pass-through), so the far half's
  // light is the pairwise solve's
  const int n = 8;
  test::ObjBuilder b;
  b.material("white", V(0.7));
  b.material("light", V(0.0), V(10.0));
  b.material("pane", V(0.1));
  b.rect("light", V(0.15, 0.95, 0.4), V(0.2, 0, 0), V(0, 0, 0.2));
  struct Face {
    V o, u, v;
    const char *material;
  };
  const Face faces[7] = {
      {V(0, 0, 0), V(0, 0, 1), V(1, 0, 0), "white"},  {V(0, 1, 0), V(1, 0, 0), V(0, 0, 1), "white"},
      {V(0, 0, 0), V(1, 0, 0), V(0, 1, 0), "white"},  {V(0, 0, 1), V(0, 1, 0), V(1, 0, 0), "white"},
      {V(0, 0, 0), V(0, 1, 0), V(0, 0, 1), "white"},  {V(1, 0, 0), V(0, 0, 1), V(0, 1, 0), "white"},
      {V(0.5, 0, 0), V(0, 0, 1), V(0, 1, 0), "pane"},
  };
  for (const Face &f : faces)
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j)
        b.rect(f.material, f.o + f.u * (double(i) / n) + f.v * (double(j) / n), f.u / double(n),
               f.v / double(n));
  b.write("cluster_glass");
  const Scene scene = loadScene(test::writeFile("cluster_glass.json", R"({"hrad_scene": 1,
    "geometry": [{"file": "cluster_glass.obj"}],
    "materials": {"pane": {"reflectance": 0.1, "transmittance": 0.6, "two_sided": true}}})"));
  Solver pairwise(scene, roomOptions(false));
  pairwise.solve();
  Solver clustered(scene, roomOptions(true));
  clustered.solve();
  REQUIRE(pairwise.clusterLinks().empty());
  REQUIRE(!clustered.clusterLinks().empty());
  // Some cluster links see through the pane only: every pair of their points at 0.6
  size_t throughPane = 0;
  for (const ClusterLink &l : clustered.clusterLinks())
    throughPane += std::abs(l.geometricVisibility - 0.6f) < 1e-6f ? 1 : 0;
  MESSAGE(throughPane << " of " << clustered.clusterLinks().size()
                      << " cluster links wholly through the pane");
  CHECK(throughPane > 0);
  // The far half's light, and every patch's
  const std::vector<double> a = patchPower(clustered), p = patchPower(pairwise);
  double farA = 0.0, farP = 0.0;
  for (uint32_t q = 0; q < scene.patches.size(); ++q)
    if (clustered.hierarchy()[q].centroid.x > 0.5 + 1e-9) farA += a[q], farP += p[q];
  CHECK(farP > 0.0);
  CHECK(test::relDiff(farA, farP) < 5e-3);
  CHECK(patchDifference(a, p) < 5e-3);
  CHECK(std::abs(balanceError(clustered)) < 5e-3);
}
