// PLY exports: the leaf mesh and the links of an element.
#include "export/export.h"
#include "export/ply_writer.h"

#include "core/atomic_file.h"
#include "image/png.h"

#include <cmath>

namespace hrad {

namespace {

// Names in header comments: PLY comments end at the line break
std::string oneLine(std::string s) {
  for (char &c : s)
    if (c == '\n' || c == '\r') c = ' ';
  return s;
}

uint8_t byteOf(double encoded) {
  return uint8_t(std::lround(255.0 * std::clamp(encoded, 0.0, 1.0)));
}

}  // namespace

void writeMeshPLY(const Diagnostics &d, const std::string &path, bool ascii) {
  const Solver &s = *d.solver;
  const Hierarchy &h = s.hierarchy();
  const Scene &scene = s.scene();
  const LeafMesh &m = d.mesh;

  std::string header = "ply\n";
  header += detail::PlyRecords::format(ascii);
  header += "comment hrad leaf mesh of " + oneLine(scene.path) + "\n";
  header +=
      "comment rad/irr: radiosity and irradiance W/m^2; error: max own-link oracle error / "
      "threshold; error_path: max over the element and its ancestors\n";
  header += "comment display colour: sRGB of radiance * " + std::to_string(d.displayScale) + "\n";
  for (int r = 0; r < kReasonCount; ++r)
    header +=
        "comment reason " + std::to_string(r) + " " + refineReasonName(RefineReason(r)) + "\n";
  for (size_t i = 0; i < scene.materials.size(); ++i)
    header +=
        "comment material " + std::to_string(i) + " " + oneLine(scene.materials[i].name) + "\n";
  header +=
      "comment reason: the leaf's own (none, or min-area stop); split_reason: why its parent "
      "was subdivided\n";
  header += "comment flagged 1: hrad check reported a warning or error for the input face\n";
  header += "element vertex " + std::to_string(m.positions.size()) + "\n";
  header += "property float x\nproperty float y\nproperty float z\n";
  header += "property float nx\nproperty float ny\nproperty float nz\n";
  header += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  header += "element face " + std::to_string(m.triangles.size()) + "\n";
  header += "property list uchar int vertex_indices\n";
  for (const char *name : {"patch", "material", "element"})
    header += std::string("property int ") + name + "\n";
  header += "property uchar depth\n";
  for (const char *name : {"rad_r", "rad_g", "rad_b", "irr_r", "irr_g", "irr_b"})
    header += std::string("property float ") + name + "\n";
  header += "property int links\nproperty int links_total\n";
  header += "property float error\nproperty float error_path\n";
  header += "property uchar reason\nproperty uchar split_reason\nproperty uchar flagged\n";
  header += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  header += "end_header\n";

  detail::PlyRecords rec(ascii);
  for (size_t v = 0; v < m.positions.size(); ++v) {
    for (int k = 0; k < 3; ++k) rec.f32(m.positions[v][k]);
    for (int k = 0; k < 3; ++k) rec.f32(m.normals[v][k]);
    for (int k = 0; k < 3; ++k) rec.u8(byteOf(m.colors[v][k]));
    rec.endRecord();
  }
  for (size_t t = 0; t < m.triangles.size(); ++t) {
    uint32_t id = m.triangleElement[t];
    const Element &e = h[id];
    rec.u8(3);
    for (uint32_t v : m.triangles[t]) rec.i32(int32_t(v));
    rec.i32(int32_t(e.patch));
    rec.i32(int32_t(scene.patches[e.patch].material));
    rec.i32(int32_t(id));
    rec.u8(e.depth);
    const RGB &B = s.radiosity(id), &H = s.irradiance(id);
    for (int k = 0; k < 3; ++k) rec.f32(B[k]);
    for (int k = 0; k < 3; ++k) rec.f32(H[k]);
    rec.i32(int32_t(d.ownLinks[id]));
    rec.i32(int32_t(d.totalLinks[id]));
    rec.f32(d.error[id]);
    rec.f32(d.errorPath[id]);
    rec.u8(reasonCode(e.reason));
    rec.u8(e.parent == kInvalidId ? 0 : reasonCode(h[e.parent].reason));
    rec.u8(d.flagged[e.patch]);
    RGB c = displayColor(B, d.displayScale);
    for (int k = 0; k < 3; ++k) rec.u8(byteOf(c[k]));
    rec.endRecord();
  }
  writeFileAtomically(
      path, [&](std::ostream &out) { out << header << rec.data(); }, true);
}

void writeLinksPLY(const Diagnostics &d, const LinkSelection &links, const std::string &path,
                   bool ascii) {
  const Solver &s = *d.solver;
  const Hierarchy &h = s.hierarchy();
  const ClusterTree &tree = s.clusters();
  const size_t n = links.size();
  std::string header = "ply\n";
  header += detail::PlyRecords::format(ascii);
  header += "comment hrad links of " + oneLine(s.scene().path) +
            ": receiver centroid (vertex1) to source centroid (vertex2)\n";
  header += "comment form_factor: F of the link; receiver_level, source_level: element depths\n";
  header +=
      "comment cluster 1: a cluster link, from group `source` (a cluster node) of "
      "source_patches patches to the root of a patch\n";
  header += "element vertex " + std::to_string(2 * n) + "\n";
  header += "property float x\nproperty float y\nproperty float z\n";
  header += "element edge " + std::to_string(n) + "\n";
  header += "property int vertex1\nproperty int vertex2\nproperty float form_factor\n";
  header += "property uchar receiver_level\nproperty uchar source_level\n";
  header += "property int receiver\nproperty int source\n";
  header += "property uchar cluster\nproperty int source_patches\n";
  header += "end_header\n";
  detail::PlyRecords rec(ascii);
  auto point = [&](const Vec3 &p) {
    for (int c = 0; c < 3; ++c) rec.f32(p[c]);
    rec.endRecord();
  };
  for (uint32_t k : links.links) {
    const Link &l = s.links()[k];
    point(h[l.receiver].centroid), point(h[l.source].centroid);
  }
  for (size_t i = 0; i < links.clusterLinks.size(); ++i) {
    const ClusterLink &l = s.clusterLinks()[links.clusterLinks[i]];
    point(h[links.clusterPatches[i]].centroid), point(tree[l.source].center);
  }
  size_t i = 0;
  auto edge = [&](double F, int rl, int sl, uint32_t r, uint32_t src, bool cluster,
                  uint32_t patches) {
    rec.i32(int32_t(2 * i));
    rec.i32(int32_t(2 * i + 1));
    rec.f32(float(F));
    rec.u8(uint8_t(rl));
    rec.u8(uint8_t(sl));
    rec.i32(int32_t(r));
    rec.i32(int32_t(src));
    rec.u8(cluster ? 1 : 0);
    rec.i32(int32_t(patches));
    rec.endRecord();
    ++i;
  };
  for (uint32_t k : links.links) {
    const Link &l = s.links()[k];
    edge(l.F, h[l.receiver].depth, h[l.source].depth, l.receiver, l.source, false, 1);
  }
  for (size_t j = 0; j < links.clusterLinks.size(); ++j) {
    const ClusterLink &l = s.clusterLinks()[links.clusterLinks[j]];
    const uint32_t r = links.clusterPatches[j];
    edge(s.clusterLinkData().formFactor(l, r), 0, 0, r, l.source, true, tree[l.source].count);
  }
  writeFileAtomically(
      path, [&](std::ostream &out) { out << header << rec.data(); }, true);
}

}  // namespace hrad
