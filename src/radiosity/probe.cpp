#include "radiosity/probe.h"

#include "core/random.h"
#include "radiosity/formfactor.h"
#include "radiosity/oracle.h"

#include <cstring>

namespace hrad {

namespace {

uint64_t pointSeed(const Vec3 &x, const Vec3 &n) {
  uint64_t h = 0;
  for (int i = 0; i < 3; ++i) {
    uint64_t bits;
    std::memcpy(&bits, &x[i], sizeof bits);
    h = hashIds(h, bits);
    std::memcpy(&bits, &n[i], sizeof bits);
    h = hashIds(h, bits);
  }
  return h;
}

struct ProbeScratch {
  std::vector<std::vector<Vec3>> polys;
  std::vector<Vec3> points;
  std::vector<Segment> segments;
  std::vector<uint8_t> visible;
  std::vector<double> passed;  // in scenes with thin glass
  std::vector<double> weights;
};

// Unoccluded kernel from (x, n) to element id, and the visible fraction with `samples` rays.
double visibleKernel(const Solver &solver, uint32_t id, const Vec3 &x, const Vec3 &n, int samples,
                     uint64_t seed, ProbeScratch &s, double *unoccluded = nullptr) {
  const Hierarchy &h = solver.hierarchy();
  h.polygons3D(id, s.polys);
  const Vec3 &normal = h.patchOf(id).normal;
  double f = pointToPolygons(x, n, s.polys, normal);
  if (unoccluded) *unoccluded = f;
  if (!(f > 0.0)) return 0.0;
  // Kernel-weighted visible fraction of the sample points
  h.stratified(id, samples, hashIds(seed, id), s.points);
  s.segments.clear();
  s.weights.clear();
  if (appendWeightedSegments(x, n, s.points, normal, solver.visibility().epsilon(), s.segments,
                             s.weights) == 0)
    return f;
  if (solver.visibility().hasGlass()) {
    // Through thin glass, the fraction the panes pass, as the links carry it
    s.passed.resize(s.segments.size());
    solver.visibility().passedFractions(s.segments, s.passed);
    double wv = 0.0, wsum = 0.0;
    for (size_t i = 0; i < s.segments.size(); ++i) {
      wsum += s.weights[i];
      wv += s.weights[i] * s.passed[i];
    }
    return f * wv / wsum;
  }
  s.visible.resize(s.segments.size());
  solver.visibility().visible(s.segments, s.visible);
  double wv = 0.0, wsum = 0.0;
  for (size_t i = 0; i < s.segments.size(); ++i) {
    wsum += s.weights[i];
    wv += s.visible[i] ? s.weights[i] : 0.0;
  }
  return f * wv / wsum;
}

void indirectFrom(const Solver &solver, uint32_t id, const Vec3 &x, const Vec3 &n,
                  const ProbeOptions &o, uint64_t seed, ProbeScratch &s, RGB &sum) {
  const Hierarchy &h = solver.hierarchy();
  const Element &e = h[id];
  RGB reflected = solver.radiosity(id) - solver.emission(id);
  if (!(maxComponent(reflected) > 0.0)) return;
  if (e.isLeaf()) {
    sum += reflected * visibleKernel(solver, id, x, n, o.indirectSamples, seed, s);
    return;
  }
  // Skip whole subtrees that x cannot see
  h.polygons3D(id, s.polys);
  double f = pointToPolygons(x, n, s.polys, h.patchOf(id).normal);
  // A zero kernel means x is behind the element or the element behind x: so are its children
  if (!(f > 0.0)) return;
  for (uint32_t c = e.firstChild; c < e.firstChild + e.childCount; ++c)
    indirectFrom(solver, c, x, n, o, seed, s, sum);
}

}  // namespace

RGB probeDirect(const Solver &solver, const Vec3 &x, const Vec3 &n, const ProbeOptions &o) {
  ProbeScratch s;
  uint64_t seed = pointSeed(x, n);
  RGB sum(0.0);
  const Hierarchy &h = solver.hierarchy();
  for (uint32_t p = 0; p < h.patchCount(); ++p) {
    RGB E = solver.emission(p);
    if (!(maxComponent(E) > 0.0)) continue;
    sum += E * visibleKernel(solver, p, x, n, o.directSamples, seed, s);
  }
  if (!solver.directLight().empty()) sum += solver.directLight().at(x, n, o.direct, seed).total();
  return sum;
}

RGB probeIndirect(const Solver &solver, const Vec3 &x, const Vec3 &n, const ProbeOptions &o) {
  ProbeScratch s;
  uint64_t seed = pointSeed(x, n);
  RGB sum(0.0);
  for (uint32_t p = 0; p < solver.hierarchy().patchCount(); ++p)
    indirectFrom(solver, p, x, n, o, seed, s, sum);
  return sum;
}

RGB probeIrradiance(const Solver &solver, const Vec3 &x, const Vec3 &n, const ProbeOptions &o) {
  return probeDirect(solver, x, n, o) + probeIndirect(solver, x, n, o);
}

}  // namespace hrad
