#include "render/smooth.h"

#include "mesh/polygon2d.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <numeric>

namespace hrad {

SmoothRadiosity::SmoothRadiosity(const Solver &solver) : solver_(&solver) {
  const Hierarchy &h = solver.hierarchy();
  patches_.resize(h.patchCount());
  triFirst_.assign(h.size(), 0);
  triCount_.assign(h.size(), 0);
  tbb::parallel_for(uint32_t(0), uint32_t(h.patchCount()), [&](uint32_t p) { buildPatch(p); });
}

void SmoothRadiosity::buildPatch(uint32_t patch) {
  const Hierarchy &h = solver_->hierarchy();
  std::vector<uint32_t> leaves;
  h.leavesOf(patch, leaves);
  std::vector<mesh::Region> regions(leaves.size());
  mesh::Region scratch;
  for (size_t i = 0; i < leaves.size(); ++i) regions[i] = h.region(leaves[i], scratch);
  mesh::LeafTriangulation lt = mesh::triangulateLeaves(regions);

  // Triangles grouped by leaf, in leaf order
  std::vector<uint32_t> order(lt.triangles.size());
  std::iota(order.begin(), order.end(), 0u);
  std::stable_sort(order.begin(), order.end(),
                   [&](uint32_t a, uint32_t b) { return lt.triangleLeaf[a] < lt.triangleLeaf[b]; });
  PatchMesh &m = patches_[patch];
  m.vertices = std::move(lt.vertices);
  m.triangles.resize(order.size());
  for (size_t i = 0; i < order.size(); ++i) {
    m.triangles[i] = lt.triangles[order[i]];
    uint32_t leaf = leaves[lt.triangleLeaf[order[i]]];
    if (triCount_[leaf] == 0) triFirst_[leaf] = uint32_t(i);
    ++triCount_[leaf];
  }

  // Vertex values: area-weighted average over the distinct leaves touching each vertex
  std::vector<RGB> sumB(m.vertices.size(), RGB(0.0)), sumH(m.vertices.size(), RGB(0.0));
  std::vector<double> sumA(m.vertices.size(), 0.0);
  std::vector<uint32_t> touched;
  for (uint32_t leaf : leaves) {
    touched.clear();
    for (uint32_t t = triFirst_[leaf]; t < triFirst_[leaf] + triCount_[leaf]; ++t)
      for (uint32_t v : m.triangles[t]) touched.push_back(v);
    std::sort(touched.begin(), touched.end());
    touched.erase(std::unique(touched.begin(), touched.end()), touched.end());
    double a = h[leaf].area;
    for (uint32_t v : touched) {
      sumB[v] += a * solver_->radiosity(leaf);
      sumH[v] += a * solver_->irradiance(leaf);
      sumA[v] += a;
    }
  }
  m.B.resize(m.vertices.size());
  m.H.resize(m.vertices.size());
  for (size_t v = 0; v < m.vertices.size(); ++v) {
    double inv = sumA[v] > 0.0 ? 1.0 / sumA[v] : 0.0;
    m.B[v] = sumB[v] * inv;
    m.H[v] = sumH[v] * inv;
  }
}

SmoothRadiosity::Value SmoothRadiosity::lookup(uint32_t patch, const Vec2 &q) const {
  Value out;
  const Hierarchy &h = solver_->hierarchy();
  uint32_t leaf = h.findLeaf(patch, q);
  out.leaf = leaf;
  const PatchMesh &m = patches_[patch];
  uint32_t first = triFirst_[leaf], count = triCount_[leaf];
  if (count == 0) {
    out.radiosity = solver_->radiosity(leaf);
    out.irradiance = solver_->irradiance(leaf);
    return out;
  }
  // The triangle whose smallest barycentric coordinate is largest contains q (or is nearest)
  double best = -std::numeric_limits<double>::infinity();
  uint32_t bestTri = first;
  double bestW[3] = {1.0, 0.0, 0.0};
  for (uint32_t t = first; t < first + count; ++t) {
    const auto &T = m.triangles[t];
    const Vec2 &a = m.vertices[T[0]], &b = m.vertices[T[1]], &c = m.vertices[T[2]];
    double area = cross2(b - a, c - a);
    if (!(std::abs(area) > 0.0)) continue;
    double w0 = cross2(b - q, c - q) / area, w1 = cross2(c - q, a - q) / area;
    double w2 = 1.0 - w0 - w1;
    double worst = std::min({w0, w1, w2});
    if (worst > best) {
      best = worst, bestTri = t;
      bestW[0] = w0, bestW[1] = w1, bestW[2] = w2;
    }
    if (worst >= 0.0) break;
  }
  // Outside every triangle (a boundary hit): clamp to the triangle
  if (best < 0.0) {
    double s = 0.0;
    for (double &w : bestW) s += (w = std::max(w, 0.0));
    for (double &w : bestW) w = s > 0.0 ? w / s : 1.0 / 3.0;
  }
  const auto &T = m.triangles[bestTri];
  for (int k = 0; k < 3; ++k) {
    out.radiosity += bestW[k] * m.B[T[k]];
    out.irradiance += bestW[k] * m.H[T[k]];
  }
  return out;
}

size_t SmoothRadiosity::triangleCount() const {
  size_t n = 0;
  for (const PatchMesh &m : patches_) n += m.triangles.size();
  return n;
}

size_t SmoothRadiosity::memoryBytes() const {
  size_t bytes = (triFirst_.capacity() + triCount_.capacity()) * sizeof(uint32_t);
  for (const PatchMesh &m : patches_)
    bytes += sizeof(PatchMesh) + m.vertices.capacity() * sizeof(Vec2) +
             (m.B.capacity() + m.H.capacity()) * sizeof(RGB) +
             m.triangles.capacity() * sizeof(m.triangles[0]);
  return bytes;
}

}  // namespace hrad
