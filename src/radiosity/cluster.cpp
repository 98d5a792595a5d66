#include "radiosity/cluster.h"

#include "core/error.h"
#include "radiosity/formfactor.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <numeric>

namespace hrad {

glm::dmat3 polygonSecondMoment(const Patch &P, Vec3 &centroid, double &area) {
  // Fan of triangles from the first vertex, signed areas (a non-convex polygon's fan covers
  // it with signed triangles); moments about the first vertex, then moved to the centroid
  const std::vector<Vec2> &v = P.polygon;
  area = 0.0;
  Vec2 first(0.0);
  double sxx = 0.0, sxy = 0.0, syy = 0.0;
  for (size_t i = 1; i + 1 < v.size(); ++i) {
    const Vec2 a = v[i] - v[0], b = v[i + 1] - v[0];
    const double At = 0.5 * cross2(a, b);
    area += At;
    first += At * (a + b) / 3.0;
    // Integral of y y^T over a triangle with a vertex at the origin: A/12 (sum of p p^T over
    // its vertices + (sum p)(sum p)^T)
    const Vec2 s = a + b;
    sxx += At / 12.0 * (a.x * a.x + b.x * b.x + s.x * s.x);
    sxy += At / 12.0 * (a.x * a.y + b.x * b.y + s.x * s.y);
    syy += At / 12.0 * (a.y * a.y + b.y * b.y + s.y * s.y);
  }
  if (!(std::abs(area) > 0.0)) {
    centroid = P.vertices.empty() ? Vec3(0.0) : P.vertices[0];
    area = 0.0;
    return glm::dmat3(0.0);
  }
  const Vec2 c = first / area;
  sxx -= area * c.x * c.x, sxy -= area * c.x * c.y, syy -= area * c.y * c.y;
  centroid = P.to3D(v[0] + c);
  const Vec3 &t = P.tangent, &b = P.bitangent;
  const glm::dmat3 M = sxx * glm::outerProduct(t, t) + syy * glm::outerProduct(b, b) +
                       sxy * (glm::outerProduct(t, b) + glm::outerProduct(b, t));
  if (area < 0.0) return -M;  // a polygon given clockwise in its frame
  return M;
}

double quadrupoleFactor(const Vec3 &x, const Vec3 &nr, const Vec3 &c, double A, const Vec3 &ns,
                        const glm::dmat3 &M) {
  // g(w) = -p(w) q(w) / pi with w = y - x, p = (a . w)(b . w), q = |w|^-4 (a = nr, b = ns);
  // the integral is A g(w0) + tr(H_g M) / 2 with
  //   tr(H_pq M) = 2 q a^T M b + 2 grad(q)^T M grad(p) + p tr(H_q M),
  //   grad p = a (b . w) + b (a . w), grad q = -4 w |w|^-6, H_q = -4 |w|^-6 I + 24 |w|^-8 w w^T
  const Vec3 w = c - x;
  const double w2 = glm::dot(w, w), aw = glm::dot(nr, w), bw = glm::dot(ns, w);
  const double p = aw * bw, q = 1.0 / (w2 * w2), q6 = q / w2;
  const Vec3 gp = nr * bw + ns * aw;
  const Vec3 Mw = M * w;
  const double trM = M[0][0] + M[1][1] + M[2][2];
  const double trH = 2.0 * q * glm::dot(nr, M * ns) - 8.0 * q6 * glm::dot(Mw, gp) +
                     p * (-4.0 * q6 * trM + 24.0 * q6 / w2 * glm::dot(w, Mw));
  return -(A * p * q + 0.5 * trH) / kPi;
}

ClusterTree::ClusterTree(const Scene &scene, const Hierarchy &h) {
  const uint32_t n = uint32_t(scene.patches.size());
  order_.resize(n);
  std::iota(order_.begin(), order_.end(), 0u);
  leafOf_.assign(n, kInvalidId);
  nodes_.reserve(n > 0 ? 2 * size_t(n) - 1 : 0);
  second_.reserve(nodes_.capacity());
  first_.reserve(nodes_.capacity());
  reach_.reserve(nodes_.capacity());
  PatchMoments moments;
  moments.second.resize(n);
  moments.centroid.resize(n);
  for (uint32_t p = 0; p < n; ++p) {
    double area;
    moments.second[p] = polygonSecondMoment(scene.patches[p], moments.centroid[p], area);
  }
  if (n > 0) build(scene, h, moments, 0, n, kInvalidId);
}

uint32_t ClusterTree::build(const Scene &scene, const Hierarchy &h, const PatchMoments &moments,
                            uint32_t first, uint32_t count, uint32_t parent) {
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
    reach_.push_back(node.radius + glm::length(node.center - node.bounds.center()));
    // Parallel axes: each patch's moment about its centroid, moved to the node's center
    second_.emplace_back(0.0);
    first_.emplace_back(0.0);
    for (uint32_t k = first; k < first + count; ++k) {
      const uint32_t p = order_[k];
      const Vec3 d = moments.centroid[p] - node.center;
      second_[id] += moments.second[p] + scene.patches[p].area * glm::outerProduct(d, d);
      // As the pieces see it: each patch at its centroid (h[p].centroid, the node's center)
      first_[id] += scene.patches[p].area *
                    glm::outerProduct(scene.patches[p].normal, h[p].centroid - node.center);
    }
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
  const uint32_t left = build(scene, h, moments, first, half, id);
  const uint32_t right = build(scene, h, moments, first + half, count - half, id);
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
    // One normal (a patch, or patches facing the same way): the far field is exact to first
    // order, and to second through the node's second moment where the kernel is smooth on it
    const bool oneNormal = Q.oneNormal();
    if (oneNormal) {
      const Vec3 ns = Q.isLeaf() ? scene.patches[tree.patches(q)[0]].normal : Q.coneAxis;
      // The node's points are within `reach` of its center
      const double reach = tree.reach(q);
      if (reach * reach <= kFarFieldQuadrupole * kFarFieldQuadrupole * d2 &&
          -glm::dot(nr, d) >= reach && glm::dot(ns, d) >= reach) {
        sum += quadrupoleFactor(x, nr, Q.center, Q.area, ns, tree.secondMoment(q));
        continue;
      }
    }
    const double ratio = oneNormal ? kFarFieldExactFlat : kFarFieldExact;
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
