#include "radiosity/cluster.h"

#include "core/error.h"
#include "radiosity/formfactor.h"

#include <algorithm>
#include <array>
#include <climits>
#include <cmath>
#include <map>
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
  buildClasses(scene);
  slot_.resize(nodes_.size());
  uint32_t others = 0;
  for (size_t id = 0; id < nodes_.size(); ++id)
    slot_[id] = nodes_[id].oneNormal() ? uint32_t(oneNormalCount_++) : others++;
}

size_t ClusterTree::memoryBytes() const {
  return nodes_.capacity() * sizeof(ClusterNode) +
         (second_.capacity() + first_.capacity()) * sizeof(glm::dmat3) +
         reach_.capacity() * sizeof(double) +
         (order_.capacity() + classOrder_.capacity() + classBegin_.capacity() +
          classList_.capacity() + classOf_.capacity() + nodeClass_.capacity() +
          position_.capacity() + anchor_.capacity() + bottomUp_.capacity() + leafOf_.capacity() +
          slot_.capacity()) *
             sizeof(uint32_t);
}

bool ClusterTree::contains(uint32_t node, uint32_t patch) const {
  const ClusterNode &A = nodes_[anchor_[node]];
  const uint32_t at = position_[patch];
  if (at < A.first || at >= A.first + A.count) return false;
  return node < spatial_ || nodeClass_[node] == classOf_[patch];
}

uint32_t ClusterTree::joinClass(uint32_t a, uint32_t b, uint32_t cls) {
  const uint32_t id = uint32_t(nodes_.size());
  nodes_.emplace_back();
  ClusterNode &Q = nodes_[id];
  const ClusterNode &A = nodes_[a], &B = nodes_[b];
  Q.child[0] = a, Q.child[1] = b;
  Q.area = A.area + B.area;
  Q.areaNormal = A.areaNormal + B.areaNormal;
  Q.bounds = A.bounds;
  Q.bounds.extend(B.bounds);
  Q.center = Q.area > 0.0 ? (A.area * A.center + B.area * B.center) / Q.area : Q.bounds.center();
  Q.radius = 0.5 * Q.bounds.extent();
  // The cone about the mean normal holding both children's cones
  const double len = glm::length(Q.areaNormal);
  Q.coneAxis = len > 0.0 ? Q.areaNormal / len : A.coneAxis;
  double angle = 0.0;
  for (const ClusterNode *C : {&A, &B})
    angle = std::max(angle, std::acos(std::clamp(glm::dot(Q.coneAxis, C->coneAxis), -1.0, 1.0)) +
                                std::acos(std::clamp(C->coneCos, -1.0, 1.0)));
  Q.coneCos = angle >= kPi ? -1.0 : std::max(-1.0, std::cos(angle) - 1e-12);
  // Its own patch list: a's then b's
  Q.first = uint32_t(classOrder_.size()), Q.count = A.count + B.count;
  std::vector<uint32_t> list;
  list.reserve(Q.count);
  for (uint32_t c : {a, b}) {
    const std::span<const uint32_t> p = patches(c);
    list.insert(list.end(), p.begin(), p.end());
  }
  classOrder_.insert(classOrder_.end(), list.begin(), list.end());
  // Moments about its center, by parallel axes from the children's
  glm::dmat3 second(0.0), first(0.0);
  for (uint32_t c : {a, b}) {
    const Vec3 d = nodes_[c].center - Q.center;
    second += second_[c] + nodes_[c].area * glm::outerProduct(d, d);
    first += first_[c] + glm::outerProduct(nodes_[c].areaNormal, d);
  }
  second_.push_back(second);
  first_.push_back(first);
  reach_.push_back(Q.radius + glm::length(Q.center - Q.bounds.center()));
  nodeClass_.push_back(cls);
  anchor_.push_back(kInvalidId);  // set by the caller
  bottomUp_.push_back(id);
  return id;
}

void ClusterTree::buildClasses(const Scene &scene) {
  spatial_ = nodes_.size();
  const uint32_t n = uint32_t(scene.patches.size());
  position_.assign(n, 0);
  for (uint32_t k = 0; k < n; ++k) position_[order_[k]] = k;
  // Classes: normals on a grid of kClassTolerance, numbered as first met in patch order
  std::map<std::array<long long, 3>, uint32_t> ids;
  classOf_.assign(n, 0);
  for (uint32_t p = 0; p < n; ++p) {
    const Vec3 &v = scene.patches[p].normal;
    const std::array<long long, 3> key{std::llround(v.x / kClassTolerance),
                                       std::llround(v.y / kClassTolerance),
                                       std::llround(v.z / kClassTolerance)};
    classOf_[p] = ids.emplace(key, uint32_t(ids.size())).first->second;
  }
  anchor_.resize(spatial_);
  std::iota(anchor_.begin(), anchor_.end(), 0u);
  nodeClass_.assign(spatial_, kInvalidId);
  bottomUp_.resize(spatial_);
  for (uint32_t i = 0; i < spatial_; ++i) bottomUp_[i] = uint32_t(spatial_ - 1 - i);
  // Per spatial node, (class, node holding its patches of that class) sorted by class, while
  // at most kMaxClasses; `full` past that (and then for every ancestor)
  using ClassMap = std::vector<std::pair<uint32_t, uint32_t>>;
  std::vector<ClassMap> held(spatial_);
  std::vector<uint8_t> full(spatial_, 0);
  std::vector<std::vector<uint32_t>> lists(spatial_);
  for (uint32_t i = 0; i < spatial_; ++i) {
    const uint32_t id = uint32_t(spatial_ - 1 - i);  // children before their parents
    const ClusterNode &X = nodes_[id];
    if (X.isLeaf()) {
      const uint32_t c = classOf_[patches(id)[0]];
      held[id] = {{c, id}}, nodeClass_[id] = c;
      continue;
    }
    const uint32_t a = X.child[0], b = X.child[1];
    ClassMap merged;
    if (!full[a] && !full[b]) {
      const ClassMap &A = held[a], &B = held[b];
      size_t i0 = 0, i1 = 0;
      while (i0 < A.size() || i1 < B.size()) {
        if (i1 == B.size() || (i0 < A.size() && A[i0].first < B[i1].first)) {
          merged.push_back(A[i0++]);
        } else if (i0 == A.size() || B[i1].first < A[i0].first) {
          merged.push_back(B[i1++]);
        } else {
          merged.push_back({A[i0].first, kInvalidId});  // in both: joined below
          ++i0, ++i1;
        }
      }
    }
    if (full[a] || full[b] || merged.size() > size_t(kMaxClasses)) {
      full[id] = 1;
    } else if (merged.size() == 1) {
      held[id] = {{merged[0].first, id}}, nodeClass_[id] = merged[0].first;
    } else {
      for (auto &entry : merged) {
        if (entry.second != kInvalidId) continue;
        const uint32_t c = entry.first;
        auto find = [&](const ClassMap &m) {
          return std::lower_bound(m.begin(), m.end(), std::make_pair(c, 0u))->second;
        };
        entry.second = joinClass(find(held[a]), find(held[b]), c);
        anchor_[entry.second] = id;
      }
      for (const auto &[c, node] : merged) lists[id].push_back(node);
      held[id] = std::move(merged);
    }
    ClassMap().swap(held[a]), ClassMap().swap(held[b]);
  }
  classBegin_.assign(spatial_ + 1, 0);
  for (uint32_t id = 0; id < spatial_; ++id)
    classBegin_[id + 1] = classBegin_[id] + uint32_t(lists[id].size());
  classList_.clear();
  classList_.reserve(classBegin_[spatial_]);
  for (uint32_t id = 0; id < spatial_; ++id)
    classList_.insert(classList_.end(), lists[id].begin(), lists[id].end());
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

void closedFormSums(const ClusterTree &tree, const Scene &scene, uint32_t source,
                    std::span<const Vec3> xs, const Vec3 &nr, double *out) {
  // One descent for all the points (they share the receiver's plane and, near the top of the
  // tree, every decision): each node on the stack carries the points that still need it, and
  // each point meets its nodes in the order its own descent would, so its sum is the same
  HRAD_CHECK(xs.size() <= kMaxClosedFormPoints);
  std::fill(out, out + xs.size(), 0.0);
  if (xs.empty()) return;
  uint32_t stack[kSplitStack];
  uint8_t points[kSplitStack];
  int top = 0;
  stack[top] = source, points[top++] = uint8_t((1u << xs.size()) - 1u);
  while (top > 0) {
    --top;
    const uint32_t q = stack[top];
    const unsigned pending = points[top];
    const ClusterNode &Q = tree[q];
    const Bounds3 &box = Q.bounds;
    const Vec3 bc = box.center();
    const double behindReceiver = box.halfWidth(nr);
    // One normal (a patch, or patches facing the same way): the far field is exact to first
    // order, and to second through the node's second moment where the kernel is smooth on it
    const bool oneNormal = Q.oneNormal();
    Vec3 ns(0.0);
    double behindSource = 0.0, reach = 0.0;
    if (oneNormal) {
      ns = Q.isLeaf() ? scene.patches[tree.patches(q)[0]].normal : Q.coneAxis;
      // Patches facing the way the receiver faces each lie behind the receiver's plane or
      // have x behind their own (the tops of blocks seen from the top of another): nothing
      if (glm::dot(ns, nr) >= 1.0 - 1e-9) continue;
      behindSource = box.halfWidth(ns);
      reach = tree.reach(q);  // the node's points are within `reach` of its center
    }
    const double ratio = oneNormal ? kFarFieldExactFlat : kFarFieldExact;
    unsigned split = 0;
    for (unsigned i = 0; i < xs.size(); ++i) {
      if (!(pending & (1u << i))) continue;
      const Vec3 &x = xs[i];
      // Nothing of a node wholly behind x's plane reaches x (pointToPolygon clips there), as a
      // terrain below a receiving floor
      if (glm::dot(nr, bc - x) + behindReceiver <= 0.0) continue;
      const Vec3 d = x - Q.center;
      const double d2 = glm::dot(d, d);
      if (oneNormal) {
        if (glm::dot(ns, x - bc) + behindSource <= 0.0) continue;  // x behind every patch
        if (reach * reach <= kFarFieldQuadrupole * kFarFieldQuadrupole * d2 &&
            -glm::dot(nr, d) >= reach && glm::dot(ns, d) >= reach) {
          out[i] += quadrupoleFactor(x, nr, Q.center, Q.area, ns, tree.secondMoment(q));
          continue;
        }
      }
      const bool far = Q.radius * Q.radius <= ratio * ratio * d2;
      if (Q.isLeaf()) {
        const Patch &P = scene.patches[tree.patches(q)[0]];
        if (!(glm::dot(P.normal, x - P.vertices[0]) > 0.0)) continue;  // x behind the patch
        if (far) {
          const Vec3 u = d / std::sqrt(d2);
          out[i] += std::max(0.0, -glm::dot(nr, u)) * P.area *
                    std::max(0.0, glm::dot(P.normal, u)) / (kPi * d2);
        } else {
          out[i] += pointToPolygon(x, nr, P.vertices, P.normal);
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
          out[i] += std::max(0.0, -glm::dot(nr, u)) * glm::dot(Q.areaNormal, u) / (kPi * d2);
          continue;
        }
      }
      split |= 1u << i;
    }
    if (split == 0) continue;
    const int from = top;
    top = pushSplit(tree, q, stack, top);
    std::fill(points + from, points + top, uint8_t(split));
  }
}

double closedFormSum(const ClusterTree &tree, const Scene &scene, uint32_t source, const Vec3 &x,
                     const Vec3 &nr) {
  double sum = 0.0;
  closedFormSums(tree, scene, source, std::span<const Vec3>(&x, 1), nr, &sum);
  return sum;
}

}  // namespace hrad
