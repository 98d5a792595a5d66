// 3D face-pair geometry for model validation (hrad check), implemented with CGAL; no CGAL type
// appears in this header.
//
// A face is an input polygon of the scene, possibly non-planar or non-convex, cut into triangles
// by triangulateFace. Each triangle remembers which of its edges lie on the face's outline, so
// that touching along outlines (shared edges, a box's edge resting on the floor) can be told
// apart from faces whose interiors cross. Coordinates are scene units; the crossing test uses
// exact predicates and constructions, so its answer does not depend on a tolerance.
#pragma once

#include "core/math.h"

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <utility>
#include <vector>

namespace hrad::mesh {

using Triangle3 = std::array<Vec3, 3>;
using IndexPair = std::pair<uint32_t, uint32_t>;

// One triangle of a face. Edge k runs from v[k] to v[(k + 1) % 3]; outline[k] is false for a
// diagonal that the triangulation added inside the face.
struct FaceTriangle {
  Triangle3 v;
  uint32_t face = 0;  // the caller's face id
  std::array<bool, 3> outline{true, true, true};
};

// Pairs (i, j), i < j, of boxes that overlap or touch (a box tree looked up in parallel). Empty
// boxes never overlap. Sorted.
std::vector<IndexPair> overlappingBoxes(const std::vector<Bounds3> &boxes);

// Pairs (i, j) with a[i] and b[j] overlapping or touching. Sorted.
std::vector<IndexPair> overlappingBoxes(const std::vector<Bounds3> &a,
                                        const std::vector<Bounds3> &b);

// Faces with more vertices than this are triangulated by the CDT (O(n log n), well-shaped
// triangles whose boxes overlap only their neighbours'); smaller ones by ear clipping, whose
// fans of a convex n-gon would all overlap at the fan's apex.
inline constexpr size_t kMaxEarClipFaceVertices = 64;

// Triangles covering a polygon (3D, any number of vertices >= 3) in the plane of its Newell
// normal: by ear clipping up to 64 vertices, falling back to a fan where no ear is found
// (self-intersecting input); above, by a constrained Delaunay triangulation of the outline
// (O(n log n); a self-intersecting outline gets vertices where its edges cross, on the face's
// mean plane, and the even-odd rule decides inside). Every returned triangle carries `face`.
// Triangles of zero area are kept: callers may skip them.
std::vector<FaceTriangle> triangulateFace(const std::vector<Vec3> &polygon, uint32_t face);

// True if two edges of the polygon (3D, seen in the plane of its Newell normal as
// triangulateFace sees it) cross at a point that is none of the polygon's vertices: where a
// triangulation of the outline must add a vertex. Touching is not crossing: a vertex used twice,
// a vertex on another edge, edges overlapping along a line (nor are two edges crossing at a
// third edge's end). Exact predicates and constructions on the projected points;
// a sweep line (CGAL's surface sweep) stopped at the first crossing, so O(n log n) time and O(n)
// memory however many crossings there are (a star polygon of n vertices has n^2 / 8).
bool outlineCrossesItself(const std::vector<Vec3> &polygon);

// Two faces whose interiors cross, with the pieces of their intersection that do (segments, or
// points with p[0] == p[1], rounded to doubles).
struct FaceCrossing {
  uint32_t a = 0, b = 0;  // a < b
  std::vector<std::array<Vec3, 2>> pieces;
};

// Pairs of faces whose interiors cross: some point lies in the relative interior of both faces
// and the faces are not coplanar there. Touching at outline edges or vertices, or a face's
// outline resting on another face, is not a crossing; coplanar overlaps are not either (see
// coplanarOverlapArea). Triangles of the same face are never paired. Sorted by (a, b).
//
// `matters`, if given, is asked about each pair of triangles (of faces a < b, in that order) that
// meet in a segment or point off their common plane, before that intersection is constructed
// exactly (the costly step): a pair for which it returns false is taken as not crossing. It is
// called from several threads at once. The pairs are tested in parallel (TBB); the result is the
// same for any number of threads.
using CrossingFilter = std::function<bool(const FaceTriangle &, const FaceTriangle &)>;
std::vector<FaceCrossing> crossingFaces(const std::vector<FaceTriangle> &triangles,
                                        const CrossingFilter &matters = {});

// Area of the overlap of two triangles after projecting both onto the plane with unit normal n
// (use it for triangles that lie in nearly the same plane). Orientation does not matter.
double coplanarOverlapArea(const Triangle3 &a, const Triangle3 &b, const Vec3 &n);

// The sum of coplanarOverlapArea over all pairs of a triangle of a and one of b (pairs whose
// projections' boxes are apart are skipped: they add nothing).
double coplanarOverlapArea(const std::vector<FaceTriangle> &a, const std::vector<FaceTriangle> &b,
                           const Vec3 &n);

// Unit normal of a polygon by Newell's method (zero vector if the polygon has no area).
Vec3 newellNormal(const std::vector<Vec3> &polygon);

}  // namespace hrad::mesh
