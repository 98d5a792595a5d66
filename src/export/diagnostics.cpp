#include "export/diagnostics.h"

#include "image/png.h"

#include <algorithm>
#include <cmath>
#include <set>

namespace hrad {

double linkError(const Solver &s, const Link &l) {
  const Hierarchy &h = s.hierarchy();
  const Element &r = h[l.receiver];
  const double Bs = luminance(s.radiosity(l.source));
  if (s.options().oracle == OracleKind::BFA) return Bs * double(l.F) * r.area;
  const double rho = s.errorReflectance(l.receiver);
  return rho * r.area *
         (Bs * (double(l.kernelSpread) + double(l.visibilitySpread)) +
          double(l.F) * s.radiositySpread(l.source));
}

RGB displayColor(const RGB &B, double displayScale) {
  RGB c = B * (kInvPi * displayScale);
  return {srgbEncode(c.r), srgbEncode(c.g), srgbEncode(c.b)};
}

Diagnostics analyze(const Solver &s, CheckReport check) {
  const Hierarchy &h = s.hierarchy();
  const Scene &scene = s.scene();
  Diagnostics d;
  d.solver = &s;
  d.check = std::move(check);
  double emitted = luminance(scene.emittedPower());
  d.threshold = s.options().eps * (emitted > 0.0 ? emitted : 1.0);

  // Link counts and errors; parents precede their children in the arena
  const size_t n = h.size();
  d.ownLinks.assign(n, 0);
  d.totalLinks.assign(n, 0);
  d.error.assign(n, 0.0f);
  d.errorPath.assign(n, 0.0f);
  for (uint32_t id = 0; id < n; ++id) {
    d.ownLinks[id] = s.linkEnd(id) - s.linkBegin(id);
    // Cluster links land on the root element (their error is below the threshold by
    // construction, src/radiosity/cluster.h)
    if (h[id].parent == kInvalidId) d.ownLinks[id] += s.clusterLinkCount(h[id].patch);
    double worst = 0.0;
    for (uint32_t k = s.linkBegin(id); k < s.linkEnd(id); ++k)
      worst = std::max(worst, linkError(s, s.links()[k]));
    d.error[id] = float(worst / d.threshold);
    uint32_t parent = h[id].parent;
    d.totalLinks[id] = d.ownLinks[id] + (parent == kInvalidId ? 0 : d.totalLinks[parent]);
    d.errorPath[id] = std::max(d.error[id], parent == kInvalidId ? 0.0f : d.errorPath[parent]);
  }

  // Input faces with warnings or errors, mapped to the patches made from them
  std::vector<std::set<std::string>> codesOfFace(scene.input.faces.size());
  for (const Diagnostic &f : d.check.findings)
    if (f.severity != Severity::Info && f.face >= 0 && size_t(f.face) < codesOfFace.size())
      codesOfFace[size_t(f.face)].insert(f.code);
  d.flagged.assign(scene.patches.size(), 0);
  d.findingCodes.assign(scene.patches.size(), {});
  for (uint32_t p = 0; p < scene.patches.size(); ++p) {
    uint32_t face = scene.patches[p].face;
    if (face >= codesOfFace.size() || codesOfFace[face].empty()) continue;
    d.flagged[p] = 1;
    d.findingCodes[p].assign(codesOfFace[face].begin(), codesOfFace[face].end());
  }

  // Display scale: log-average radiance luminance over the leaves, area-weighted
  double sumLog = 0.0, sumArea = 0.0;
  for (uint32_t id = 0; id < n; ++id) {
    const Element &e = h[id];
    double L = luminance(s.radiosity(id)) * kInvPi;
    if (!e.isLeaf() || !(L > 0.0) || !std::isfinite(L)) continue;
    sumLog += e.area * std::log(L);
    sumArea += e.area;
  }
  d.displayScale = sumArea > 0.0 ? 0.18 / std::exp(sumLog / sumArea) : 1.0;
  d.mesh = buildLeafMesh(s, d.displayScale);
  return d;
}

}  // namespace hrad
