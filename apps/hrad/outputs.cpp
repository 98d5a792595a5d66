#include "outputs.h"

#include "core/atomic_file.h"
#include "core/csv.h"
#include "core/log.h"
#include "core/stats.h"
#include "light/photometric_file.h"

#include <nlohmann/json.hpp>

#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>

namespace hrad::cli {

namespace {
// Shortest round-tripping text of a double
std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}
nlohmann::json rgb(const RGB &c) {
  return {c.r, c.g, c.b};
}
}  // namespace

void writeElementsCSV(const Solver &s, const std::string &path) {
  const Hierarchy &h = s.hierarchy();
  const Scene &scene = s.scene();
  writeFileAtomically(path, [&](std::ostream &out) {
    out << "patch,object,material,element,depth,reason,area,cx,cy,cz,nx,ny,nz,"
           "rad_r,rad_g,rad_b,irr_r,irr_g,irr_b,links,links_total\n";
    for (uint32_t id = 0; id < h.size(); ++id) {
      const Element &e = h[id];
      if (!e.isLeaf()) continue;
      const Patch &p = scene.patches[e.patch];
      // Cluster links land on the patch's root element
      const uint32_t clustered = s.clusterLinkCount(e.patch);
      uint32_t total = clustered;
      for (uint32_t a = id; a != kInvalidId; a = h[a].parent)
        total += s.linkEnd(a) - s.linkBegin(a);
      const uint32_t own = s.linkEnd(id) - s.linkBegin(id) + (id == e.patch ? clustered : 0);
      const RGB &B = s.radiosity(id), &H = s.irradiance(id);
      out << e.patch << ',' << csvField(scene.objects[p.object]) << ','
          << csvField(scene.materials[p.material].name) << ',' << id << ',' << int(e.depth) << ','
          << csvField(refineReasonName(e.reason)) << ',' << num(e.area) << ',' << num(e.centroid.x)
          << ',' << num(e.centroid.y) << ',' << num(e.centroid.z) << ',' << num(p.normal.x) << ','
          << num(p.normal.y) << ',' << num(p.normal.z) << ',' << num(B.r) << ',' << num(B.g) << ','
          << num(B.b) << ',' << num(H.r) << ',' << num(H.g) << ',' << num(H.b) << ',' << own << ','
          << total << '\n';
    }
  });
}

void guardOutputs(const Scene &scene, const std::vector<NamedOutput> &outputs,
                  const std::vector<std::string> &extraInputs) {
  for (const std::string &path : scene.inputFiles) protectInput(path);
  for (const std::string &path : extraInputs) protectInput(path);
  for (const NamedOutput &o : outputs)
    if (!o.path.empty()) checkNotAnInput(o.path, o.option + " " + o.path);
  // Two outputs of one run naming the same file: the second would silently replace the first
  std::vector<std::pair<std::string, const NamedOutput *>> seen;
  for (const NamedOutput &o : outputs) {
    if (o.path.empty()) continue;
    const std::string target = resolveOutputPath(o.path);
    struct stat st;
    std::string key;
    if (::stat(target.c_str(), &st) == 0) {
      if (!S_ISREG(st.st_mode)) continue;  // devices and FIFOs take any number of writes
      key = std::to_string(st.st_dev) + ":" + std::to_string(st.st_ino);
    } else {
      std::error_code ec;
      key = std::filesystem::weakly_canonical(std::filesystem::absolute(target), ec).string();
    }
    for (const auto &[k, other] : seen)
      if (k == key)
        throw Error(FileLoc{o.path}, other->option + " " + other->path + " and " + o.option + " " +
                                         o.path + " name the same file: give each its own");
    seen.emplace_back(key, &o);
  }
}

void noteLoaderWarnings(const Scene &scene) {
  // Codes capped while loading are summarised by a "diagnostics-truncated" entry counting the rest
  std::map<std::string, Severity> severityOf;
  for (const Diagnostic &d : scene.diagnostics) severityOf.emplace(d.code, d.severity);
  size_t warnings = 0;
  for (const Diagnostic &d : scene.diagnostics) {
    warnings += d.severity == Severity::Warning;
    if (d.code != "diagnostics-truncated") continue;
    const size_t open = d.message.find(" more '"), close = d.message.find('\'', open + 7);
    if (open == std::string::npos || close == std::string::npos) continue;
    auto it = severityOf.find(d.message.substr(open + 7, close - open - 7));
    if (it != severityOf.end() && it->second == Severity::Warning) warnings += size_t(d.value);
  }
  if (warnings == 0 || quiet()) return;
  std::fprintf(stderr, "%zu warning%s while loading %s; `hrad check %s` lists them\n", warnings,
               warnings == 1 ? "" : "s", scene.path.c_str(), scene.path.c_str());
}

void noteLightSources(const Scene &scene) {
  if (quiet()) return;
  // Each photometric file once: the flux of its table beside the lumens the file states
  std::map<std::string, int> count;
  std::vector<const light::PhotometricData *> files;
  for (const light::Luminaire &l : scene.luminaires) {
    if (!l.photometry) continue;
    if (count[l.photometry->file]++ == 0) files.push_back(l.photometry.get());
  }
  for (const light::PhotometricData *f : files) {
    std::string stated;
    char part[160];
    if (f->ratedLumens) {
      std::snprintf(part, sizeof part,
                    "; the file states %.6g lm of lamps (the table %.1f%% of it)", *f->ratedLumens,
                    100.0 * f->flux() / *f->ratedLumens);
      stated += part;
    }
    if (f->statedLuminaireLumens) {
      std::snprintf(part, sizeof part, "; %.6g lm from the luminaire", *f->statedLuminaireLumens);
      stated += part;
    }
    if (!f->ratedLumens && !f->statedLuminaireLumens) stated = "; absolute photometry";
    std::fprintf(stderr, "luminaire %s (%s, %d in the scene): %.6g lm from its table%s\n",
                 f->file.c_str(), f->format.c_str(), count[f->file], f->flux(), stated.c_str());
  }
  // The sun where the scene gives a date, time and place
  if (scene.daylight.sun) {
    const Vec3 &d = scene.daylight.sun->direction;  // local: x east, y north, z up
    double azimuth = std::atan2(d.x, d.y) * 180.0 / kPi;
    if (azimuth < 0.0) azimuth += 360.0;
    std::fprintf(stderr, "sun: azimuth %.2f deg (clockwise from north), elevation %.2f deg\n",
                 azimuth, std::asin(std::clamp(d.z, -1.0, 1.0)) * 180.0 / kPi);
  }
}

void writeStatsJSON(const Solver &s, const std::string &path, double secondsLoading) {
  const Hierarchy &h = s.hierarchy();
  const SolveStats &st = s.stats();
  const EnergyBalance &e = s.energy();
  nlohmann::json j;
  std::map<int, size_t> perDepth;
  for (uint32_t id = 0; id < h.size(); ++id) perDepth[h[id].depth]++;
  nlohmann::json depth = nlohmann::json::object();
  for (auto [d, n] : perDepth) depth[std::to_string(d)] = n;
  j["counts"] = {{"patches", h.patchCount()},
                 {"elements", h.size()},
                 {"leaves", h.leafCount()},
                 {"links", s.links().size()},
                 {"cluster_links", s.clusterLinks().size()},
                 {"cluster_links_to_groups", s.clusterLinkData().groupLinkCount(s.clusterLinks())},
                 {"max_depth", h.maxDepth()},
                 {"elements_per_depth", depth}};
  j["time_seconds"] = {{"load", secondsLoading},
                       {"linking", st.secondsLinking},
                       {"linking_enclosure_test", st.secondsEnclosure},
                       {"iterating", st.secondsSolving},
                       {"solve_total", st.secondsTotal}};
  j["rays"] = st.rays;
  j["link_estimates"] = st.linkEstimates;
  j["link_estimates_clear"] = st.clearEstimates;
  j["cluster_visibility_draws"] = st.clusterVisibilityDraws;
  j["refine_passes"] = st.refinePasses;
  j["iterations"] = st.iterations;
  j["converged"] = st.converged;
  j["interrupted"] = st.cancelled;
  j["memory_bytes"] = {
      {"peak_rss", peakMemoryBytes()},
      {"solver", s.memoryBytes()},
      {"links", s.links().capacity() * sizeof(Link)},
      {"hierarchy", h.memoryBytes()},
      // the solver's memory per link (elements included), and one link's size
      {"bytes_per_link",
       s.links().empty() ? 0.0 : double(s.memoryBytes()) / double(s.links().size())},
      {"link_struct_bytes", sizeof(Link)}};
  double emitted = luminance(e.emitted);
  auto frac = [&](const RGB &v) { return emitted > 0.0 ? luminance(v) / emitted : 0.0; };
  j["energy"] = {{"emitted_w", rgb(e.emitted)},
                 {"absorbed_w", rgb(e.absorbed)},
                 {"absorbed_back_w", rgb(e.absorbedBack)},
                 {"escaped_w", rgb(e.escaped)},
                 {"unconverged_w", rgb(e.unconverged)},
                 {"absorbed_fraction", frac(e.absorbed)},
                 {"absorbed_back_fraction", frac(e.absorbedBack)},
                 {"escaped_fraction", frac(e.escaped)},
                 {"unconverged_fraction", frac(e.unconverged)},
                 {"balance_error_fraction", frac(e.emitted - e.absorbed - e.escaped)}};
  const SolverOptions &o = s.options();
  j["options"] = {{"eps", o.eps},
                  {"min_area", o.minArea},
                  {"oracle", o.oracle == OracleKind::Error ? "error" : "bfa"},
                  {"visibility_samples", o.visibilitySamples},
                  {"tolerance", o.tolerance},
                  {"clusters", o.clusters},
                  {"cluster_groups", o.clusterGroups}};
  writeFileAtomically(path, [&](std::ostream &out) { out << j.dump(2) << '\n'; });
}

}  // namespace hrad::cli
