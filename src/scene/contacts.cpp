// Contact splitting: a patch that another surface stands on (a wall on a floor that runs under
// it, a block on a table) is cut along the line of contact. Without the cut, one element of the
// floor would straddle the wall's foot and carry light from one side to the other: the classic
// light leak of radiosity and light baking.
//
// A cut is made along the whole chord of the patch through the contact edge (a convex patch
// splits into two convex pieces); only convex patches are cut. Cuts that would leave a piece
// thinner than 1e-6 of the patch size, or of less than 1e-9 of its area, are skipped.
#include "scene/readers.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace hrad::detail {

namespace {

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

// For each patch, the other patches whose boxes, grown by `tol`, overlap its own, in
// increasing order: a sweep along the longest axis of the scene, so that the contact search
// costs about the number of neighbouring pairs instead of the square of the patch count.
std::vector<std::vector<uint32_t>> overlappingBoxes(const std::vector<Patch> &patches, double tol,
                                                    int axis) {
  const size_t n = patches.size();
  std::vector<Bounds3> box(n);
  for (size_t i = 0; i < n; ++i) {
    for (const Vec3 &v : patches[i].vertices) box[i].extend(v);
    box[i].lo -= Vec3(tol), box[i].hi += Vec3(tol);
  }
  std::vector<uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  std::sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) {
    return box[a].lo[axis] < box[b].lo[axis] || (box[a].lo[axis] == box[b].lo[axis] && a < b);
  });
  std::vector<std::vector<uint32_t>> near(n);
  for (size_t k = 0; k < n; ++k) {
    const uint32_t i = order[k];
    for (size_t m = k + 1; m < n && box[order[m]].lo[axis] <= box[i].hi[axis]; ++m) {
      const uint32_t j = order[m];
      bool overlap = true;
      for (int c = 0; c < 3; ++c)
        overlap = overlap && box[j].lo[c] <= box[i].hi[c] && box[i].lo[c] <= box[j].hi[c];
      if (overlap) near[i].push_back(j), near[j].push_back(i);
    }
  }
  for (auto &list : near) std::sort(list.begin(), list.end());
  return near;
}

}  // namespace

void splitAtContacts(Loader &loader) {
  Scene &scene = loader.scene;
  const double extent = scene.bounds.extent();
  if (!(extent > 0.0)) return;
  const double planeTol = 1e-6 * extent;
  const size_t n = scene.patches.size();

  const Vec3 diag = scene.bounds.diagonal();
  const int axis = diag.x >= diag.y && diag.x >= diag.z ? 0 : (diag.y >= diag.z ? 1 : 2);
  const std::vector<std::vector<uint32_t>> near =
      overlappingBoxes(scene.patches, 2.0 * planeTol, axis);

  std::vector<Patch> out;
  out.reserve(n);
  size_t splitPatches = 0;
  for (size_t i = 0; i < n; ++i) {
    const Patch &P = scene.patches[i];
    const double size = std::sqrt(P.area);
    if (!convex(P.polygon)) {
      out.push_back(P);
      continue;
    }
    // Contact edges: edges of non-parallel patches lying in P's plane and inside P
    std::vector<Line2> cuts;
    for (uint32_t j : near[i]) {
      const Patch &Q = scene.patches[j];
      if (std::abs(glm::dot(Q.normal, P.normal)) > 1.0 - 1e-9) continue;
      for (size_t k = 0; k < Q.vertices.size(); ++k) {
        const Vec3 &a = Q.vertices[k], &b = Q.vertices[(k + 1) % Q.vertices.size()];
        if (std::abs(glm::dot(a - P.origin, P.normal)) > planeTol ||
            std::abs(glm::dot(b - P.origin, P.normal)) > planeTol)
          continue;
        Line2 l{P.to2D(a), P.to2D(b)};
        if (!(glm::length(l.b - l.a) > 1e-6 * size)) continue;
        if (!(insideLength(P.polygon, l.a, l.b, 1e-6 * size) > 1e-3 * size)) continue;
        // One cut per line
        bool known = false;
        for (const Line2 &c : cuts) {
          Vec2 d = glm::normalize(c.b - c.a);
          if (std::abs(cross2(d, l.a - c.a)) < 1e-9 * size &&
              std::abs(cross2(d, l.b - c.a)) < 1e-9 * size)
            known = true;
        }
        if (!known) cuts.push_back(l);
      }
    }
    if (cuts.empty()) {
      out.push_back(P);
      continue;
    }
    // Cut the polygon along each line in turn
    std::vector<std::vector<Vec2>> pieces{P.polygon};
    for (const Line2 &cut : cuts) {
      std::vector<std::vector<Vec2>> next;
      for (const auto &piece : pieces) {
        std::vector<Vec2> left = leftOf(piece, cut), right = leftOf(piece, Line2{cut.b, cut.a});
        double al = left.size() >= 3 ? ringArea(left) : 0.0,
               ar = right.size() >= 3 ? ringArea(right) : 0.0;
        if (al > 1e-9 * P.area && ar > 1e-9 * P.area) {
          next.push_back(std::move(left));
          next.push_back(std::move(right));
        } else {
          next.push_back(piece);
        }
      }
      pieces.swap(next);
    }
    if (pieces.size() == 1) {
      out.push_back(P);
      continue;
    }
    ++splitPatches;
    for (const auto &piece : pieces) {
      std::vector<Vec3> verts;
      for (const Vec2 &q : piece) verts.push_back(P.to3D(q));
      Patch part;
      part.material = P.material;
      part.object = P.object;
      part.face = P.face;
      part.reversed = P.reversed;
      part.loc = P.loc;
      if (makePatch(verts, 0.0, part)) out.push_back(std::move(part));
    }
  }
  if (splitPatches > 0) {
    loader.diagnose(Severity::Info, "contact-split",
                    std::to_string(splitPatches) +
                        " patches cut along lines where other surfaces stand on them (now " +
                        std::to_string(out.size()) +
                        " patches), so no element straddles a wall's foot",
                    FileLoc{scene.path});
    scene.patches.swap(out);
  }
}

}  // namespace hrad::detail
