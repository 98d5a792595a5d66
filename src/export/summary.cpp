// The JSON summary of a solve (export.h).
#include "export/export.h"

#include "core/atomic_file.h"
#include "core/stats.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <map>
#include <numeric>

namespace hrad {

namespace {

using json = nlohmann::json;

json rgb(const RGB &c) {
  return {c.r, c.g, c.b};
}

const char *oracleName(OracleKind k) {
  return k == OracleKind::BFA ? "bfa" : "error";
}

// Elements, leaves and reasons per depth
void addDepthCounts(json &j, const Hierarchy &h) {
  const int depths = h.maxDepth() + 1;
  std::vector<size_t> elements(size_t(depths), 0), leaves(size_t(depths), 0);
  size_t reasonsSplit[kReasonCount] = {}, reasonsLeaf[kReasonCount] = {};
  for (uint32_t id = 0; id < h.size(); ++id) {
    const Element &e = h[id];
    ++elements[e.depth];
    if (e.isLeaf()) {
      ++leaves[e.depth];
      ++reasonsLeaf[reasonCode(e.reason)];
    } else {
      ++reasonsSplit[reasonCode(e.reason)];
    }
  }
  json perDepth = json::array();
  for (int k = 0; k < depths; ++k)
    perDepth.push_back({{"depth", k}, {"elements", elements[k]}, {"leaves", leaves[k]}});
  j["per_depth"] = perDepth;
  json reasons = {{"subdivided", json::object()}, {"leaves", json::object()}};
  for (int r = 0; r < kReasonCount; ++r) {
    const char *name = refineReasonName(RefineReason(r));
    reasons["subdivided"][name] = reasonsSplit[r];
    reasons["leaves"][name] = reasonsLeaf[r];
  }
  j["refinement_reasons"] = reasons;
}

// Links per (receiver depth, source depth)
json linksPerLevel(const Solver &s) {
  const Hierarchy &h = s.hierarchy();
  std::map<std::pair<int, int>, size_t> pairs;
  for (const Link &l : s.links()) ++pairs[{h[l.receiver].depth, h[l.source].depth}];
  json levels = json::array();
  for (const auto &[key, count] : pairs)
    levels.push_back(
        {{"receiver_depth", key.first}, {"source_depth", key.second}, {"links", count}});
  return levels;
}

// Memory per structure
json memoryJSON(const Solver &s) {
  const Hierarchy &h = s.hierarchy();
  size_t linkBytes = s.links().size() * sizeof(Link) + (h.size() + 1) * sizeof(uint32_t);
  size_t total = s.memoryBytes();
  return {{"hierarchy", h.memoryBytes()},
          {"links", linkBytes},
          {"per_element_arrays", total - std::min(total, h.memoryBytes() + linkBytes)},
          {"solver_total", total},
          {"peak_rss", peakMemoryBytes()}};
}

json elementJSON(const Diagnostics &d, uint32_t id) {
  const Scene &scene = d.solver->scene();
  const Element &e = d.solver->hierarchy()[id];
  const Patch &P = scene.patches[e.patch];
  return {{"element", id},
          {"patch", e.patch},
          {"object", scene.objects[P.object]},
          {"material", scene.materials[P.material].name},
          {"face", P.face},
          {"file", P.loc.file},
          {"line", P.loc.line},
          {"centroid", {e.centroid.x, e.centroid.y, e.centroid.z}},
          {"depth", e.depth},
          {"area", e.area},
          {"leaf", e.isLeaf()},
          {"links", d.ownLinks[id]},
          {"reason", refineReasonName(e.reason)},
          {"error", d.error[id]}};
}

// The ten worst elements by their own links' error
void addWorstElements(json &j, const Diagnostics &d) {
  const Solver &s = *d.solver;
  std::vector<uint32_t> order(s.hierarchy().size());
  std::iota(order.begin(), order.end(), 0u);
  size_t worstCount = std::min<size_t>(10, order.size());
  std::partial_sort(order.begin(), order.begin() + ptrdiff_t(worstCount), order.end(),
                    [&](uint32_t a, uint32_t b) {
                      return d.error[a] != d.error[b] ? d.error[a] > d.error[b] : a < b;
                    });
  json worst = json::array();
  for (size_t i = 0; i < worstCount; ++i) worst.push_back(elementJSON(d, order[i]));
  j["error"] = {{"definition", "max over the element's own links of the oracle error / threshold"},
                {"oracle", oracleName(s.options().oracle)},
                {"threshold_watts", d.threshold},
                {"max", worstCount ? double(d.error[order[0]]) : 0.0}};
  j["worst_elements"] = worst;
}

// Energy balance, W
json energyJSON(const EnergyBalance &E) {
  double emitted = luminance(E.emitted);
  double rest = emitted - luminance(E.absorbed) - luminance(E.escaped) - luminance(E.unconverged);
  return {{"emitted", rgb(E.emitted)},
          {"absorbed", rgb(E.absorbed)},
          {"absorbed_back", rgb(E.absorbedBack)},
          {"escaped", rgb(E.escaped)},
          {"unconverged", rgb(E.unconverged)},
          {"relative_imbalance", emitted > 0.0 ? rest / emitted : 0.0}};
}

json optionsJSON(const SolverOptions &o) {
  return {{"eps", o.eps},
          {"min_area", o.minArea},
          {"oracle", oracleName(o.oracle)},
          {"visibility_samples", o.visibilitySamples},
          {"tolerance", o.tolerance}};
}

json statsJSON(const SolveStats &st) {
  return {{"iterations", st.iterations},
          {"refine_passes", st.refinePasses},
          {"converged", st.converged},
          {"rays", st.rays},
          {"seconds_linking", st.secondsLinking},
          {"seconds_solving", st.secondsSolving},
          {"seconds_total", st.secondsTotal}};
}

// The patches the check report's findings flag
json flaggedPatches(const Diagnostics &d) {
  const Scene &scene = d.solver->scene();
  json flagged = json::array();
  for (uint32_t p = 0; p < d.flagged.size(); ++p)
    if (d.flagged[p])
      flagged.push_back({{"patch", p},
                         {"face", scene.patches[p].face},
                         {"object", scene.objects[scene.patches[p].object]},
                         {"findings", d.findingCodes[p]}});
  return flagged;
}

}  // namespace

std::string summaryJSON(const Diagnostics &d) {
  const Solver &s = *d.solver;
  const Hierarchy &h = s.hierarchy();
  const Scene &scene = s.scene();
  json j;
  j["scene"] = scene.path;
  j["patches"] = h.patchCount();
  j["elements"] = h.size();
  j["leaves"] = h.leafCount();
  j["links"] = s.links().size();
  j["cluster_links"] = s.clusterLinks().size();
  j["cluster_links_to_groups"] = s.clusterLinkData().groupLinkCount(s.clusterLinks());
  j["max_depth"] = h.maxDepth();
  addDepthCounts(j, h);
  j["links_per_level"] = linksPerLevel(s);
  j["memory_bytes"] = memoryJSON(s);
  addWorstElements(j, d);
  j["energy"] = energyJSON(s.energy());
  j["options"] = optionsJSON(s.options());
  j["stats"] = statsJSON(s.stats());
  // The hrad check report, and the patches its findings flag
  j["check"] = json::parse(reportToJson(d.check));
  j["flagged_patches"] = flaggedPatches(d);
  return j.dump(2) + "\n";
}

void writeSummary(const Diagnostics &d, const std::string &path) {
  std::string text = summaryJSON(d);
  writeFileAtomically(path, [&](std::ostream &out) { out << text; });
}

}  // namespace hrad
