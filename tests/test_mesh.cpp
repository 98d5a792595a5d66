// Tests of mesh/: cell classification and clipping against hand-computed areas, polygon
// triangulation, and the conforming triangulation of quadtree leaves.
#include "mesh/polygon2d.h"
#include "test_util.h"

#include <doctest/doctest.h>
#include <cmath>

#include <map>
#include <set>

using namespace hrad;
using namespace hrad::mesh;

namespace {

Bounds2 box(double x0, double y0, double x1, double y1) {
  Bounds2 b;
  b.extend({x0, y0});
  b.extend({x1, y1});
  return b;
}

Ring boxRing(double x0, double y0, double x1, double y1) {
  return {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};
}

double trianglesArea(const std::vector<Triangle2> &tris) {
  double sum = 0.0;
  for (const Triangle2 &t : tris) sum += signedArea({t[0], t[1], t[2]});
  return sum;
}

void checkCcw(const std::vector<Triangle2> &tris) {
  for (const Triangle2 &t : tris) CHECK(signedArea({t[0], t[1], t[2]}) > 0.0);
}

void checkRegion(const Region &r, double expectedArea, size_t expectedRings) {
  CHECK(r.area == doctest::Approx(expectedArea).epsilon(1e-12));
  CHECK(r.rings.size() == expectedRings);
  double ringSum = 0.0;
  for (const Ring &ring : r.rings) {
    CHECK(signedArea(ring) > 0.0);
    ringSum += signedArea(ring);
  }
  CHECK(ringSum == doctest::Approx(expectedArea).epsilon(1e-12));
  CHECK(trianglesArea(r.triangles) == doctest::Approx(expectedArea).epsilon(1e-12));
  checkCcw(r.triangles);
}

// An L: the unit square [0,2]^2 minus [1,2]x[1,2]; reflex vertex at (1,1).
const Ring kL = {{0, 0}, {2, 0}, {2, 1}, {1, 1}, {1, 2}, {0, 2}};
// A U: [0,3]x[0,3] minus the slot [1,2]x[1,3].
const Ring kU = {{0, 0}, {3, 0}, {3, 3}, {2, 3}, {2, 1}, {1, 1}, {1, 3}, {0, 3}};

}  // namespace

TEST_CASE("signedArea and isConvex") {
  Ring sq = boxRing(0, 0, 2, 3);
  CHECK(signedArea(sq) == 6.0);
  Ring cw(sq.rbegin(), sq.rend());
  CHECK(signedArea(cw) == -6.0);
  CHECK(isConvex(sq));
  CHECK(isConvex(cw));
  CHECK(isConvex({{0, 0}, {1, 0}, {2, 0}, {2, 2}, {0, 2}}));  // collinear vertex
  CHECK_FALSE(isConvex(kL));
  CHECK_FALSE(isConvex(kU));
  CHECK(signedArea(kL) == 3.0);
  CHECK(signedArea(kU) == 7.0);
  // A pentagram turns one way at every vertex but winds twice
  Ring star;
  for (int i = 0; i < 5; ++i) {
    double a = 2.0 * kPi * (2 * i) / 5.0;
    star.push_back({std::cos(a), std::sin(a)});
  }
  CHECK_FALSE(isConvex(star));
}

TEST_CASE("classifyCell: inside, outside, boundary") {
  Ring sq = boxRing(0, 0, 4, 4);
  CHECK(classifyCell(box(1, 1, 2, 2), sq) == CellClass::Inside);
  CHECK(classifyCell(box(0, 0, 4, 4), sq) == CellClass::Inside);  // the polygon itself
  CHECK(classifyCell(box(5, 5, 6, 6), sq) == CellClass::Outside);
  CHECK(classifyCell(box(4, 0, 5, 1), sq) == CellClass::Outside);  // touches along an edge
  CHECK(classifyCell(box(4, 4, 5, 5), sq) == CellClass::Outside);  // touches at a corner
  CHECK(classifyCell(box(3, 3, 5, 5), sq) == CellClass::Boundary);
  CHECK(classifyCell(box(-1, -1, 5, 5), sq) == CellClass::Boundary);  // polygon inside cell

  Ring tri = {{0, 0}, {4, 0}, {0, 4}};
  CHECK(classifyCell(box(0, 0, 1, 1), tri) == CellClass::Inside);
  CHECK(classifyCell(box(2, 2, 3, 3), tri) == CellClass::Outside);  // touches the hypotenuse
  CHECK(classifyCell(box(1, 1, 3, 3), tri) == CellClass::Boundary);
  CHECK(classifyCell(box(3, 3, 4, 4), tri) == CellClass::Outside);

  // Reflex vertex: all four corners of the cell lie inside the L, but its notch cuts the cell
  Ring notch = {{0, 0}, {4, 0}, {4, 4}, {2.5, 4}, {2, 1.5}, {1.5, 4}, {0, 4}};
  Bounds2 c = box(1, 1, 3, 3);
  CHECK(classifyCell(c, notch) == CellClass::Boundary);
  CHECK(classifyCell(box(0.25, 0.25, 0.75, 1.75), kL) == CellClass::Inside);
  CHECK(classifyCell(box(1, 1, 2, 2), kL) == CellClass::Outside);  // the missing quadrant
  CHECK(classifyCell(box(0.5, 0.5, 1.5, 1.5), kL) == CellClass::Boundary);
}

TEST_CASE("clipCell: square, triangle, L and U against hand-computed areas") {
  Ring sq = boxRing(0, 0, 4, 4);
  checkRegion(clipCell(box(1, 1, 2, 2), sq), 1.0, 1);
  CHECK(clipCell(box(1, 1, 2, 2), sq).triangles.size() == 2);
  CHECK(clipCell(box(5, 5, 6, 6), sq).empty());
  CHECK(clipCell(box(4, 0, 5, 1), sq).empty());
  checkRegion(clipCell(box(3, 3, 5, 5), sq), 1.0, 1);
  checkRegion(clipCell(box(-1, -1, 5, 5), sq), 16.0, 1);

  // Triangle x + y <= 4 clipped by [1,3]^2: 4 - the corner triangle above the line (area 2)
  Ring tri = {{0, 0}, {4, 0}, {0, 4}};
  checkRegion(clipCell(box(1, 1, 3, 3), tri), 2.0, 1);
  // [0,3]^2: 9 - (1/2)(2)(2) = 7
  checkRegion(clipCell(box(0, 0, 3, 3), tri), 7.0, 1);
  // A non-dyadic triangle: x + 3y <= 1 in [0,1]^2 -> area 1/6
  checkRegion(clipCell(box(0, 0, 1, 1), {{0, 0}, {1, 0}, {0, 1.0 / 3.0}}), 1.0 / 6.0, 1);

  // L: cell [0.5,1.5]^2 overlaps three quarters
  checkRegion(clipCell(box(0.5, 0.5, 1.5, 1.5), kL), 0.75, 1);
  checkRegion(clipCell(box(-1, -1, 3, 3), kL), 3.0, 1);

  // U: a cell across the slot falls apart into two rings of 0.5 x 1 each
  Region u = clipCell(box(0.5, 1.5, 2.5, 2.5), kU);
  checkRegion(u, 1.0, 2);
  checkRegion(clipCell(box(0.5, 0.5, 2.5, 2.5), kU), 4.0 - 1.5, 1);  // minus the slot's 1 x 1.5
}

TEST_CASE("clipCell: convex polygons (the half-plane path) against a floating-point clip") {
  // Clip the cell by each edge's half-plane in doubles: an independent reference for the area
  auto referenceArea = [](const Bounds2 &cell, const Ring &poly) {
    Ring ring = boxRing(cell.lo.x, cell.lo.y, cell.hi.x, cell.hi.y), next;
    for (size_t e = 0; e < poly.size(); ++e) {
      Vec2 a = poly[e], d = poly[(e + 1) % poly.size()] - a;
      next.clear();
      for (size_t i = 0; i < ring.size(); ++i) {
        Vec2 p = ring[i], q = ring[(i + 1) % ring.size()];
        double cp = cross2(d, p - a), cq = cross2(d, q - a);
        if (cp >= 0.0) next.push_back(p);
        if ((cp > 0.0 && cq < 0.0) || (cp < 0.0 && cq > 0.0))
          next.push_back(p + (q - p) * (cp / (cp - cq)));
      }
      ring.swap(next);
    }
    return ring.size() < 3 ? 0.0 : signedArea(ring);
  };
  test::Uniform uniform(12345);
  int boundaryCells = 0;
  for (int trial = 0; trial < 200; ++trial) {
    // A convex polygon: points on an ellipse, sorted by angle, one collinear midpoint
    const int n = 3 + trial % 6;
    std::vector<double> angles;
    for (int i = 0; i < n; ++i) angles.push_back(2.0 * kPi * uniform());
    std::sort(angles.begin(), angles.end());
    Ring poly;
    for (double t : angles) poly.push_back({2.0 + 1.5 * std::cos(t), 1.0 + 0.7 * std::sin(t)});
    if (trial % 3 == 0) poly.insert(poly.begin() + 1, 0.5 * (poly[0] + poly[1]));
    if (std::abs(signedArea(poly)) < 1e-3 || !isConvex(poly)) continue;
    if (trial % 2 == 1) std::reverse(poly.begin(), poly.end());  // clockwise input
    Ring ccw = poly;
    if (signedArea(ccw) < 0.0) std::reverse(ccw.begin(), ccw.end());
    for (int c = 0; c < 8; ++c) {
      double x = 0.5 + 3.0 * uniform(), y = 0.3 * uniform(), w = 0.05 + 0.6 * uniform();
      Bounds2 cell = box(x, y, x + w, y + w);
      if (classifyCell(cell, ccw) != CellClass::Boundary) continue;
      ++boundaryCells;
      Region r = clipCell(cell, poly);
      double expected = referenceArea(cell, ccw);
      CAPTURE(trial);
      CAPTURE(c);
      if (expected < 1e-12 * cell.area()) {
        CHECK(r.empty());
        continue;
      }
      REQUIRE(r.rings.size() == 1);
      // Every vertex a finite point of the cell (a crossing built within rounding of its line
      // must not come out as 0/0)
      for (const Vec2 &v : r.rings[0]) {
        CHECK(std::isfinite(v.x));
        CHECK(std::isfinite(v.y));
        CHECK(v.x >= cell.lo.x);
        CHECK(v.x <= cell.hi.x);
        CHECK(v.y >= cell.lo.y);
        CHECK(v.y <= cell.hi.y);
      }
      CHECK(r.area == doctest::Approx(expected).epsilon(1e-12));
      CHECK(signedArea(r.rings[0]) > 0.0);
      checkCcw(r.triangles);
      CHECK(trianglesArea(r.triangles) == doctest::Approx(r.area).epsilon(1e-12));
    }
  }
  CHECK(boundaryCells > 100);
}

TEST_CASE("clipCell: quadtree cells of a polygon's bounding box, at two scales") {
  // Halvings of the bounding box put the polygon's vertices exactly on the cells' sides and
  // corners, where points built on one edge lie on the next: the children of every cut cell
  // must partition it, and a copy scaled by 1000 must give the same rings
  const std::vector<Ring> polys = {
      {{552.8, 0.0}, {0.0, 0.0}, {0.0, 559.2}, {549.6, 559.2}},  // the Cornell box floor
      {{0.0, 0.0}, {4.0, 0.0}, {0.0, 3.0}},                      // a vertex at each corner
      {{1.0, 0.0}, {3.0, 0.0}, {4.0, 2.0}, {3.0, 4.0}, {1.0, 4.0}, {0.0, 2.0}},  // a hexagon
  };
  for (const Ring &poly : polys) {
    Bounds2 bounds;
    for (const Vec2 &p : poly) bounds.extend(p);
    std::vector<Bounds2> cells{bounds};
    int cut = 0;
    for (int level = 0; level < 5; ++level) {
      std::vector<Bounds2> next;
      for (const Bounds2 &c : cells) {
        const Vec2 m = c.center();
        const Bounds2 children[4] = {box(c.lo.x, c.lo.y, m.x, m.y), box(m.x, c.lo.y, c.hi.x, m.y),
                                     box(c.lo.x, m.y, m.x, c.hi.y), box(m.x, m.y, c.hi.x, c.hi.y)};
        const Region parent = clipCell(c, poly);
        double sum = 0.0;
        for (const Bounds2 &child : children) {
          const Region r = clipCell(child, poly);
          if (r.empty()) continue;
          sum += r.area;
          next.push_back(child);
          if (classifyCell(child, poly) != CellClass::Boundary) continue;
          ++cut;
          // The same cell and polygon scaled by 1000
          Ring scaled;
          for (const Vec2 &p : poly) scaled.push_back(1000.0 * p);
          const Region big = clipCell(box(1000.0 * child.lo.x, 1000.0 * child.lo.y,
                                          1000.0 * child.hi.x, 1000.0 * child.hi.y),
                                      scaled);
          REQUIRE(big.rings.size() == r.rings.size());
          for (size_t k = 0; k < r.rings.size(); ++k) {
            REQUIRE(big.rings[k].size() == r.rings[k].size());
            for (size_t v = 0; v < r.rings[k].size(); ++v)
              CHECK(glm::length(big.rings[k][v] - 1000.0 * r.rings[k][v]) <=
                    1e-12 * 1000.0 * std::max(bounds.size().x, bounds.size().y));
          }
          CHECK(big.area == doctest::Approx(1e6 * r.area).epsilon(1e-12));
          CHECK(trianglesArea(r.triangles) == doctest::Approx(r.area).epsilon(1e-12));
        }
        if (!parent.empty()) CHECK(sum == doctest::Approx(parent.area).epsilon(1e-12));
      }
      cells.swap(next);
    }
    CHECK(cut > 20);
  }
}

TEST_CASE("clipCell: slivers below 1e-12 of the cell area count as empty") {
  Ring thin = {{0, 0}, {1, 0}, {1, 1e-14}, {0, 1e-14}};
  CHECK(clipCell(box(0, -0.5, 1, 0.5), thin).empty());
}

TEST_CASE("triangulatePolygon: area and orientation") {
  std::vector<Ring> rings = {boxRing(0, 0, 2, 3),
                             {{0, 0}, {4, 0}, {0, 4}},
                             kL,
                             kU,
                             {{0, 0}, {4, 0}, {4, 4}, {2.5, 4}, {2, 1.5}, {1.5, 4}, {0, 4}}};
  // A comb with three teeth
  rings.push_back({{0, 0},
                   {5, 0},
                   {5, 3},
                   {4, 3},
                   {4, 1},
                   {3, 1},
                   {3, 3},
                   {2, 3},
                   {2, 1},
                   {1, 1},
                   {1, 3},
                   {0, 3}});
  for (const Ring &r : rings) {
    std::vector<Triangle2> tris = triangulatePolygon(r);
    CHECK(tris.size() >= r.size() - 2);
    CHECK(trianglesArea(tris) == doctest::Approx(signedArea(r)).epsilon(1e-12));
    checkCcw(tris);
  }
  // Clockwise input still yields CCW triangles
  Ring cw(kL.rbegin(), kL.rend());
  checkCcw(triangulatePolygon(cw));
}

namespace {

// One big square [0,2]^2 next to four small ones in [2,4]x[0,2]: vertices (2,1) hang on the big
// square's right edge.
std::vector<Region> quadtreeLeaves() {
  std::vector<Region> leaves;
  auto add = [&](double x0, double y0, double x1, double y1) {
    Region r;
    r.rings.push_back(boxRing(x0, y0, x1, y1));
    r.area = (x1 - x0) * (y1 - y0);
    leaves.push_back(r);
  };
  add(0, 0, 2, 2);
  add(2, 0, 3, 1);
  add(3, 0, 4, 1);
  add(2, 1, 3, 2);
  add(3, 1, 4, 2);
  // A clipped leaf above the big square (triangle part of a cell) sharing edge (0,2)-(2,2)
  Region t;
  t.rings.push_back({{0, 2}, {2, 2}, {0, 3}});
  t.area = 1.0;
  leaves.push_back(t);
  return leaves;
}

}  // namespace

TEST_CASE("triangulateLeaves: conforming, no T-junctions, area of the union") {
  std::vector<Region> leaves = quadtreeLeaves();
  LeafTriangulation lt = triangulateLeaves(leaves);
  REQUIRE(lt.triangles.size() == lt.triangleLeaf.size());

  // Area, orientation and per-leaf area
  std::vector<double> leafArea(leaves.size(), 0.0);
  double total = 0.0;
  for (size_t t = 0; t < lt.triangles.size(); ++t) {
    const auto &tri = lt.triangles[t];
    double a = signedArea({lt.vertices[tri[0]], lt.vertices[tri[1]], lt.vertices[tri[2]]});
    CHECK(a > 0.0);
    total += a;
    REQUIRE(lt.triangleLeaf[t] < leaves.size());
    leafArea[lt.triangleLeaf[t]] += a;
  }
  CHECK(total == doctest::Approx(9.0).epsilon(1e-12));
  for (size_t l = 0; l < leaves.size(); ++l)
    CHECK(leafArea[l] == doctest::Approx(leaves[l].area).epsilon(1e-12));

  // The hanging vertex (2,1) is a vertex of the triangulation
  bool found = false;
  for (const Vec2 &v : lt.vertices) found |= v == Vec2(2, 1);
  CHECK(found);

  // Every edge is shared by exactly two triangles (opposite directions) or lies on the outer
  // boundary of the union (one triangle)
  std::map<std::pair<uint32_t, uint32_t>, int> directed;
  for (const auto &tri : lt.triangles)
    for (int i = 0; i < 3; ++i) directed[{tri[i], tri[(i + 1) % 3]}]++;
  Ring outline = {{0, 0}, {4, 0}, {4, 2}, {2, 2}, {0, 3}};
  auto onOutline = [&](const Vec2 &a, const Vec2 &b) {
    for (size_t i = 0; i < outline.size(); ++i) {
      Vec2 p = outline[i], q = outline[(i + 1) % outline.size()];
      if (std::abs(cross2(q - p, a - p)) < 1e-12 && std::abs(cross2(q - p, b - p)) < 1e-12)
        return true;
    }
    return false;
  };
  for (const auto &[edge, count] : directed) {
    CHECK(count == 1);
    bool twin = directed.count({edge.second, edge.first}) > 0;
    if (!twin) CHECK(onOutline(lt.vertices[edge.first], lt.vertices[edge.second]));
  }

  // No vertex lies in the interior of any triangle edge
  for (const auto &tri : lt.triangles)
    for (int i = 0; i < 3; ++i) {
      Vec2 a = lt.vertices[tri[i]], b = lt.vertices[tri[(i + 1) % 3]];
      for (uint32_t v = 0; v < lt.vertices.size(); ++v) {
        if (v == tri[i] || v == tri[(i + 1) % 3]) continue;
        Vec2 p = lt.vertices[v];
        bool collinear = std::abs(cross2(b - a, p - a)) < 1e-12;
        double s = glm::dot(p - a, b - a) / glm::dot(b - a, b - a);
        CHECK_FALSE((collinear && s > 0.0 && s < 1.0));
      }
    }
}

TEST_CASE("triangulateLeaves: vertices equal up to 1e-12 relative are merged") {
  std::vector<Region> leaves = quadtreeLeaves();
  leaves[1].rings[0][0] += Vec2(1e-13, -1e-13);  // (2,0) perturbed in one leaf only
  LeafTriangulation lt = triangulateLeaves(leaves);
  size_t near = 0;
  for (const Vec2 &v : lt.vertices) near += glm::length(v - Vec2(2, 0)) < 1e-9;
  CHECK(near == 1);
  double total = 0.0;
  for (const auto &tri : lt.triangles)
    total += signedArea({lt.vertices[tri[0]], lt.vertices[tri[1]], lt.vertices[tri[2]]});
  CHECK(total == doctest::Approx(9.0).epsilon(1e-9));
}

namespace {

// The U clipped by a 4x4 grid of cells of size 0.75
std::vector<Region> uLeaves() {
  std::vector<Region> leaves;
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x) {
      Region r = clipCell(box(x * 0.75, y * 0.75, (x + 1) * 0.75, (y + 1) * 0.75), kU);
      if (!r.empty()) leaves.push_back(r);
    }
  return leaves;
}

}  // namespace

TEST_CASE("triangulateLeaves: leaves from clipCell of a non-convex patch") {
  std::vector<Region> leaves = uLeaves();
  double leafSum = 0.0;
  for (const Region &r : leaves) leafSum += r.area;
  CHECK(leafSum == doctest::Approx(7.0).epsilon(1e-12));
  LeafTriangulation lt = triangulateLeaves(leaves);
  double total = 0.0;
  for (const auto &tri : lt.triangles) {
    double a = signedArea({lt.vertices[tri[0]], lt.vertices[tri[1]], lt.vertices[tri[2]]});
    CHECK(a > 0.0);
    total += a;
  }
  CHECK(total == doctest::Approx(7.0).epsilon(1e-12));
}

TEST_CASE("mesh functions are deterministic") {
  auto run = [] {
    LeafTriangulation lt = triangulateLeaves(uLeaves());
    std::vector<Triangle2> tris = triangulatePolygon(kU);
    Region u = clipCell(box(0.5, 1.5, 2.5, 2.5), kU);
    return std::make_tuple(lt.vertices, lt.triangles, lt.triangleLeaf, tris.size(), u.rings);
  };
  auto a = run();
  auto b = run();
  CHECK(std::get<0>(a) == std::get<0>(b));
  CHECK(std::get<1>(a) == std::get<1>(b));
  CHECK(std::get<2>(a) == std::get<2>(b));
  CHECK(std::get<3>(a) == std::get<3>(b));
  CHECK(std::get<4>(a) == std::get<4>(b));
}
