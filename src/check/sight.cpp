#include "check/sight.h"

#include <algorithm>
#include <cmath>

namespace hrad::check_detail {
namespace {

// The segment a + t (b - a), t in (lo, hi), crosses triangle v (Moeller-Trumbore)
bool crosses(const Vec3 &a, const Vec3 &d, double lo, double hi, const mesh::Triangle3 &v) {
  const Vec3 e1 = v[1] - v[0], e2 = v[2] - v[0];
  const Vec3 p = glm::cross(d, e2);
  const double det = glm::dot(e1, p);
  if (!(std::abs(det) > 1e-300)) return false;  // parallel, or a degenerate triangle
  const double inv = 1.0 / det;
  const Vec3 s = a - v[0];
  const double u = glm::dot(s, p) * inv;
  if (u < 0.0 || u > 1.0) return false;
  const Vec3 q = glm::cross(s, e1);
  const double w = glm::dot(d, q) * inv;
  if (w < 0.0 || u + w > 1.0) return false;
  const double t = glm::dot(e2, q) * inv;
  return t > lo && t < hi;
}

}  // namespace

SightLines::SightLines(std::vector<mesh::FaceTriangle> triangles, double extent)
    : tris_(std::move(triangles)), piece_(extent > 0.0 ? extent / 32.0 : 1.0) {
  std::vector<Bounds3> boxes(tris_.size());
  for (size_t i = 0; i < tris_.size(); ++i)
    for (const Vec3 &p : tris_[i].v) boxes[i].extend(p);
  tree_ = BoxTree(boxes);
}

bool SightLines::clear(const Vec3 &a, const Vec3 &b, uint32_t skipA, uint32_t skipB) const {
  const Vec3 d = b - a;
  const double length = glm::length(d);
  if (!(length > 0.0)) return true;
  const int pieces = int(std::clamp(std::ceil(length / piece_), 1.0, 256.0));
  const double margin = 1e-9;  // of the segment, at both ends
  bool blocked = false;
  for (int k = 0; k < pieces && !blocked; ++k) {
    const double t0 = double(k) / pieces, t1 = double(k + 1) / pieces;
    Bounds3 box;
    box.extend(a + t0 * d);
    box.extend(a + t1 * d);
    tree_.query(box, [&](uint32_t i) {
      const mesh::FaceTriangle &t = tris_[i];
      if (blocked || t.face == skipA || t.face == skipB) return;
      blocked =
          crosses(a, d, std::max(margin, t0 - margin), std::min(1.0 - margin, t1 + margin), t.v);
    });
  }
  return !blocked;
}

}  // namespace hrad::check_detail
