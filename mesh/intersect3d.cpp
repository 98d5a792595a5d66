#include "mesh/intersect3d.h"

#include <CGAL/Box_intersection_d/Box_with_info_d.h>
#include <CGAL/Exact_predicates_exact_constructions_kernel.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/box_intersection_d.h>
#include <CGAL/intersections.h>

#include <boost/variant/get.hpp>

#include <algorithm>
#include <cmath>
#include <map>

namespace hrad::mesh {

namespace {

// CGAL type choices: filtered exact predicates for the broad tests, exact constructions for the
// intersection of a candidate pair.
using Epick = CGAL::Exact_predicates_inexact_constructions_kernel;
using Epeck = CGAL::Exact_predicates_exact_constructions_kernel;
using Box = CGAL::Box_intersection_d::Box_with_info_d<double, 3, uint32_t,
                                                      CGAL::Box_intersection_d::ID_EXPLICIT>;

Box toBox(const Bounds3 &b, uint32_t index) {
  return Box(CGAL::Bbox_3(b.lo.x, b.lo.y, b.lo.z, b.hi.x, b.hi.y, b.hi.z), index);
}

bool usableBox(const Bounds3 &b) {
  return !b.empty() && isFinite(b.lo) && isFinite(b.hi);
}

std::vector<Box> toBoxes(const std::vector<Bounds3> &bounds) {
  std::vector<Box> boxes;
  boxes.reserve(bounds.size());
  for (size_t i = 0; i < bounds.size(); ++i)
    if (usableBox(bounds[i])) boxes.push_back(toBox(bounds[i], uint32_t(i)));
  return boxes;
}

template <typename K>
typename K::Point_3 point(const Vec3 &p) {
  return typename K::Point_3(p.x, p.y, p.z);
}

template <typename K>
typename K::Triangle_3 triangle(const Triangle3 &t) {
  return typename K::Triangle_3(point<K>(t[0]), point<K>(t[1]), point<K>(t[2]));
}

// True if p (known to lie in triangle t) lies on t's face outline: at a vertex or on an outline
// edge.
bool onOutline(const Epeck::Point_3 &p, const std::array<Epeck::Point_3, 3> &t,
               const std::array<bool, 3> &outline) {
  for (int k = 0; k < 3; ++k) {
    if (p == t[k]) return true;
    if (outline[k] && CGAL::collinear(t[k], t[(k + 1) % 3], p)) return true;
  }
  return false;
}

// True if segment s (known to lie in triangle t) lies on one outline edge of t.
bool onOutline(const Epeck::Segment_3 &s, const std::array<Epeck::Point_3, 3> &t,
               const std::array<bool, 3> &outline) {
  for (int k = 0; k < 3; ++k) {
    if (!outline[k]) continue;
    const auto &a = t[k], &b = t[(k + 1) % 3];
    if (CGAL::collinear(a, b, s.source()) && CGAL::collinear(a, b, s.target())) return true;
  }
  return false;
}

Vec3 toVec3(const Epeck::Point_3 &p) {
  return {CGAL::to_double(p.x()), CGAL::to_double(p.y()), CGAL::to_double(p.z())};
}

// Do the interiors of two non-coplanar triangles of different faces cross? If so, piece is
// where.
bool trianglesCross(const FaceTriangle &a, const FaceTriangle &b, std::array<Vec3, 2> &piece) {
  Epick::Triangle_3 ta = triangle<Epick>(a.v), tb = triangle<Epick>(b.v);

  // Shared vertices (the common case of neighbours in a mesh) decide with predicates only
  int sharedA[3], sharedB[3], nShared = 0;
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k)
      if (a.v[i] == b.v[k]) sharedA[nShared] = i, sharedB[nShared++] = k;
  if (nShared == 3) return false;
  if (nShared == 2) {
    // Non-coplanar triangles on a common edge meet in that edge only
    int third = 3 - sharedB[0] - sharedB[1];
    if (CGAL::coplanar(ta[0], ta[1], ta[2], tb[third])) return false;
    auto edgeIndex = [](int i, int j) { return j == (i + 1) % 3 ? i : j; };
    piece = {a.v[sharedA[0]], a.v[sharedA[1]]};
    return !a.outline[edgeIndex(sharedA[0], sharedA[1])] &&
           !b.outline[edgeIndex(sharedB[0], sharedB[1])];
  }
  if (nShared == 1) {
    // They meet only at the common vertex unless the edge opposite it in one triangle reaches the
    // other triangle (the intersection is a segment from that vertex to such an edge)
    int i = sharedA[0], k = sharedB[0];
    Epick::Segment_3 oppositeA(ta[(i + 1) % 3], ta[(i + 2) % 3]);
    Epick::Segment_3 oppositeB(tb[(k + 1) % 3], tb[(k + 2) % 3]);
    if (!CGAL::do_intersect(oppositeA, tb) && !CGAL::do_intersect(oppositeB, ta)) return false;
  } else if (!CGAL::do_intersect(ta, tb)) {
    return false;
  }
  if (CGAL::coplanar(ta[0], ta[1], ta[2], tb[0]) && CGAL::coplanar(ta[0], ta[1], ta[2], tb[1]) &&
      CGAL::coplanar(ta[0], ta[1], ta[2], tb[2]))
    return false;

  // General position: construct the intersection exactly and compare it with the outlines
  std::array<Epeck::Point_3, 3> pa{point<Epeck>(a.v[0]), point<Epeck>(a.v[1]),
                                   point<Epeck>(a.v[2])};
  std::array<Epeck::Point_3, 3> pb{point<Epeck>(b.v[0]), point<Epeck>(b.v[1]),
                                   point<Epeck>(b.v[2])};
  auto result = CGAL::intersection(Epeck::Triangle_3(pa[0], pa[1], pa[2]),
                                   Epeck::Triangle_3(pb[0], pb[1], pb[2]));
  if (!result) return false;
  if (const auto *p = boost::get<Epeck::Point_3>(&*result)) {
    piece = {toVec3(*p), toVec3(*p)};
    return !onOutline(*p, pa, a.outline) && !onOutline(*p, pb, b.outline);
  }
  if (const auto *s = boost::get<Epeck::Segment_3>(&*result)) {
    piece = {toVec3(s->source()), toVec3(s->target())};
    return !onOutline(*s, pa, a.outline) && !onOutline(*s, pb, b.outline);
  }
  return false;
}

// Orthonormal basis (u, w) of the plane with normal n.
void planeBasis(const Vec3 &n, Vec3 &u, Vec3 &w) {
  Vec3 axis = std::abs(n.x) < 0.9 ? Vec3(1, 0, 0) : Vec3(0, 1, 0);
  u = glm::normalize(glm::cross(n, axis));
  w = glm::cross(n, u);
}

double signedArea2(const std::vector<Vec2> &ring) {
  double a = 0.0;
  for (size_t i = 0, n = ring.size(); i < n; ++i) a += cross2(ring[i], ring[(i + 1) % n]);
  return 0.5 * a;
}

// Clips a convex polygon by the half-plane left of the directed line a -> b.
std::vector<Vec2> clipLeft(const std::vector<Vec2> &poly, const Vec2 &a, const Vec2 &b) {
  std::vector<Vec2> out;
  const Vec2 d = b - a;
  for (size_t i = 0, n = poly.size(); i < n; ++i) {
    const Vec2 &p = poly[i], &q = poly[(i + 1) % n];
    double sp = cross2(d, p - a), sq = cross2(d, q - a);
    if (sp >= 0.0) out.push_back(p);
    if ((sp >= 0.0) != (sq >= 0.0)) out.push_back(p + (q - p) * (sp / (sp - sq)));
  }
  return out;
}

bool inTriangle2(const Vec2 &p, const Vec2 &a, const Vec2 &b, const Vec2 &c) {
  return cross2(b - a, p - a) >= 0.0 && cross2(c - b, p - b) >= 0.0 && cross2(a - c, p - c) >= 0.0;
}

}  // namespace

std::vector<IndexPair> overlappingBoxes(const std::vector<Bounds3> &bounds) {
  std::vector<Box> boxes = toBoxes(bounds);
  std::vector<IndexPair> pairs;
  CGAL::box_self_intersection_d(boxes.begin(), boxes.end(), [&](const Box &a, const Box &b) {
    pairs.emplace_back(std::min(a.info(), b.info()), std::max(a.info(), b.info()));
  });
  std::sort(pairs.begin(), pairs.end());
  return pairs;
}

std::vector<IndexPair> overlappingBoxes(const std::vector<Bounds3> &a,
                                        const std::vector<Bounds3> &b) {
  std::vector<Box> boxesA = toBoxes(a), boxesB = toBoxes(b);
  std::vector<IndexPair> pairs;
  CGAL::box_intersection_d(
      boxesA.begin(), boxesA.end(), boxesB.begin(), boxesB.end(),
      [&](const Box &x, const Box &y) { pairs.emplace_back(x.info(), y.info()); });
  std::sort(pairs.begin(), pairs.end());
  return pairs;
}

Vec3 newellNormal(const std::vector<Vec3> &polygon) {
  Vec3 n(0.0);
  for (size_t i = 0, count = polygon.size(); i < count; ++i) {
    const Vec3 &a = polygon[i], &b = polygon[(i + 1) % count];
    n += Vec3((a.y - b.y) * (a.z + b.z), (a.z - b.z) * (a.x + b.x), (a.x - b.x) * (a.y + b.y));
  }
  double len = glm::length(n);
  return len > 0.0 && std::isfinite(len) ? n / len : Vec3(0.0);
}

std::vector<FaceTriangle> triangulateFace(const std::vector<Vec3> &polygon, uint32_t face) {
  std::vector<FaceTriangle> tris;
  const size_t n = polygon.size();
  if (n < 3) return tris;

  auto emit = [&](size_t i, size_t j, size_t k) {
    FaceTriangle t;
    t.v = {polygon[i], polygon[j], polygon[k]};
    t.face = face;
    auto isOutline = [n](size_t p, size_t q) { return (p + 1) % n == q || (q + 1) % n == p; };
    t.outline = {isOutline(i, j), isOutline(j, k), isOutline(k, i)};
    tris.push_back(t);
  };
  if (n == 3) {
    emit(0, 1, 2);
    return tris;
  }

  // Project onto the Newell plane, counter-clockwise
  Vec3 normal = newellNormal(polygon), u, w;
  if (normal == Vec3(0.0)) normal = Vec3(0, 0, 1);
  planeBasis(normal, u, w);
  std::vector<Vec2> p2(n);
  for (size_t i = 0; i < n; ++i) p2[i] = {glm::dot(polygon[i], u), glm::dot(polygon[i], w)};
  std::vector<size_t> ring(n);
  for (size_t i = 0; i < n; ++i) ring[i] = i;
  if (signedArea2(p2) < 0.0) std::reverse(ring.begin(), ring.end());

  // Ear clipping; a fan of what is left when no ear exists
  while (ring.size() > 3) {
    const size_t m = ring.size();
    bool clipped = false;
    for (size_t e = 0; e < m && !clipped; ++e) {
      size_t ia = ring[(e + m - 1) % m], ib = ring[e], ic = ring[(e + 1) % m];
      const Vec2 &a = p2[ia], &b = p2[ib], &c = p2[ic];
      if (cross2(b - a, c - b) <= 0.0) continue;
      bool empty = true;
      for (size_t r = 0; r < m && empty; ++r) {
        size_t ir = ring[r];
        if (ir == ia || ir == ib || ir == ic) continue;
        if (inTriangle2(p2[ir], a, b, c)) empty = false;
      }
      if (!empty) continue;
      emit(ia, ib, ic);
      ring.erase(ring.begin() + long(e));
      clipped = true;
    }
    if (!clipped) {
      for (size_t e = 1; e + 1 < ring.size(); ++e) emit(ring[0], ring[e], ring[e + 1]);
      return tris;
    }
  }
  emit(ring[0], ring[1], ring[2]);
  return tris;
}

std::vector<FaceCrossing> crossingFaces(const std::vector<FaceTriangle> &triangles) {
  std::vector<Bounds3> boxes(triangles.size());
  for (size_t i = 0; i < triangles.size(); ++i) {
    const Triangle3 &t = triangles[i].v;
    if (!isFinite(t[0]) || !isFinite(t[1]) || !isFinite(t[2]) || triangle<Epick>(t).is_degenerate())
      continue;
    for (const Vec3 &p : t) boxes[i].extend(p);
  }

  std::map<IndexPair, std::vector<std::array<Vec3, 2>>> faces;
  std::array<Vec3, 2> piece;
  for (auto [i, j] : overlappingBoxes(boxes)) {
    const FaceTriangle &a = triangles[i], &b = triangles[j];
    if (a.face == b.face) continue;
    bool swapped = a.face > b.face;
    if (!trianglesCross(swapped ? b : a, swapped ? a : b, piece)) continue;
    faces[IndexPair(std::min(a.face, b.face), std::max(a.face, b.face))].push_back(piece);
  }
  std::vector<FaceCrossing> crossings;
  for (auto &[pair, pieces] : faces) crossings.push_back({pair.first, pair.second, pieces});
  return crossings;
}

double coplanarOverlapArea(const Triangle3 &a, const Triangle3 &b, const Vec3 &n) {
  Vec3 u, w;
  planeBasis(glm::normalize(n), u, w);
  auto project = [&](const Triangle3 &t) {
    std::vector<Vec2> r{{glm::dot(t[0], u), glm::dot(t[0], w)},
                        {glm::dot(t[1], u), glm::dot(t[1], w)},
                        {glm::dot(t[2], u), glm::dot(t[2], w)}};
    if (signedArea2(r) < 0.0) std::swap(r[1], r[2]);
    return r;
  };
  std::vector<Vec2> pa = project(a), pb = project(b);
  if (std::abs(signedArea2(pa)) == 0.0 || std::abs(signedArea2(pb)) == 0.0) return 0.0;
  std::vector<Vec2> clip = pa;
  for (int k = 0; k < 3 && clip.size() >= 3; ++k) clip = clipLeft(clip, pb[k], pb[(k + 1) % 3]);
  return clip.size() >= 3 ? std::max(0.0, signedArea2(clip)) : 0.0;
}

}  // namespace hrad::mesh
