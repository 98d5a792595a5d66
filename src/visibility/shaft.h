// Shaft culling (Haines and Wallace 1994, with the exact hull of two polygons): which patches of
// the scene may block a segment between two planar polygons, decided without rays.
//
// The segments between points of two convex planar polygons A and B fill their convex hull. That
// hull is bounded by the polygons' own planes and by one plane through each edge of either
// polygon, turned about the edge until it touches the other polygon. A patch is outside the hull
// when all its vertices are on or beyond one of those planes, or beyond a face of the pair's
// bounding box; a bounding-volume hierarchy over the patches rejects whole groups the same way.
// The patches left are the pair's occluders. When there are none, nothing blocks a segment between
// interior points of A and B: the visibility is exactly 1, with no rays. Touching counts as outside
// (a wall along the edge of a floor cell blocks nothing between the cell and the ceiling); so does
// a patch that reaches into the hull by less than kTouch of the scene's extent.
//
// The test is conservative: a patch on the inner side of every one of those planes may still miss
// the hull (near its edges), and a polygon partly behind the other's plane is first cut to the part
// in front, where the segments of positive kernel weight lie. A patch listed may block; one not
// listed cannot. Sub-polygons of A and B lie in the same hull, so the occluders of a pair split
// from A and B are among A and B's: testing only those (`among`) is exact, and a pair split from
// one without occluders has none.
#pragma once

#include "core/math.h"
#include "scene/scene.h"

#include <cstdint>
#include <span>
#include <vector>

namespace hrad {

struct Segment {
  Vec3 from, to;
};

// Up to kSize segments a + t d, t in [0, 1], by coordinate: the layout the listed test runs on
// (ShaftCuller::openSegments), filled by the caller or from Segments; the test keeps the range
// of t left once the ends are pulled in.
struct SegmentBlock {
  static constexpr size_t kSize = 64;
  size_t n = 0;
  double ax[kSize], ay[kSize], az[kSize], dx[kSize], dy[kSize], dz[kSize];
  double tmin[kSize], tmax[kSize];
};

class ShaftCuller {
 public:
  // Over the patches Embree traces (two-sided faces' reversed copies are left out: the front
  // copy blocks light on both sides).
  explicit ShaftCuller(const Scene &scene);

  // The patches that may meet the interior of the hull of the parts of polygons a and b in
  // front of each other's plane (a, b: the outlines of one element each, several rings taken
  // together by their convex hull; na, nb: their unit normals), as occluder ids in `out`: when
  // there are none, nothing blocks a segment between interior points of a and b. `among`: the
  // only ids to test (the occluders of a pair a and b were split from), or null for all. Returns
  // false, with `out` empty, when nothing could be decided (a polygon without area in front of
  // the other): any patch may then block.
  bool occluders(std::span<const std::vector<Vec3>> a, const Vec3 &na,
                 std::span<const std::vector<Vec3>> b, const Vec3 &nb,
                 const std::span<const uint32_t> *among, std::vector<uint32_t> &out) const;
  // The patch of an occluder id.
  uint32_t patchOf(uint32_t occluder) const;

  // 1 for each segment that misses every listed occluder, else 0, its ends pulled in by `shrink`
  // (scene units) as Visibility's rays are. Exact, in double precision, against the patches'
  // convex pieces (the patch when convex, else its triangles); a point within kTouch of an edge
  // counts as inside, so a segment through an edge two patches share is blocked. For segments
  // between two elements, `ids` their occluders: no patch left out can block them.
  void segmentsVisible(std::span<const uint32_t> ids, std::span<const Segment> segments,
                       double shrink, std::span<uint8_t> out) const;
  // segmentsVisible over one block: open[s] 1 (as a double) where segment s misses every listed
  // occluder, else 0.
  void openSegments(std::span<const uint32_t> ids, SegmentBlock &block, double shrink,
                    double *open) const;
  // How many convex pieces segmentsVisible tests per segment for these occluders.
  size_t pieceCount(std::span<const uint32_t> ids) const;

  // Tolerance of "on or beyond a plane", relative to the scene's extent.
  static constexpr double kTouch = 1e-9;

 private:
  struct Node {
    Bounds3 box;
    uint32_t first = 0;  // leaf: first patch in order_; inner: index of the first child
    uint32_t count = 0;  // leaf: patches; inner: 0 (the second child follows the first's subtree)
    uint32_t second = 0;
  };
  uint32_t build(uint32_t begin, uint32_t end, std::vector<Bounds3> &boxes,
                 std::vector<Vec3> &centers);

  std::vector<Node> nodes_;
  std::vector<uint32_t> order_;        // patches, grouped by leaf
  std::vector<uint32_t> vertexStart_;  // per entry of order_: its vertices in vertices_
  std::vector<Vec3> vertices_;         // the patches' vertices, as Embree traces them
  // Convex pieces per entry of order_ (pieces_[pieceStart_[i]] ..), each a plane and the inward
  // planes of its edges (inside: dot(n, x) >= offset)
  struct Piece {
    Vec3 n;
    double offset;
    uint32_t firstEdge, edgeCount;
  };
  struct EdgePlane {
    Vec3 n;
    double offset;
  };
  template <int Edges>
  static void openAfterPiece(const Piece &piece, const EdgePlane *edges, double touch,
                             const SegmentBlock &b, double *open);
  std::vector<uint32_t> pieceStart_;
  std::vector<Piece> pieces_;
  std::vector<EdgePlane> edges_;
  double touch_ = 0.0;  // kTouch in scene units
};

}  // namespace hrad
