#include "mesh/intersect3d.h"

#include "core/box_tree.h"

#include <CGAL/Arr_segment_traits_2.h>
#include <CGAL/Box_intersection_d/Box_with_info_d.h>
#include <CGAL/Constrained_Delaunay_triangulation_2.h>
#include <CGAL/Exact_predicates_exact_constructions_kernel.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Surface_sweep_2.h>
#include <CGAL/Surface_sweep_2/Default_visitor.h>
#include <CGAL/Triangulation_face_base_with_info_2.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>
#include <CGAL/box_intersection_d.h>
#include <CGAL/intersections.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>
#include <boost/variant/get.hpp>

#include <algorithm>
#include <cmath>
#include <deque>
#include <map>

namespace hrad::mesh {

namespace {

// CGAL type choices: filtered exact predicates for the broad tests, exact constructions for the
// intersection of a candidate pair.
using Epick = CGAL::Exact_predicates_inexact_constructions_kernel;
using Epeck = CGAL::Exact_predicates_exact_constructions_kernel;
using Box = CGAL::Box_intersection_d::Box_with_info_d<double, 3, uint32_t,
                                                      CGAL::Box_intersection_d::ID_EXPLICIT>;

using Box2 = CGAL::Box_intersection_d::Box_with_info_d<double, 2, uint32_t,
                                                       CGAL::Box_intersection_d::ID_EXPLICIT>;

// Constrained Delaunay triangulation of a large face's outline in its Newell plane: vertices
// remember their index in the face (kInvalidId for a crossing of two outline edges, which a
// self-intersecting face has); faces their nesting level below the outline (odd: inside).
struct CdtVertexInfo {
  uint32_t index = kInvalidId;
};
struct CdtFaceInfo {
  int nestingLevel = -1;
};
using CdtVb = CGAL::Triangulation_vertex_base_with_info_2<CdtVertexInfo, Epick>;
using CdtFbb = CGAL::Triangulation_face_base_with_info_2<CdtFaceInfo, Epick>;
using CdtFb = CGAL::Constrained_triangulation_face_base_2<Epick, CdtFbb>;
using CdtTds = CGAL::Triangulation_data_structure_2<CdtVb, CdtFb>;
using Cdt = CGAL::Constrained_Delaunay_triangulation_2<Epick, CdtTds, CGAL::Exact_predicates_tag>;

// A surface sweep over segments that stops at the first point lying inside two of them that is
// no segment's end (a crossing). The sweep reports a point inside two segments through the
// four-argument update_event, as a new event when no segment ends there (every segment end is an
// event from the start); a segment's end on another segment (update_event with one curve) and
// overlaps (found_overlap) are touching, not crossing. Two segments crossing at a third one's end
// are not counted either: whether the sweep meets that as their crossing or as two touchings
// depends on the order it finds them in.
using SweepTraits = CGAL::Arr_segment_traits_2<Epeck>;
class CrossingVisitor
    : public CGAL::Surface_sweep_2::Default_visitor<CrossingVisitor, SweepTraits> {
  using Base = CGAL::Surface_sweep_2::Default_visitor<CrossingVisitor, SweepTraits>;

 public:
  using Event = Base::Event;
  using Subcurve = Base::Subcurve;
  using Status_line_iterator = Subcurve::Status_line_iterator;
  using X_monotone_curve_2 = SweepTraits::X_monotone_curve_2;
  using Point_2 = SweepTraits::Point_2;

  template <typename Iterator>
  void sweep(Iterator begin, Iterator end) {
    this->surface_sweep()->sweep(begin, end);
  }
  void update_event(Event *, Subcurve *, Subcurve *, bool isNew) {
    if (isNew) crossed_ = true;
  }
  void update_event(Event *, Subcurve *) {}
  void update_event(Event *, const Point_2 &, const X_monotone_curve_2 &, CGAL::Arr_curve_end,
                    bool) {}
  void update_event(Event *, const X_monotone_curve_2 &, CGAL::Arr_curve_end, bool) {}
  void update_event(Event *, const Point_2 &, bool) {}
  void found_overlap(Subcurve *, Subcurve *, Subcurve *) {}
  bool after_handle_event(Event *, Status_line_iterator, bool) {
    if (crossed_) this->surface_sweep()->stop_sweep();
    return true;
  }
  bool crossed() const { return crossed_; }

 private:
  bool crossed_ = false;
};

Box toBox(const Bounds3 &b, uint32_t index) {
  return Box(CGAL::Bbox_3(b.lo.x, b.lo.y, b.lo.z, b.hi.x, b.hi.y, b.hi.z), index);
}

bool usableBox(const Bounds3 &b) {
  return !b.empty() && isFinite(b.lo) && isFinite(b.hi);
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

// True if the segment where triangle t meets triangle o (their planes distinct: the segment lies
// on the line where the planes meet) lies on one outline edge of t. A segment of that line lies
// on the line of edge k exactly when edge k lies in o's plane, since both lines lie in t's plane:
// the same answer as the collinearity of the constructed ends with the edge, from predicates on
// the input points alone (no exact arithmetic on the constructed ends).
bool segmentOnOutline(const Epick::Triangle_3 &t, const Epick::Triangle_3 &o,
                      const std::array<bool, 3> &outline) {
  for (int k = 0; k < 3; ++k)
    if (outline[size_t(k)] && CGAL::orientation(o[0], o[1], o[2], t[k]) == CGAL::COPLANAR &&
        CGAL::orientation(o[0], o[1], o[2], t[(k + 1) % 3]) == CGAL::COPLANAR)
      return true;
  return false;
}

Vec3 toVec3(const Epeck::Point_3 &p) {
  return {CGAL::to_double(p.x()), CGAL::to_double(p.y()), CGAL::to_double(p.z())};
}

// True if triangle t lies on one side of the plane of triangle p (touching it, not crossing it)
// and meets that plane at a single vertex or along an edge that lies on its face's outline.
bool touchesOnOutline(const Epick::Triangle_3 &p, const Epick::Triangle_3 &t,
                      const std::array<bool, 3> &outline) {
  int below = 0, above = 0, on = 0, onMask = 0;
  for (int k = 0; k < 3; ++k) {
    const CGAL::Orientation o = CGAL::orientation(p[0], p[1], p[2], t[k]);
    if (o == CGAL::NEGATIVE)
      ++below;
    else if (o == CGAL::POSITIVE)
      ++above;
    else
      ++on, onMask |= 1 << k;
  }
  if (below > 0 && above > 0) return false;
  if (on == 1) return true;
  if (on != 2) return false;
  // The edge between the two vertices in the plane: edge k runs from vertex k to k + 1
  const int edge = onMask == 3 ? 0 : onMask == 6 ? 1 : 2;
  return outline[size_t(edge)];
}

// Do the interiors of two non-coplanar triangles of different faces cross? If so, piece is
// where.
bool trianglesCross(const FaceTriangle &a, const FaceTriangle &b, const CrossingFilter &matters,
                    std::array<Vec3, 2> &piece) {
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
  // A triangle that reaches the other's plane without crossing it meets that plane at one of its
  // vertices or along one of its edges only: where that is a vertex or an outline edge, the
  // intersection lies on its outline (what the exact construction below would find, at the
  // cost of exact arithmetic on points that are degenerate by construction)
  if (touchesOnOutline(ta, tb, b.outline) || touchesOnOutline(tb, ta, a.outline)) return false;
  if (matters && !matters(a, b)) return false;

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
    if (s->source() != s->target())
      return !segmentOnOutline(ta, tb, a.outline) && !segmentOnOutline(tb, ta, b.outline);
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

// Nesting levels from the infinite face across the constraints (the CGAL 5.5 example).
void markDomains(Cdt &cdt) {
  std::deque<Cdt::Edge> border;
  auto flood = [&](Cdt::Face_handle start, int level) {
    if (start->info().nestingLevel != -1) return;
    std::deque<Cdt::Face_handle> queue{start};
    while (!queue.empty()) {
      Cdt::Face_handle fh = queue.front();
      queue.pop_front();
      if (fh->info().nestingLevel != -1) continue;
      fh->info().nestingLevel = level;
      for (int i = 0; i < 3; ++i) {
        Cdt::Face_handle n = fh->neighbor(i);
        if (n->info().nestingLevel != -1) continue;
        if (cdt.is_constrained(Cdt::Edge(fh, i)))
          border.emplace_back(fh, i);
        else
          queue.push_back(n);
      }
    }
  };
  flood(cdt.infinite_face(), 0);
  while (!border.empty()) {
    Cdt::Edge e = border.front();
    border.pop_front();
    Cdt::Face_handle n = e.first->neighbor(e.second);
    if (n->info().nestingLevel == -1) flood(n, e.first->info().nestingLevel + 1);
  }
}

// The inside triangles of a CDT of the face (projected by (u, w) along `normal`); a point where
// outline edges cross is lifted back onto the face's mean plane.
void triangulateLarge(const std::vector<Vec3> &polygon, const std::vector<Vec2> &p2,
                      const Vec3 &normal, const Vec3 &u, const Vec3 &w, uint32_t face,
                      std::vector<FaceTriangle> &tris) {
  const size_t n = polygon.size();
  Cdt cdt;
  std::vector<Cdt::Vertex_handle> handles(n);
  for (size_t i = 0; i < n; ++i) {
    handles[i] = cdt.insert(Epick::Point_2(p2[i].x, p2[i].y));
    handles[i]->info().index = uint32_t(i);
  }
  for (size_t i = 0; i < n; ++i)
    if (handles[i] != handles[(i + 1) % n]) cdt.insert_constraint(handles[i], handles[(i + 1) % n]);
  markDomains(cdt);
  Vec3 centroid(0.0);
  for (const Vec3 &p : polygon) centroid += p / double(n);
  const double height = glm::dot(centroid, normal);
  auto lift = [&](const Cdt::Vertex_handle &v) {
    if (v->info().index != kInvalidId) return polygon[v->info().index];
    return v->point().x() * u + v->point().y() * w + height * normal;
  };
  for (Cdt::Face_handle f : cdt.finite_face_handles()) {
    if (f->info().nestingLevel % 2 != 1) continue;
    FaceTriangle t;
    t.face = face;
    for (int k = 0; k < 3; ++k) {
      t.v[size_t(k)] = lift(f->vertex(k));
      // Edge k runs from vertex k to k + 1: the edge opposite vertex k + 2
      t.outline[size_t(k)] = cdt.is_constrained(Cdt::Edge(f, (k + 2) % 3));
    }
    tris.push_back(t);
  }
}

// Pairs (i, j), i < j, of triangles of different faces whose boxes overlap, sorted. The
// triangles of a face with few of them join one box self-intersection, whose callback drops
// pairs within a face. The triangles of a face with many (a large polygon, whose triangles may
// all overlap: a fan, or the long triangles of co-circular vertices) are each looked up in a
// box tree over the small faces' triangles, and matched with the triangles of the other large
// faces whose boxes meet its own: its own pairs are never enumerated.
std::vector<IndexPair> otherFacePairs(const std::vector<FaceTriangle> &triangles,
                                      const std::vector<Bounds3> &boxes) {
  constexpr size_t kManyTriangles = 32;
  // The triangles grouped by face: [start, end) ranges of `order`
  std::vector<uint32_t> order(triangles.size());
  for (uint32_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(),
                   [&](uint32_t x, uint32_t y) { return triangles[x].face < triangles[y].face; });
  std::vector<Box> small;
  std::vector<std::pair<size_t, size_t>> large;
  for (size_t start = 0, end = 0; start < order.size(); start = end) {
    while (end < order.size() && triangles[order[end]].face == triangles[order[start]].face) ++end;
    if (end - start > kManyTriangles) {
      large.emplace_back(start, end);
      continue;
    }
    for (size_t k = start; k < end; ++k)
      if (usableBox(boxes[order[k]])) small.push_back(toBox(boxes[order[k]], order[k]));
  }
  std::vector<IndexPair> pairs;
  auto add = [&](uint32_t a, uint32_t b) {
    if (triangles[a].face != triangles[b].face) pairs.emplace_back(std::min(a, b), std::max(a, b));
  };
  CGAL::box_self_intersection_d(small.begin(), small.end(),
                                [&](const Box &a, const Box &b) { add(a.info(), b.info()); });
  if (!large.empty()) {
    // A large face's triangles against the small faces' triangles near each of them
    std::vector<Bounds3> smallBoxes(boxes.size());
    for (const Box &b : small) smallBoxes[b.info()] = boxes[b.info()];
    const BoxTree smallTree(smallBoxes);
    std::vector<Bounds3> largeBoxes(large.size());
    std::vector<std::vector<Box>> own(large.size());
    for (size_t l = 0; l < large.size(); ++l)
      for (size_t k = large[l].first; k < large[l].second; ++k)
        if (const uint32_t i = order[k]; usableBox(boxes[i])) {
          own[l].push_back(toBox(boxes[i], i));
          largeBoxes[l].extend(boxes[i]);
          smallTree.query(boxes[i], [&](uint32_t j) { add(i, j); });
        }
    // Large faces against each other, pair by pair of overlapping faces
    for (auto [l, m] : overlappingBoxes(largeBoxes))
      CGAL::box_intersection_d(own[l].begin(), own[l].end(), own[m].begin(), own[m].end(),
                               [&](const Box &a, const Box &b) { add(a.info(), b.info()); });
  }
  tbb::parallel_sort(pairs.begin(), pairs.end());
  return pairs;
}

}  // namespace

namespace {

// The pairs (i, j) of boxes i of `queries` and j of the tree overlapping them, with j > i when
// `above` (one pair of a set with itself), sorted: the queries are looked up in parallel blocks,
// each query's matches sorted, and the blocks joined in order
std::vector<IndexPair> treePairs(const std::vector<Bounds3> &queries, const BoxTree &tree,
                                 bool above) {
  constexpr size_t kBlock = 4096;
  const size_t blocks = (queries.size() + kBlock - 1) / kBlock;
  std::vector<std::vector<IndexPair>> found(blocks);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, blocks, 1), [&](const auto &range) {
    std::vector<uint32_t> matches;
    for (size_t block = range.begin(); block != range.end(); ++block) {
      const size_t end = std::min(queries.size(), (block + 1) * kBlock);
      for (size_t i = block * kBlock; i < end; ++i) {
        if (!usableBox(queries[i])) continue;
        matches.clear();
        tree.query(queries[i], [&](uint32_t j) {
          if (!above || j > i) matches.push_back(j);
        });
        std::sort(matches.begin(), matches.end());
        for (uint32_t j : matches) found[block].emplace_back(uint32_t(i), j);
      }
    }
  });
  size_t count = 0;
  for (const auto &f : found) count += f.size();
  std::vector<IndexPair> pairs;
  pairs.reserve(count);
  for (const auto &f : found) pairs.insert(pairs.end(), f.begin(), f.end());
  return pairs;
}

}  // namespace

// (closed boxes, as CGAL's box intersection reports them; a box tree looked up in parallel)
std::vector<IndexPair> overlappingBoxes(const std::vector<Bounds3> &bounds) {
  return treePairs(bounds, BoxTree(bounds), true);
}

std::vector<IndexPair> overlappingBoxes(const std::vector<Bounds3> &a,
                                        const std::vector<Bounds3> &b) {
  return treePairs(a, BoxTree(b), false);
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

bool outlineCrossesItself(const std::vector<Vec3> &polygon) {
  const size_t n = polygon.size();
  if (n < 4) return false;
  Vec3 normal = newellNormal(polygon), u, w;
  if (normal == Vec3(0.0)) normal = Vec3(0, 0, 1);
  planeBasis(normal, u, w);
  std::vector<Epeck::Point_2> p2;
  p2.reserve(n);
  for (const Vec3 &p : polygon) {
    if (!isFinite(p)) return false;
    p2.emplace_back(glm::dot(p, u), glm::dot(p, w));
  }
  std::vector<SweepTraits::X_monotone_curve_2> edges;
  edges.reserve(n);
  for (size_t i = 0; i < n; ++i)
    if (p2[i] != p2[(i + 1) % n]) edges.emplace_back(p2[i], p2[(i + 1) % n]);
  SweepTraits traits;
  CrossingVisitor visitor;
  CGAL::Surface_sweep_2::Surface_sweep_2<CrossingVisitor> sweep(&traits, &visitor);
  visitor.sweep(edges.begin(), edges.end());
  return visitor.crossed();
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
  if (n > kMaxEarClipFaceVertices) {
    triangulateLarge(polygon, p2, normal, u, w, face, tris);
    return tris;
  }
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

std::vector<FaceCrossing> crossingFaces(const std::vector<FaceTriangle> &triangles,
                                        const CrossingFilter &matters) {
  std::vector<Bounds3> boxes(triangles.size());
  for (size_t i = 0; i < triangles.size(); ++i) {
    const Triangle3 &t = triangles[i].v;
    if (!isFinite(t[0]) || !isFinite(t[1]) || !isFinite(t[2]) || triangle<Epick>(t).is_degenerate())
      continue;
    for (const Vec3 &p : t) boxes[i].extend(p);
  }

  const std::vector<IndexPair> pairs = otherFacePairs(triangles, boxes);

  // The pairs are tested in parallel, a block at a time, and the crossings gathered in pair
  // order: the same result for any number of threads
  std::map<IndexPair, std::vector<std::array<Vec3, 2>>> faces;
  constexpr size_t kBlock = size_t(1) << 16;
  std::vector<uint8_t> crossed;
  std::vector<std::array<Vec3, 2>> pieces;
  for (size_t start = 0; start < pairs.size(); start += kBlock) {
    const size_t count = std::min(kBlock, pairs.size() - start);
    crossed.assign(count, 0);
    pieces.resize(count);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, count, 256), [&](const auto &range) {
      for (size_t k = range.begin(); k != range.end(); ++k) {
        const FaceTriangle &a = triangles[pairs[start + k].first],
                           &b = triangles[pairs[start + k].second];
        const bool swapped = a.face > b.face;
        crossed[k] = trianglesCross(swapped ? b : a, swapped ? a : b, matters, pieces[k]);
      }
    });
    for (size_t k = 0; k < count; ++k) {
      if (!crossed[k]) continue;
      const FaceTriangle &a = triangles[pairs[start + k].first],
                         &b = triangles[pairs[start + k].second];
      faces[IndexPair(std::min(a.face, b.face), std::max(a.face, b.face))].push_back(pieces[k]);
    }
  }
  std::vector<FaceCrossing> crossings;
  for (auto &[pair, found] : faces)
    crossings.push_back({pair.first, pair.second, std::move(found)});
  return crossings;
}

double coplanarOverlapArea(const std::vector<FaceTriangle> &a, const std::vector<FaceTriangle> &b,
                           const Vec3 &n) {
  double area = 0.0;
  if (a.size() * b.size() <= 16) {
    for (const FaceTriangle &ta : a)
      for (const FaceTriangle &tb : b) area += coplanarOverlapArea(ta.v, tb.v, n);
    return area;
  }
  // Only pairs whose projections' boxes meet can overlap; the others add exactly zero, so the
  // sum in (i, j) order is the double loop's
  Vec3 u, w;
  planeBasis(glm::normalize(n), u, w);
  auto boxes = [&](const std::vector<FaceTriangle> &tris) {
    std::vector<Box2> out;
    out.reserve(tris.size());
    for (size_t i = 0; i < tris.size(); ++i) {
      double lo[2] = {HUGE_VAL, HUGE_VAL}, hi[2] = {-HUGE_VAL, -HUGE_VAL};
      for (const Vec3 &p : tris[i].v) {
        const double q[2] = {glm::dot(p, u), glm::dot(p, w)};
        for (int k = 0; k < 2; ++k) lo[k] = std::min(lo[k], q[k]), hi[k] = std::max(hi[k], q[k]);
      }
      if (std::isfinite(lo[0]) && std::isfinite(lo[1]) && std::isfinite(hi[0]) &&
          std::isfinite(hi[1]))
        out.emplace_back(CGAL::Bbox_2(lo[0], lo[1], hi[0], hi[1]), uint32_t(i));
    }
    return out;
  };
  std::vector<Box2> boxesA = boxes(a), boxesB = boxes(b);
  std::vector<IndexPair> pairs;
  CGAL::box_intersection_d(
      boxesA.begin(), boxesA.end(), boxesB.begin(), boxesB.end(),
      [&](const Box2 &x, const Box2 &y) { pairs.emplace_back(x.info(), y.info()); });
  std::sort(pairs.begin(), pairs.end());
  for (auto [i, j] : pairs) area += coplanarOverlapArea(a[i].v, b[j].v, n);
  return area;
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
