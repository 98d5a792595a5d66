// Contact splitting: a patch that another surface stands on (a wall on a floor that runs under
// it, a block on a table) is cut along the line of contact. Without the cut, one element of the
// floor would straddle the wall's foot and carry light from one side to the other: the classic
// light leak of radiosity and light baking.
//
// A cut is made along the whole chord of the patch through the contact edge (a convex patch
// splits into two convex pieces); only convex patches are cut. Cuts that would leave a piece
// thinner than 1e-6 of the patch size, or of less than 1e-9 of its area, are skipped. The first
// 16 cuts of a patch split every piece their line crosses; later ones only the pieces the
// contact edge itself runs through (along those pieces' whole chords, so pieces stay convex
// and every contact still lies on piece boundaries): n chords across a floor under hundreds of
// chair legs made about n^2 / 4 pieces (54 000 from 419 cuts on the conference room's floor).
//
// An edge lies in a patch's plane when both its ends are within 1e-6 of the scene extent of it,
// and within 1e-4 of the patch's size (square root of its area): on a small patch the scene's
// tolerance can exceed a percent of the patch, and finely layered geometry near it (the slats
// of a chair) then counted as dozens of contacts, each cutting every piece along its whole
// chord (a 0.04 cm^2 triangle of the conference room fell into 1000 pieces).
//
// A patch is also cut along the outline of a parallel surface in front of it, across a gap
// narrower than 2% of that surface's size and of the patch's (a lamp 1 mm below the ceiling, a
// rug on a floor): an element straddling the outline would gather the light trapped in the gap
// (or its darkness) and send it into the room from its part outside. A lamp facing the ceiling
// 1 mm below it lit the room 25 times too bright (bench/lamp_gap.py). The outline's edges are
// projected onto the patch along its normal.
#include "scene/readers.h"

#include "core/box_tree.h"
#include "core/log.h"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <numeric>

namespace hrad::detail {

namespace {

constexpr double kContactPlaneRel = 1e-4;   // of the patch size, see above
constexpr size_t kWholeChordCuts = 16;      // later cuts split only the pieces they run through
constexpr double kGapRel = 0.02;            // of both surfaces' sizes, see above
constexpr size_t kGroupSize = 16;           // patches sharing one query of the edge tree
constexpr double kGroupExtent = 1.0 / 256;  // of the scene extent: larger patches query alone

struct Line2 {
  Vec2 a, b;
};

bool convex(const std::vector<Vec2> &ring) {
  const size_t n = ring.size();
  for (size_t i = 0; i < n; ++i)
    if (cross2(ring[(i + 1) % n] - ring[i], ring[(i + 2) % n] - ring[(i + 1) % n]) < 0.0)
      return false;
  return true;
}

double ringArea(const std::vector<Vec2> &ring) {
  double a = 0.0;
  for (size_t i = 0; i < ring.size(); ++i) a += cross2(ring[i], ring[(i + 1) % ring.size()]);
  return 0.5 * a;
}

// Length of the part of segment ab strictly inside the convex CCW polygon, shrunk by `margin`
// from its boundary (Cyrus-Beck clipping).
double insideLength(const std::vector<Vec2> &poly, const Vec2 &a, const Vec2 &b, double margin) {
  double t0 = 0.0, t1 = 1.0;
  const Vec2 d = b - a;
  for (size_t i = 0; i < poly.size(); ++i) {
    const Vec2 &p = poly[i], &q = poly[(i + 1) % poly.size()];
    Vec2 e = q - p;
    double len = glm::length(e);
    if (!(len > 0.0)) continue;
    // Inside: cross(e, x - p) / len >= margin
    double fa = cross2(e, a - p) / len - margin;
    double fd = cross2(e, d) / len;
    if (fd == 0.0) {
      if (fa < 0.0) return 0.0;
      continue;
    }
    double t = -fa / fd;
    if (fd > 0.0)
      t0 = std::max(t0, t);
    else
      t1 = std::min(t1, t);
    if (t0 >= t1) return 0.0;
  }
  return (t1 - t0) * glm::length(d);
}

// The part of a convex ring on the left of the directed line ab (Sutherland-Hodgman).
std::vector<Vec2> leftOf(const std::vector<Vec2> &ring, const Line2 &l) {
  std::vector<Vec2> out;
  const Vec2 d = l.b - l.a;
  for (size_t i = 0; i < ring.size(); ++i) {
    const Vec2 &p = ring[i], &q = ring[(i + 1) % ring.size()];
    double fp = cross2(d, p - l.a), fq = cross2(d, q - l.a);
    if (fp >= 0.0) out.push_back(p);
    if ((fp > 0.0 && fq < 0.0) || (fp < 0.0 && fq > 0.0))
      out.push_back(p + (fp / (fp - fq)) * (q - p));
  }
  return out;
}

// The edges of all patches as segments, each distinct one once whichever way it runs (the two
// faces meeting at an edge, a face and its two-sided back, stacked copies of a model share it):
// per direction the ends as first met that way round, and the distinct normals of the patches
// owning it that way round with, per normal, the first owner (patch j, edge k): the order in
// which the contact search used to meet the edge.
struct EdgeOwner {
  Vec3 normal;
  uint32_t patch, edge;
  uint32_t next = kInvalidId;  // the next owner of another normal of this direction
};
struct ContactEdge {
  std::array<std::array<Vec3, 2>, 2> ends;  // per direction (0: as first met), start and end
  std::array<uint32_t, 2> owner;  // per direction, its first owner (in owners) or kInvalidId
};

// A hash of a point, equal for equal points (-0 == +0)
uint64_t pointHash(const Vec3 &p) {
  uint64_t h = 0;
  for (double v : {p.x, p.y, p.z}) {
    uint64_t bits;
    std::memcpy(&bits, &v, sizeof bits);
    bits = v == 0.0 ? 0 : bits;
    h = (h ^ bits) * 0x9e3779b97f4a7c15ull;
    h ^= h >> 29;
  }
  return h;
}

// A hash of a segment, the same both ways round
uint64_t segmentHash(const Vec3 &a, const Vec3 &b) {
  const uint64_t ha = pointHash(a), hb = pointHash(b);
  uint64_t h = (std::min(ha, hb) ^ 0x632be59bd9b4e019ull) * 0x9e3779b97f4a7c15ull;
  h = ((h ^ (h >> 29)) ^ std::max(ha, hb)) * 0x9e3779b97f4a7c15ull;
  return h ^ (h >> 32);
}

void distinctEdges(const std::vector<Patch> &patches, std::vector<ContactEdge> &edges,
                   std::vector<EdgeOwner> &owners) {
  // The first edge of each patch among all of them, and every edge's hash (in parallel)
  std::vector<size_t> first(patches.size() + 1, 0);
  for (size_t j = 0; j < patches.size(); ++j) first[j + 1] = first[j] + patches[j].vertices.size();
  const size_t count = first.back();
  std::vector<uint64_t> hashes(count);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, patches.size(), 1024), [&](const auto &range) {
    for (size_t j = range.begin(); j != range.end(); ++j) {
      const std::vector<Vec3> &v = patches[j].vertices;
      for (size_t k = 0; k < v.size(); ++k)
        hashes[first[j] + k] = segmentHash(v[k], v[(k + 1) % v.size()]);
    }
  });
  // An open-addressing table of the distinct segments: the low bits of the hash pick the slot,
  // the high bits are kept to compare before the ends
  size_t slots = 16;
  while (slots < 2 * count) slots *= 2;
  struct Slot {
    uint32_t tag = 0;
    uint32_t edge = kInvalidId;
  };
  std::vector<Slot> table(slots);
  edges.reserve(count);
  owners.reserve(count);
  for (uint32_t j = 0; j < patches.size(); ++j) {
    const Patch &Q = patches[j];
    for (uint32_t k = 0; k < Q.vertices.size(); ++k) {
      const Vec3 &a = Q.vertices[k], &b = Q.vertices[(k + 1) % Q.vertices.size()];
      const uint64_t h = hashes[first[j] + k];
      const auto tag = uint32_t(h >> 32);
      size_t s = size_t(h) & (slots - 1);
      int dir = -1;
      for (; table[s].edge != kInvalidId; s = (s + 1) & (slots - 1)) {
        if (table[s].tag != tag) continue;
        const std::array<Vec3, 2> &e = edges[table[s].edge].ends[0];
        if (e[0] == a && e[1] == b) {
          dir = 0;
          break;
        }
        if (e[0] == b && e[1] == a) {
          dir = 1;
          break;
        }
      }
      if (table[s].edge == kInvalidId) {
        table[s] = {tag, uint32_t(edges.size())};
        edges.push_back({{{{a, b}, {b, a}}}, {uint32_t(owners.size()), kInvalidId}});
        owners.push_back({Q.normal, j, k});
        continue;
      }
      ContactEdge &edge = edges[table[s].edge];
      uint32_t *link = &edge.owner[size_t(dir)];
      if (*link == kInvalidId) edge.ends[1] = {a, b};  // first met this way round
      while (*link != kInvalidId && owners[*link].normal != Q.normal) link = &owners[*link].next;
      if (*link == kInvalidId) {
        *link = uint32_t(owners.size());
        owners.push_back({Q.normal, j, k});
      }
    }
  }
}

// The distinct edges of the scene's patches, with a bounding-volume hierarchy over them.
struct ContactEdges {
  std::vector<ContactEdge> edges;
  std::vector<EdgeOwner> owners;
  BoxTree tree;

  // Edges near a patch come from a bounding-volume hierarchy over the distinct edges, so the
  // search costs about the number of edges close to each patch, and memory stays linear
  static ContactEdges build(const std::vector<Patch> &patches) {
    ContactEdges index;
    distinctEdges(patches, index.edges, index.owners);
    std::vector<Bounds3> boxes(index.edges.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, boxes.size(), 4096), [&](const auto &range) {
      for (size_t e = range.begin(); e != range.end(); ++e) {
        boxes[e].extend(index.edges[e].ends[0][0]);
        boxes[e].extend(index.edges[e].ends[0][1]);
      }
    });
    index.tree = BoxTree(boxes);
    return index;
  }
};

struct Candidate {
  uint32_t patch, edge, index, dir;
};

// Contact edges: edges of non-parallel patches lying in P's plane and inside P, and edges of
// parallel patches in front of P across a narrow gap (kGapRel), in the order of their first such
// patch and edge
// The box a patch looks for contact edges in: its own, grown by twice the in-plane tolerance and
// swept by the gap limit along its normal
Bounds3 contactBox(const Patch &P, double inPlane, double maxGap) {
  Bounds3 box;
  for (const Vec3 &v : P.vertices) box.extend(v);
  box.lo -= Vec3(2.0 * inPlane), box.hi += Vec3(2.0 * inPlane);
  box.extend(box.lo + maxGap * P.normal), box.extend(box.hi + maxGap * P.normal);
  return box;
}

// The box of an edge in the tree
Bounds3 edgeBox(const ContactEdge &edge) {
  Bounds3 b;
  b.extend(edge.ends[0][0]);
  b.extend(edge.ends[0][1]);
  return b;
}

bool boxesOverlap(const Bounds3 &a, const Bounds3 &b) {  // closed, as BoxTree's
  return a.lo.x <= b.hi.x && b.lo.x <= a.hi.x && a.lo.y <= b.hi.y && b.lo.y <= a.hi.y &&
         a.lo.z <= b.hi.z && b.lo.z <= a.hi.z;
}

// `near`, when given, holds every edge whose box overlaps this patch's contact box (and maybe
// others): the edges of a group of small neighbouring patches, found by one query of the tree
void contactCandidates(const std::vector<Patch> &patches, const ContactEdges &index, const Patch &P,
                       size_t i, double inPlane, double maxGap, double margin,
                       const std::vector<uint32_t> *near, std::vector<Candidate> &candidates) {
  const Bounds3 box = contactBox(P, inPlane, maxGap);
  candidates.clear();
  // An edge is wanted only with both ends between -inPlane and maxGap from P's plane: a node of
  // the tree whose box lies wholly outside that slab (by more than `margin`, far above the
  // rounding of these dot products) holds none
  auto outsideSlab = [&](const Bounds3 &b) {
    const Vec3 centre = 0.5 * (b.lo + b.hi), half = 0.5 * (b.hi - b.lo);
    const double d = glm::dot(centre - P.origin, P.normal), r = glm::dot(half, glm::abs(P.normal));
    return d - r > maxGap + margin || d + r < -inPlane - margin;
  };
  auto consider = [&](uint32_t e) {
    const ContactEdge &edge = index.edges[e];
    const double da = glm::dot(edge.ends[0][0] - P.origin, P.normal),
                 db = glm::dot(edge.ends[0][1] - P.origin, P.normal);
    const bool inside = std::abs(da) <= inPlane && std::abs(db) <= inPlane;
    // In front of P, parallel to its plane, closer than maxGap (kGapRel of P's size)
    const bool facing = !inside && da > inPlane && db > inPlane && da <= maxGap && db <= maxGap &&
                        std::abs(da - db) <= inPlane;
    if (!inside && !facing) return;
    // Each direction of the segment by itself, as the distinct directed edge it used to be (the
    // tests above are the same both ways round; the start of the reversed one is the end db
    // was measured at, equal but for the sign of a zero)
    for (uint32_t dir = 0; dir < 2; ++dir) {
      const double start = dir == 0 ? da : db;
      const EdgeOwner *first = nullptr;
      for (uint32_t k = edge.owner[dir]; k != kInvalidId; k = index.owners[k].next) {
        const EdgeOwner &o = index.owners[k];
        if (o.patch == i) continue;
        const double c = glm::dot(o.normal, P.normal);
        if (inside ? std::abs(c) > 1.0 - 1e-9
                   : !(std::abs(c) > 1.0 - 1e-9) ||
                         !(start <= kGapRel * std::sqrt(patches[o.patch].area)))
          continue;
        if (!first || o.patch < first->patch || (o.patch == first->patch && o.edge < first->edge))
          first = &o;
      }
      if (first) candidates.push_back({first->patch, first->edge, e, dir});
    }
  };
  if (near) {
    for (uint32_t e : *near)
      if (boxesOverlap(edgeBox(index.edges[e]), box)) consider(e);
  } else {
    index.tree.query(box, outsideSlab, consider);
  }
  std::sort(candidates.begin(), candidates.end(), [](const Candidate &x, const Candidate &y) {
    return x.patch < y.patch || (x.patch == y.patch && x.edge < y.edge);
  });
}

// The lines, in P's plane, of the candidate edges that run inside P, one per line.
std::vector<Line2> contactCuts(const ContactEdges &index, const Patch &P, double size,
                               const std::vector<Candidate> &candidates) {
  std::vector<Line2> cuts;
  for (const Candidate &c : candidates) {
    const std::array<Vec3, 2> &ends = index.edges[c.index].ends[c.dir];
    Line2 l{P.to2D(ends[0]), P.to2D(ends[1])};
    if (!(glm::length(l.b - l.a) > 1e-6 * size)) continue;
    if (!(insideLength(P.polygon, l.a, l.b, 1e-6 * size) > 1e-3 * size)) continue;
    // One cut per line
    bool known = false;
    for (const Line2 &cut : cuts) {
      Vec2 d = glm::normalize(cut.b - cut.a);
      if (std::abs(cross2(d, l.a - cut.a)) < 1e-9 * size &&
          std::abs(cross2(d, l.b - cut.a)) < 1e-9 * size)
        known = true;
    }
    if (!known) cuts.push_back(l);
  }
  return cuts;
}

// Cuts the polygon along each line in turn
std::vector<std::vector<Vec2>> cutPolygon(const Loader &loader, const Patch &P, double size,
                                          const std::vector<Line2> &cuts) {
  std::vector<std::vector<Vec2>> pieces{P.polygon};
  for (size_t c = 0; c < cuts.size(); ++c) {
    const Line2 &cut = cuts[c];
    loader.poll();  // a patch under thousands of contacts takes a while
    std::vector<std::vector<Vec2>> next;
    for (auto &piece : pieces) {
      if (c >= kWholeChordCuts && !(insideLength(piece, cut.a, cut.b, 1e-6 * size) > 0.0)) {
        next.push_back(std::move(piece));
        continue;
      }
      std::vector<Vec2> left = leftOf(piece, cut), right = leftOf(piece, Line2{cut.b, cut.a});
      double al = left.size() >= 3 ? ringArea(left) : 0.0,
             ar = right.size() >= 3 ? ringArea(right) : 0.0;
      if (al > 1e-9 * P.area && ar > 1e-9 * P.area) {
        next.push_back(std::move(left));
        next.push_back(std::move(right));
      } else {
        next.push_back(std::move(piece));
      }
    }
    pieces.swap(next);
  }
  return pieces;
}

// Appends a patch per piece of P, each keeping P's material, object, face and source.
void appendPieces(const Patch &P, const std::vector<std::vector<Vec2>> &pieces,
                  std::vector<Patch> &out) {
  for (const auto &piece : pieces) {
    std::vector<Vec3> verts;
    verts.reserve(piece.size());
    for (const Vec2 &q : piece) verts.push_back(P.to3D(q));
    Patch part;
    part.material = P.material;
    part.object = P.object;
    part.face = P.face;
    part.reversed = P.reversed;
    part.loc = P.loc;
    if (!makePatch(verts, 0.0, part)) continue;
    inheritUvs(P, part);
    out.push_back(std::move(part));
  }
}

}  // namespace

void splitAtContacts(Loader &loader) {
  Scene &scene = loader.scene;
  const double extent = scene.bounds.extent();
  if (!(extent > 0.0)) return;
  const double planeTol = 1e-6 * extent;
  const Vec3 far = glm::max(glm::abs(scene.bounds.lo), glm::abs(scene.bounds.hi));
  const double margin = 1e-9 * (extent + std::max({far.x, far.y, far.z}));
  const size_t n = scene.patches.size();

  const ContactEdges index = ContactEdges::build(scene.patches);

  // The patches are cut in parallel, a block at a time, the pieces of each cut patch kept in
  // patch order; then all patches are moved out in patch order, into a list of the final size
  // (of the other patches, the cutting reads only the areas): the same patches for any number of
  // threads
  struct Cut {
    bool split = false;
    std::vector<Patch> pieces;
  };
  constexpr size_t kBlock = 4096;
  std::vector<Cut> cut(std::min(n, kBlock));
  std::vector<std::pair<size_t, std::vector<Patch>>> split;  // (patch, its pieces)
  size_t pieces = 0;
  struct Scratch {
    std::vector<Candidate> candidates;
    std::vector<uint32_t> near;
  };
  tbb::enumerable_thread_specific<Scratch> scratches;
  Progress progress("contact splitting", n);
  for (size_t start = 0; start < n; start += kBlock) {
    loader.poll();
    const size_t count = std::min(kBlock, n - start);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, count, 16), [&](const auto &range) {
      Scratch &scratch = scratches.local();
      // Small patches next to each other (the triangles of a finely meshed chair) share one
      // query of the tree: the edges near their group, which each tests against its own box
      // (the same candidates as its own query, at a fraction of the tree walks)
      auto tolerance = [&](const Patch &P) {
        return std::min(planeTol, kContactPlaneRel * std::sqrt(P.area));
      };
      auto groupable = [&](const Patch &P, Bounds3 &box) {
        if (!convex(P.polygon)) return false;
        box = contactBox(P, tolerance(P), kGapRel * std::sqrt(P.area));
        return box.extent() <= kGroupExtent * extent;
      };
      for (size_t k = range.begin(); k != range.end();) {
        size_t end = k + 1;
        Bounds3 group, box;
        if (groupable(scene.patches[start + k], group)) {
          double largest = group.extent();
          while (end < range.end() && end - k < kGroupSize &&
                 groupable(scene.patches[start + end], box)) {
            Bounds3 joined = group;
            joined.extend(box);
            largest = std::max(largest, box.extent());
            if (joined.extent() > 2.0 * largest) break;
            group = joined;
            ++end;
          }
        }
        const bool shared = end - k > 1;
        if (shared) {
          scratch.near.clear();
          index.tree.query(group, [&](uint32_t e) { scratch.near.push_back(e); });
        }
        for (; k < end; ++k) {
          const size_t i = start + k;
          const Patch &P = scene.patches[i];
          Cut &c = cut[k];
          c = Cut{};
          if (!convex(P.polygon)) continue;
          const double size = std::sqrt(P.area);
          contactCandidates(scene.patches, index, P, i, tolerance(P), kGapRel * size, margin,
                            shared ? &scratch.near : nullptr, scratch.candidates);
          const std::vector<Line2> cuts = contactCuts(index, P, size, scratch.candidates);
          if (cuts.empty()) continue;
          const std::vector<std::vector<Vec2>> rings = cutPolygon(loader, P, size, cuts);
          if (rings.size() == 1) continue;
          c.split = true;
          appendPieces(P, rings, c.pieces);
        }
      }
    });
    for (size_t k = 0; k < count; ++k) {
      if (!cut[k].split) continue;
      pieces += cut[k].pieces.size();
      split.emplace_back(start + k, std::move(cut[k].pieces));
    }
    progress.update(count);
  }
  if (split.empty()) return;
  const size_t splitPatches = split.size();
  std::vector<Patch> out;
  out.reserve(n - splitPatches + pieces);
  for (size_t i = 0, next = 0; i < n; ++i) {
    if (next < split.size() && split[next].first == i) {
      for (Patch &piece : split[next++].second) out.push_back(std::move(piece));
      continue;
    }
    out.push_back(std::move(scene.patches[i]));
  }
  loader.diagnose(Severity::Info, "contact-split",
                  std::to_string(splitPatches) +
                      " patches cut along lines where other surfaces stand on them or face "
                      "them closely (now " +
                      std::to_string(out.size()) +
                      " patches), so no element straddles a wall's foot or the outline of "
                      "a surface facing it across a narrow gap",
                  FileLoc{scene.path});
  scene.patches.swap(out);  // the unsplit patches were moved there too
}

}  // namespace hrad::detail
