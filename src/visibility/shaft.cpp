#include "visibility/shaft.h"

#include "mesh/polygon2d.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace hrad {

namespace {

// A plane's outer side: dot(n, x) >= offset - touch.
struct Plane {
  Vec3 n;
  double offset;
};

constexpr int kLeafSize = 2;

// The convex hull, counter-clockwise seen from the side `normal` points to, of the vertices of
// all rings (Andrew's monotone chain in a frame of the plane).
void hull(std::span<const std::vector<Vec3>> rings, const Vec3 &normal, std::vector<Vec3> &out) {
  // One convex ring (the common case) is its own hull
  if (rings.size() == 1 && rings[0].size() >= 3) {
    const std::vector<Vec3> &r = rings[0];
    const size_t n = r.size();
    bool convex = true;
    for (size_t i = 0; i < n && convex; ++i) {
      const Vec3 &p = r[i], &q = r[(i + 1) % n], &t = r[(i + 2) % n];
      convex = glm::dot(glm::cross(q - p, t - q), normal) >= 0.0;
    }
    if (convex) {
      out.assign(r.begin(), r.end());
      return;
    }
  }
  const Vec3 t = std::abs(normal.x) < 0.6 ? glm::normalize(glm::cross(normal, Vec3(1, 0, 0)))
                                          : glm::normalize(glm::cross(normal, Vec3(0, 1, 0)));
  const Vec3 b = glm::cross(normal, t);
  thread_local std::vector<std::pair<Vec2, Vec3>> pts;
  pts.clear();
  for (const auto &ring : rings)
    for (const Vec3 &v : ring) pts.push_back({Vec2(glm::dot(v, t), glm::dot(v, b)), v});
  std::sort(pts.begin(), pts.end(), [](const auto &p, const auto &q) {
    return p.first.x < q.first.x || (p.first.x == q.first.x && p.first.y < q.first.y);
  });
  out.clear();
  if (pts.size() < 3) {
    for (const auto &p : pts) out.push_back(p.second);
    return;
  }
  thread_local std::vector<size_t> chain;
  chain.assign(2 * pts.size(), 0);
  size_t k = 0;
  auto turnsLeft = [&](size_t i, size_t j, size_t m) {
    return cross2(pts[j].first - pts[i].first, pts[m].first - pts[i].first) > 0.0;
  };
  for (size_t i = 0; i < pts.size(); ++i) {  // lower chain
    while (k >= 2 && !turnsLeft(chain[k - 2], chain[k - 1], i)) --k;
    chain[k++] = i;
  }
  for (size_t i = pts.size() - 1, lower = k + 1; i-- > 0;) {  // upper chain
    while (k >= lower && !turnsLeft(chain[k - 2], chain[k - 1], i)) --k;
    chain[k++] = i;
  }
  for (size_t i = 0; i + 1 < k; ++i) out.push_back(pts[chain[i]].second);  // last = first
}

// The part of convex polygon `poly` with dot(n, x) >= offset (Sutherland-Hodgman).
void clipFront(std::vector<Vec3> &poly, const Vec3 &n, double offset, std::vector<Vec3> &tmp) {
  tmp.clear();
  for (size_t i = 0; i < poly.size(); ++i) {
    const Vec3 &a = poly[i], &b = poly[i + 1 < poly.size() ? i + 1 : 0];
    const double da = glm::dot(n, a) - offset, db = glm::dot(n, b) - offset;
    if (da >= 0.0) tmp.push_back(a);
    if ((da >= 0.0) != (db >= 0.0)) tmp.push_back(a + (da / (da - db)) * (b - a));
  }
  poly.swap(tmp);
}

// Planes through each edge of convex polygon `p` (normal np, counter-clockwise) turned about it
// until they touch polygon `q`, which lies on or in front of p's plane: the hull faces that hold
// an edge of p.
void edgePlanes(const std::vector<Vec3> &p, const Vec3 &np, const std::vector<Vec3> &q, double tiny,
                std::vector<Plane> &out) {
  for (size_t i = 0; i < p.size(); ++i) {
    const Vec3 &a = p[i];
    const Vec3 d = p[i + 1 < p.size() ? i + 1 : 0] - a;
    const double dl = glm::length(d);
    if (!(dl > tiny)) continue;
    const Vec3 v = glm::cross(d, np) / dl;  // in p's plane, away from p
    // In the (np, v) half-plane about the edge, the vertex of q at the largest angle phi from np
    // (phi in [-pi/2, pi/2]: its sine be / |(al, be)| grows with it; compared squared, with
    // signs, so without square roots)
    double bestA = 0.0, bestB = 0.0, bestKey = 0.0, bestR2 = 1.0;
    bool found = false;
    for (const Vec3 &y : q) {
      const Vec3 w = y - a;
      const double al = std::max(0.0, glm::dot(np, w)), be = glm::dot(v, w);
      const double r2 = al * al + be * be;
      if (!(r2 > tiny * tiny)) continue;     // on the edge's line
      const double key = be * std::abs(be);  // sin^2(phi) r2, signed
      if (!found || key * bestR2 > bestKey * r2) {
        bestA = al, bestB = be, bestKey = key, bestR2 = r2, found = true;
      }
    }
    if (!found) continue;
    const double r = std::sqrt(bestA * bestA + bestB * bestB);
    const Vec3 n = (bestA * v - bestB * np) / r;  // outward: p and q are on its inner side
    out.push_back({n, glm::dot(n, a)});
  }
}

bool boxOutside(const Bounds3 &box, const Plane &pl, double touch) {
  const Vec3 corner(pl.n.x >= 0.0 ? box.lo.x : box.hi.x, pl.n.y >= 0.0 ? box.lo.y : box.hi.y,
                    pl.n.z >= 0.0 ? box.lo.z : box.hi.z);
  return glm::dot(pl.n, corner) >= pl.offset - touch;
}

}  // namespace

ShaftCuller::ShaftCuller(const Scene &scene) {
  touch_ = kTouch * std::max(scene.bounds.extent(), 1e-300);
  std::vector<Bounds3> boxes;
  std::vector<Vec3> centers;
  for (uint32_t p = 0; p < scene.patches.size(); ++p) {
    const Patch &patch = scene.patches[p];
    if (patch.reversed || patch.polygon.size() < 3) continue;
    Bounds3 box;
    for (const Vec2 &q : patch.polygon) box.extend(patch.to3D(q));
    order_.push_back(p);
    boxes.push_back(box);
    centers.push_back(box.center());
  }
  if (!order_.empty()) build(0, uint32_t(order_.size()), boxes, centers);
  // The vertices of the patches in leaf order, as the Embree scene has them
  vertexStart_.reserve(order_.size() + 1);
  for (uint32_t p : order_) {
    vertexStart_.push_back(uint32_t(vertices_.size()));
    const Patch &patch = scene.patches[p];
    for (const Vec2 &q : patch.polygon) vertices_.push_back(patch.to3D(q));
  }
  vertexStart_.push_back(uint32_t(vertices_.size()));

  // Convex pieces for the segment test
  auto addPiece = [&](const Patch &patch, std::span<const Vec2> ring) {
    Piece piece{patch.normal, glm::dot(patch.normal, patch.to3D(ring[0])), uint32_t(edges_.size()),
                0};
    Vec2 c(0.0);
    for (const Vec2 &q : ring) c += q;
    c /= double(ring.size());
    for (size_t i = 0; i < ring.size(); ++i) {
      const Vec2 &a = ring[i], &b = ring[(i + 1) % ring.size()];
      // The inward normal in the patch's plane, oriented towards the centroid
      Vec2 e(-(b - a).y, (b - a).x);
      const double len = glm::length(e);
      if (!(len > 0.0)) continue;
      e /= len;
      if (glm::dot(e, c - a) < 0.0) e = -e;
      const Vec3 n3 = e.x * patch.tangent + e.y * patch.bitangent;
      edges_.push_back({n3, glm::dot(n3, patch.to3D(a))});
    }
    piece.edgeCount = uint32_t(edges_.size()) - piece.firstEdge;
    pieces_.push_back(piece);
  };
  pieceStart_.reserve(order_.size() + 1);
  for (uint32_t p : order_) {
    pieceStart_.push_back(uint32_t(pieces_.size()));
    const Patch &patch = scene.patches[p];
    const mesh::Ring &ring = patch.polygon;
    if (mesh::isConvex(ring)) {
      addPiece(patch, ring);
    } else {
      for (const mesh::Triangle2 &t : mesh::triangulatePolygon(ring))
        addPiece(patch, std::span<const Vec2>(t.data(), 3));
    }
  }
  pieceStart_.push_back(uint32_t(pieces_.size()));
}

// One piece's test over a block: clears open[s] where segment s crosses the piece's plane inside
// every edge. Edges > 0: that many edges, unrolled.
template <int Edges>
void ShaftCuller::openAfterPiece(const Piece &piece, const EdgePlane *edges, double touch,
                                 const SegmentBlock &b, double *open) {
  const double nx = piece.n.x, ny = piece.n.y, nz = piece.n.z, off = piece.offset;
  const size_t n = b.n;
  if constexpr (Edges > 0) {
    double ex[Edges], ey[Edges], ez[Edges], limit[Edges];
    for (int e = 0; e < Edges; ++e)
      ex[e] = edges[e].n.x, ey[e] = edges[e].n.y, ez[e] = edges[e].n.z,
      limit[e] = edges[e].offset - touch;
    for (size_t s = 0; s < n; ++s) {
      const double sa = nx * b.ax[s] + ny * b.ay[s] + nz * b.az[s] - off;
      const double sd = nx * b.dx[s] + ny * b.dy[s] + nz * b.dz[s];
      const double t = -sa / sd;
      // Both ends on one side (or in the plane): no crossing
      bool hit = ((sa > 0.0) != (sa + sd > 0.0)) & (t >= b.tmin[s]) & (t <= b.tmax[s]);
      const double hx = b.ax[s] + t * b.dx[s], hy = b.ay[s] + t * b.dy[s],
                   hz = b.az[s] + t * b.dz[s];
      for (int e = 0; e < Edges; ++e) hit &= ex[e] * hx + ey[e] * hy + ez[e] * hz >= limit[e];
      open[s] = hit ? 0.0 : open[s];
    }
  } else {
    double hx[SegmentBlock::kSize], hy[SegmentBlock::kSize], hz[SegmentBlock::kSize],
        hit[SegmentBlock::kSize];
    for (size_t s = 0; s < n; ++s) {
      const double sa = nx * b.ax[s] + ny * b.ay[s] + nz * b.az[s] - off;
      const double sd = nx * b.dx[s] + ny * b.dy[s] + nz * b.dz[s];
      const double t = -sa / sd;
      const bool crosses = (sa > 0.0) != (sa + sd > 0.0);
      hit[s] = crosses && t >= b.tmin[s] && t <= b.tmax[s] ? 1.0 : 0.0;
      hx[s] = b.ax[s] + t * b.dx[s], hy[s] = b.ay[s] + t * b.dy[s], hz[s] = b.az[s] + t * b.dz[s];
    }
    for (uint32_t e = 0; e < piece.edgeCount; ++e) {
      const double ex = edges[e].n.x, ey = edges[e].n.y, ez = edges[e].n.z;
      const double limit = edges[e].offset - touch;
      for (size_t s = 0; s < n; ++s)
        hit[s] = ex * hx[s] + ey * hy[s] + ez * hz[s] >= limit ? hit[s] : 0.0;
    }
    for (size_t s = 0; s < n; ++s) open[s] = hit[s] != 0.0 ? 0.0 : open[s];
  }
}

size_t ShaftCuller::pieceCount(std::span<const uint32_t> ids) const {
  size_t n = 0;
  for (uint32_t id : ids) n += pieceStart_[id + 1] - pieceStart_[id];
  return n;
}

// Built for AVX2 and the baseline (core/math.h: HRAD_VECTOR_CLONES): the loops over the segments
// run four wide
HRAD_VECTOR_CLONES void ShaftCuller::openSegments(std::span<const uint32_t> ids,
                                                  SegmentBlock &block, double shrink,
                                                  double *open) const {
  // The range of t left once the ends are pulled in by `shrink` (as Visibility's rays are); ends
  // closer than twice that leave nothing between them
  for (size_t s = 0; s < block.n; ++s) {
    const double len = std::sqrt(block.dx[s] * block.dx[s] + block.dy[s] * block.dy[s] +
                                 block.dz[s] * block.dz[s]);
    const bool apart = len > 2.0 * shrink;
    const double u = shrink / (apart ? len : 1.0);
    block.tmin[s] = apart ? u : 1.0;
    block.tmax[s] = apart ? 1.0 - u : 0.0;
    open[s] = 1.0;
  }
  // Piece by piece, each a loop over the block's segments that the compiler vectorises: where a
  // segment crosses the piece's plane within its range, then whether that point is inside each
  // edge (flags as doubles, 1 or 0, the vectorised loops' element type)
  for (uint32_t id : ids)
    for (uint32_t p = pieceStart_[id]; p < pieceStart_[id + 1]; ++p) {
      const Piece &piece = pieces_[p];
      const EdgePlane *edges = edges_.data() + piece.firstEdge;
      // Triangles and quads (nearly every piece) in one pass with their edges unrolled, the
      // values staying in registers; other pieces edge by edge
      if (piece.edgeCount == 3)
        openAfterPiece<3>(piece, edges, touch_, block, open);
      else if (piece.edgeCount == 4)
        openAfterPiece<4>(piece, edges, touch_, block, open);
      else
        openAfterPiece<0>(piece, edges, touch_, block, open);
    }
}

void ShaftCuller::segmentsVisible(std::span<const uint32_t> ids, std::span<const Segment> segments,
                                  double shrink, std::span<uint8_t> out) const {
  SegmentBlock block;
  double open[SegmentBlock::kSize];
  for (size_t base = 0; base < segments.size(); base += SegmentBlock::kSize) {
    block.n = std::min(SegmentBlock::kSize, segments.size() - base);
    for (size_t s = 0; s < block.n; ++s) {
      const Segment &seg = segments[base + s];
      block.ax[s] = seg.from.x, block.ay[s] = seg.from.y, block.az[s] = seg.from.z;
      block.dx[s] = seg.to.x - seg.from.x, block.dy[s] = seg.to.y - seg.from.y,
      block.dz[s] = seg.to.z - seg.from.z;
    }
    openSegments(ids, block, shrink, open);
    for (size_t s = 0; s < block.n; ++s) out[base + s] = open[s] != 0.0 ? 1 : 0;
  }
}

uint32_t ShaftCuller::build(uint32_t begin, uint32_t end, std::vector<Bounds3> &boxes,
                            std::vector<Vec3> &centers) {
  const uint32_t id = uint32_t(nodes_.size());
  nodes_.push_back({});
  Bounds3 box, centerBox;
  for (uint32_t i = begin; i < end; ++i) box.extend(boxes[i]), centerBox.extend(centers[i]);
  nodes_[id].box = box;
  if (end - begin <= kLeafSize) {
    nodes_[id].first = begin, nodes_[id].count = end - begin;
    return id;
  }
  // Median split along the widest axis of the centers (entries permuted together)
  const Vec3 size = centerBox.diagonal();
  const int axis = size.x >= size.y && size.x >= size.z ? 0 : (size.y >= size.z ? 1 : 2);
  const uint32_t mid = begin + (end - begin) / 2;
  std::vector<uint32_t> idx(end - begin);
  std::iota(idx.begin(), idx.end(), begin);
  std::nth_element(idx.begin(), idx.begin() + (mid - begin), idx.end(),
                   [&](uint32_t a, uint32_t b) {
                     return centers[a][axis] < centers[b][axis] ||
                            (centers[a][axis] == centers[b][axis] && a < b);
                   });
  std::vector<uint32_t> o(idx.size());
  std::vector<Bounds3> bx(idx.size());
  std::vector<Vec3> c(idx.size());
  for (size_t k = 0; k < idx.size(); ++k)
    o[k] = order_[idx[k]], bx[k] = boxes[idx[k]], c[k] = centers[idx[k]];
  std::copy(o.begin(), o.end(), order_.begin() + begin);
  std::copy(bx.begin(), bx.end(), boxes.begin() + begin);
  std::copy(c.begin(), c.end(), centers.begin() + begin);
  nodes_[id].first = build(begin, mid, boxes, centers);
  nodes_[id].second = build(mid, end, boxes, centers);
  return id;
}

bool ShaftCuller::occluders(std::span<const std::vector<Vec3>> a, const Vec3 &na,
                            std::span<const std::vector<Vec3>> b, const Vec3 &nb,
                            const std::span<const uint32_t> *among,
                            std::vector<uint32_t> &out) const {
  out.clear();
  if (nodes_.empty()) return true;
  thread_local std::vector<Vec3> A, B, tmp;
  thread_local std::vector<Plane> planes;
  hull(a, na, A);
  hull(b, nb, B);
  if (A.size() < 3 || B.size() < 3) return false;
  // The parts in front of each other's plane (from the uncut polygons: a point of one is in
  // front of the other's plane as given)
  const double offA = glm::dot(na, A[0]), offB = glm::dot(nb, B[0]);
  clipFront(A, nb, offB, tmp);
  clipFront(B, na, offA, tmp);
  if (A.size() < 3 || B.size() < 3) return false;

  // The hull's planes: the two polygons' own (seen from behind) and one per edge; and the box
  // of both, tested first (on its own for the tree's nodes)
  Bounds3 box;
  for (const Vec3 &v : A) box.extend(v);
  for (const Vec3 &v : B) box.extend(v);
  box.lo -= Vec3(touch_), box.hi += Vec3(touch_);
  planes.clear();
  planes.push_back({-na, -offA});
  planes.push_back({-nb, -offB});
  bool edges = false;  // the edges' planes, added when a patch or node gets past the others
  auto addEdgePlanes = [&]() {
    if (edges) return false;
    edgePlanes(A, na, B, touch_, planes);
    edgePlanes(B, nb, A, touch_, planes);
    return edges = true;
  };

  auto outsidePlanes = [&](const Vec3 *v, uint32_t n, size_t from) {
    for (size_t p = from; p < planes.size(); ++p) {
      const Plane &pl = planes[p];
      uint32_t k = 0;
      while (k < n && glm::dot(pl.n, v[k]) >= pl.offset - touch_) ++k;
      if (k == n) return true;
    }
    return false;
  };
  auto patchOutside = [&](uint32_t entry) {
    const Vec3 *v = vertices_.data() + vertexStart_[entry];
    const uint32_t n = vertexStart_[entry + 1] - vertexStart_[entry];
    for (int k = 0; k < 3; ++k) {
      uint32_t i = 0;
      while (i < n && v[i][k] >= box.hi[k]) ++i;
      if (i == n) return true;
      i = 0;
      while (i < n && v[i][k] <= box.lo[k]) ++i;
      if (i == n) return true;
    }
    if (outsidePlanes(v, n, 0)) return true;
    const size_t done = planes.size();
    return addEdgePlanes() && outsidePlanes(v, n, done);
  };
  if (among) {
    for (uint32_t entry : *among)
      if (!patchOutside(entry)) out.push_back(entry);
    return true;
  }
  uint32_t stack[64];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node &node = nodes_[stack[--top]];
    if (node.box.lo.x >= box.hi.x || node.box.hi.x <= box.lo.x || node.box.lo.y >= box.hi.y ||
        node.box.hi.y <= box.lo.y || node.box.lo.z >= box.hi.z || node.box.hi.z <= box.lo.z)
      continue;
    auto outside = [&](size_t from) {
      for (size_t p = from; p < planes.size(); ++p)
        if (boxOutside(node.box, planes[p], touch_)) return true;
      return false;
    };
    if (outside(0)) continue;
    const size_t done = planes.size();
    if (addEdgePlanes() && outside(done)) continue;
    if (node.count > 0) {
      for (uint32_t i = node.first; i < node.first + node.count; ++i)
        if (!patchOutside(i)) out.push_back(i);
      continue;
    }
    stack[top++] = node.second;
    stack[top++] = node.first;
  }
  return true;
}

uint32_t ShaftCuller::patchOf(uint32_t occluder) const {
  return order_[occluder];
}

}  // namespace hrad
