// Exports of a solved scene for inspection in other tools: the leaf mesh as PLY or glTF 2.0, the
// links of one element as line segments (PLY edges or OBJ lines), and a JSON summary.
//
// All files are written atomically and are deterministic for a given solve. Coordinates are in
// scene units, radiosity and irradiance in W/m^2, form factors dimensionless. The per-face
// quantities (PLY) and per-patch facts (glTF node extras) are those of diagnostics.h. Paths with
// an unknown extension throw hrad::Error naming the path.
#pragma once

#include "export/diagnostics.h"

#include <string>
#include <vector>

namespace hrad {

// PLY 1.0 of the leaf mesh (binary little-endian unless ascii). Vertex: x y z (float),
// nx ny nz (float), red green blue (uchar, the display colour). Face: vertex_indices
// (uchar count, int indices), then patch, material, element (int), depth (uchar), rad_r/g/b and
// irr_r/g/b (float, W/m^2), links and links_total (int), error and error_path (float),
// reason (uchar code: the leaf's own, none or min-area stop), split_reason (uchar code: why
// its parent was subdivided; 0 for a root), flagged (uchar), red green blue (uchar: the leaf's flat
// display colour). Header comments map reason codes and material ids to names.
void writeMeshPLY(const Diagnostics &d, const std::string &path, bool ascii = false);

// glTF 2.0: ".gltf" (JSON plus a ".bin" of the same stem beside it) or ".glb" (one file). One
// node and mesh per patch, named "<object>#<patch>", with extras {patch, object, face, material,
// flagged, findings}; one material per scene material (named after it, KHR_materials_unlit,
// white base colour, reflectance and emission in extras) so viewers show COLOR_0, the
// solution's display colour (linear, as glTF requires). Attributes POSITION, NORMAL, COLOR_0;
// uint32 indices.
void writeGLTF(const Diagnostics &d, const std::string &path);

// The links selected by spec: "ID" (an element id: the links it gathers itself) or "patch:P"
// (every link gathered by an element of patch P's quadtree). `links` indexes solver.links(),
// `clusterLinks` solver.clusterLinks() (the cluster links that reach a patch land on its root
// element, so they are selected with it: its own, then its groups'), both in order, with
// `clusterPatches` the patch each cluster link is drawn to. Throws hrad::Error for a malformed
// spec or an id out of range.
struct LinkSelection {
  std::vector<uint32_t> links, clusterLinks, clusterPatches;
  size_t size() const { return links.size() + clusterLinks.size(); }
};
LinkSelection selectLinks(const Solver &solver, const std::string &spec);

// The selected links as segments from receiver centroid to source centroid (a cluster link's:
// to the area centroid of its group of patches): ".ply" (2 vertices per link; edge: vertex1
// vertex2 (int), form_factor (float), receiver_level and source_level (uchar: element depths, 0
// for a cluster link), receiver and source (int: element ids; for a cluster link the receiving
// patch's root and the cluster node), cluster (uchar: 1 for a cluster link) and source_patches
// (int: how many patches the source holds)) or ".obj" (v and l lines, a comment per link with
// the same values: `# link receiver source F level level`, `# cluster_link receiver node F
// patches`).
void writeLinks(const Diagnostics &d, const LinkSelection &links, const std::string &path,
                bool ascii = false);

// The JSON summary: totals (patches, elements, leaves, links), elements and leaves per depth,
// links per (receiver depth, source depth), memory per structure in bytes, refinement reasons
// counted, the ten worst elements by error with their location, the energy balance, the solver
// options and statistics, and the hrad check report. Keys are listed in docs/diagnostics.md.
std::string summaryJSON(const Diagnostics &d);
void writeSummary(const Diagnostics &d, const std::string &path);

// Dispatches on the extension: .ply, .gltf, .glb or .json.
void writeExport(const Diagnostics &d, const std::string &path, bool ascii = false);

}  // namespace hrad
