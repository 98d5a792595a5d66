// The conforming leaf mesh of diagnostics.h.
#include "export/diagnostics.h"

#include "image/png.h"
#include "mesh/polygon2d.h"

#include <cmath>

namespace hrad {

LeafMesh buildLeafMesh(const Solver &s, double displayScale) {
  const Hierarchy &h = s.hierarchy();
  const Scene &scene = s.scene();
  LeafMesh m;
  std::vector<uint32_t> leaves;
  std::vector<mesh::Region> regions;
  mesh::Region scratch;
  for (uint32_t p = 0; p < scene.patches.size(); ++p) {
    const Patch &P = scene.patches[p];
    leaves.clear();
    h.leavesOf(p, leaves);
    regions.clear();
    for (uint32_t leaf : leaves) regions.push_back(h.region(leaf, scratch));
    mesh::LeafTriangulation t = mesh::triangulateLeaves(regions);

    LeafMesh::Part part;
    part.patch = p;
    part.firstVertex = uint32_t(m.positions.size());
    part.vertexCount = uint32_t(t.vertices.size());
    part.firstTriangle = uint32_t(m.triangles.size());
    part.triangleCount = uint32_t(t.triangles.size());
    m.parts.push_back(part);

    // Vertex colours: area-weighted mean of the adjacent triangles' linear display values
    std::vector<RGB> sum(t.vertices.size(), RGB(0.0));
    std::vector<double> weight(t.vertices.size(), 0.0);
    for (size_t k = 0; k < t.triangles.size(); ++k) {
      const auto &tri = t.triangles[k];
      uint32_t leaf = leaves[t.triangleLeaf[k]];
      double a = 0.5 * std::abs(cross2(t.vertices[tri[1]] - t.vertices[tri[0]],
                                       t.vertices[tri[2]] - t.vertices[tri[0]]));
      a = std::max(a, 1e-300);
      RGB c = s.radiosity(leaf) * (kInvPi * displayScale);
      for (uint32_t v : tri) sum[v] += a * c, weight[v] += a;
      m.triangles.push_back(
          {tri[0] + part.firstVertex, tri[1] + part.firstVertex, tri[2] + part.firstVertex});
      m.triangleElement.push_back(leaf);
    }
    for (size_t v = 0; v < t.vertices.size(); ++v) {
      m.positions.push_back(P.to3D(t.vertices[v]));
      m.normals.push_back(P.normal);
      RGB c = weight[v] > 0.0 ? sum[v] / weight[v] : RGB(0.0);
      m.colors.push_back({srgbEncode(c.r), srgbEncode(c.g), srgbEncode(c.b)});
    }
  }
  return m;
}

}  // namespace hrad
