// Link selection, the OBJ link export and the dispatch on file extensions.
#include "export/export.h"
#include "export/ply_writer.h"

#include "core/atomic_file.h"
#include "core/error.h"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <filesystem>

namespace hrad {

namespace {

std::string extensionOf(const std::string &path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char &c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

// A non-negative integer, the whole string
bool parseIndex(const std::string &text, uint64_t &value) {
  if (text.empty() || text.size() > 12) return false;
  value = 0;
  for (char c : text) {
    if (c < '0' || c > '9') return false;
    value = value * 10 + uint64_t(c - '0');
  }
  return true;
}

void collectSubtree(const Solver &s, uint32_t id, std::vector<uint32_t> &elements) {
  elements.push_back(id);
  const Element &e = s.hierarchy()[id];
  for (uint32_t c = e.firstChild; c < e.firstChild + e.childCount; ++c)
    collectSubtree(s, c, elements);
}

}  // namespace

LinkSelection selectLinks(const Solver &s, const std::string &spec) {
  const Hierarchy &h = s.hierarchy();
  std::vector<uint32_t> elements;
  uint64_t v = 0;
  if (spec.rfind("patch:", 0) == 0) {
    if (!parseIndex(spec.substr(6), v) || v >= h.patchCount())
      throw Error("link selection '" + spec + "': expected patch:P with P in 0.." +
                  std::to_string(h.patchCount() - 1));
    collectSubtree(s, uint32_t(v), elements);
    std::sort(elements.begin(), elements.end());
  } else {
    if (!parseIndex(spec, v) || v >= h.size())
      throw Error("link selection '" + spec + "': expected an element id in 0.." +
                  std::to_string(h.size() - 1) + " or patch:P");
    elements.push_back(uint32_t(v));
  }
  LinkSelection sel;
  for (uint32_t id : elements) {
    for (uint32_t k = s.linkBegin(id); k < s.linkEnd(id); ++k) sel.links.push_back(k);
    if (h[id].parent == kInvalidId)
      for (uint32_t k : s.clusterLinkData().linksReaching(id))
        sel.clusterLinks.push_back(k), sel.clusterPatches.push_back(id);
  }
  return sel;
}

void writeLinks(const Diagnostics &d, const LinkSelection &links, const std::string &path,
                bool ascii) {
  std::string ext = extensionOf(path);
  if (ext == ".ply") return writeLinksPLY(d, links, path, ascii);
  if (ext != ".obj")
    throw Error(FileLoc{path}, "unknown link export format '" + ext + "' (expected .ply or .obj)");
  const Solver &s = *d.solver;
  const Hierarchy &h = s.hierarchy();
  writeFileAtomically(path, [&](std::ostream &out) {
    out << "# hrad links of " << s.scene().path << ": receiver centroid to source centroid\n";
    out << "# per link: receiver source form_factor receiver_level source_level\n";
    out << "# per cluster link: receiver (patch root) cluster_node form_factor source_patches\n";
    char buf[256];
    size_t n = 0;
    for (uint32_t k : links.links) {
      const Link &l = s.links()[k];
      const Vec3 &a = h[l.receiver].centroid, &b = h[l.source].centroid;
      std::snprintf(buf, sizeof buf,
                    "# link %u %u %.9g %d %d\nv %.9g %.9g %.9g\nv %.9g %.9g %.9g\n", l.receiver,
                    l.source, double(l.F), int(h[l.receiver].depth), int(h[l.source].depth), a.x,
                    a.y, a.z, b.x, b.y, b.z);
      out << buf << "l " << 2 * n + 1 << ' ' << 2 * n + 2 << '\n';
      ++n;
    }
    const ClusterTree &tree = s.clusters();
    for (size_t i = 0; i < links.clusterLinks.size(); ++i) {
      const ClusterLink &l = s.clusterLinks()[links.clusterLinks[i]];
      const uint32_t r = links.clusterPatches[i];
      const Vec3 &a = h[r].centroid, &b = tree[l.source].center;
      std::snprintf(buf, sizeof buf,
                    "# cluster_link %u %u %.9g %u\nv %.9g %.9g %.9g\nv %.9g %.9g %.9g\n", r,
                    l.source, s.clusterLinkData().formFactor(l, r), tree[l.source].count, a.x, a.y,
                    a.z, b.x, b.y, b.z);
      out << buf << "l " << 2 * n + 1 << ' ' << 2 * n + 2 << '\n';
      ++n;
    }
  });
}

void writeExport(const Diagnostics &d, const std::string &path, bool ascii) {
  std::string ext = extensionOf(path);
  if (ext == ".ply")
    writeMeshPLY(d, path, ascii);
  else if (ext == ".gltf" || ext == ".glb")
    writeGLTF(d, path);
  else if (ext == ".json")
    writeSummary(d, path);
  else
    throw Error(FileLoc{path},
                "unknown export format '" + ext + "' (expected .ply, .gltf, .glb or .json)");
}

}  // namespace hrad
