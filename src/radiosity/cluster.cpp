#include "radiosity/cluster.h"

#include "core/error.h"
#include "radiosity/formfactor.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <numeric>

namespace hrad {

ClusterTree::ClusterTree(const Scene &scene, const Hierarchy &h) {
  const uint32_t n = uint32_t(scene.patches.size());
  order_.resize(n);
  std::iota(order_.begin(), order_.end(), 0u);
  leafOf_.assign(n, kInvalidId);
  nodes_.reserve(n > 0 ? 2 * size_t(n) - 1 : 0);
  if (n > 0) build(scene, h, 0, n, kInvalidId);
}

uint32_t ClusterTree::build(const Scene &scene, const Hierarchy &h, uint32_t first, uint32_t count,
                            uint32_t parent) {
  const uint32_t id = uint32_t(nodes_.size());
  nodes_.emplace_back();
  {
    ClusterNode &node = nodes_[id];
    node.first = first, node.count = count, node.parent = parent;
    for (uint32_t k = first; k < first + count; ++k) {
      const uint32_t p = order_[k];
      const Patch &patch = scene.patches[p];
      for (const Vec3 &v : patch.vertices) node.bounds.extend(v);
      node.area += patch.area;
      node.center += patch.area * h[p].centroid;
    }
    node.center = node.area > 0.0 ? node.center / node.area : node.bounds.center();
    node.radius = 0.5 * node.bounds.extent();
    // Normal cone about the mean normal (none when the normals cancel out)
    for (uint32_t k = first; k < first + count; ++k)
      node.areaNormal += scene.patches[order_[k]].area * scene.patches[order_[k]].normal;
    const double len = glm::length(node.areaNormal);
    if (count == 1) {
      node.coneAxis = scene.patches[order_[first]].normal, node.coneCos = 1.0;
    } else if (len > 1e-9 * node.area) {
      node.coneAxis = node.areaNormal / len, node.coneCos = 1.0;
      for (uint32_t k = first; k < first + count; ++k)
        node.coneCos =
            std::min(node.coneCos, glm::dot(scene.patches[order_[k]].normal, node.coneAxis));
      // Rounding: a cone of identical normals must still contain them
      node.coneCos = std::max(-1.0, node.coneCos - 1e-12);
    }
  }
  if (count == 1) {
    leafOf_[order_[first]] = id;
    return id;
  }
  // Median split along the longest axis of the centroids, ties by patch id. Coordinates are
  // compared on a grid of 2^-32 of the scene's extent, so that a scaled scene, whose last bits
  // differ, builds the same tree (a regular grid of quads has many equal coordinates)
  const Vec3 lo = scene.bounds.lo;
  const double unit = std::ldexp(1.0, 32) / std::max(scene.bounds.extent(), 1e-300);
  auto grid = [&](uint32_t p, int axis) {
    return std::llround((h[p].centroid[axis] - lo[axis]) * unit);
  };
  long long cmin[3], cmax[3];
  for (int a = 0; a < 3; ++a) cmin[a] = LLONG_MAX, cmax[a] = LLONG_MIN;
  for (uint32_t k = first; k < first + count; ++k)
    for (int a = 0; a < 3; ++a) {
      const long long g = grid(order_[k], a);
      cmin[a] = std::min(cmin[a], g), cmax[a] = std::max(cmax[a], g);
    }
  const long long dx = cmax[0] - cmin[0], dy = cmax[1] - cmin[1], dz = cmax[2] - cmin[2];
  const int axis = dx >= dy && dx >= dz ? 0 : (dy >= dz ? 1 : 2);
  const uint32_t half = count / 2;
  auto begin = order_.begin() + first;
  std::nth_element(begin, begin + half, begin + count, [&](uint32_t a, uint32_t b) {
    const long long ca = grid(a, axis), cb = grid(b, axis);
    return ca < cb || (ca == cb && a < b);
  });
  const uint32_t left = build(scene, h, first, half, id);
  const uint32_t right = build(scene, h, first + half, count - half, id);
  nodes_[id].child[0] = left, nodes_[id].child[1] = right;
  return id;
}

double ClusterTree::boxDistance(uint32_t a, uint32_t b) const {
  const Bounds3 &A = nodes_[a].bounds, &B = nodes_[b].bounds;
  const Vec3 gap = glm::max(Vec3(0.0), glm::max(A.lo - B.hi, B.lo - A.hi));
  return glm::length(gap);
}

double closedFormSum(const ClusterTree &tree, const Scene &scene, uint32_t source, const Vec3 &x,
                     const Vec3 &nr) {
  uint32_t stack[128];
  int top = 0;
  stack[top++] = source;
  double sum = 0.0;
  while (top > 0) {
    const uint32_t q = stack[--top];
    const ClusterNode &Q = tree[q];
    const Vec3 d = x - Q.center;
    const double d2 = glm::dot(d, d);
    // One normal (a patch, or coplanar patches): the far field is exact to first order
    const double ratio = Q.coneCos >= 1.0 - 1e-9 ? kFarFieldExactFlat : kFarFieldExact;
    const bool far = Q.radius * Q.radius <= ratio * ratio * d2;
    if (Q.isLeaf()) {
      const Patch &P = scene.patches[tree.patches(q)[0]];
      if (!(glm::dot(P.normal, x - P.vertices[0]) > 0.0)) continue;  // x behind the patch
      if (far) {
        const Vec3 u = d / std::sqrt(d2);
        sum += std::max(0.0, -glm::dot(nr, u)) * P.area * std::max(0.0, glm::dot(P.normal, u)) /
               (kPi * d2);
      } else {
        sum += pointToPolygon(x, nr, P.vertices, P.normal);
      }
      continue;
    }
    if (far) {
      // Small against the distance: the node's far field when every patch faces x or none
      // does (normal cone against the direction, as forEachSourcePiece)
      const Vec3 u = d / std::sqrt(d2);
      const ConeSide side = coneSide(Q, u);
      if (side == ConeSide::Away) continue;
      if (side == ConeSide::Facing) {
        sum += std::max(0.0, -glm::dot(nr, u)) * glm::dot(Q.areaNormal, u) / (kPi * d2);
        continue;
      }
    }
    HRAD_CHECK(top + 2 <= 128);
    stack[top++] = Q.child[1], stack[top++] = Q.child[0];
  }
  return sum;
}

}  // namespace hrad
