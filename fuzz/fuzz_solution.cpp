// libFuzzer target: saved solutions (.hrad) whose checksums hold but whose fields do not.
//
// At start-up a few scenes (bundled ones, and generated ones with clipped cells and cluster links)
// are solved and their solutions decoded. An input picks one of them and is a list of edits to
// its decoded fields: counts (elements, regions, rings, links, arrays), child and parent indices,
// region vertices, values, link and cluster-link endpoints, options. The edited fields are encoded
// again with valid checksums (SolutionFile::encode), so what is tested is the loader's checking of
// the structure and values, then loaded on the scene. When loading succeeds, what `hrad render
// --mode smooth` and `hrad relight` do runs on it: the smooth reconstruction (every patch's leaves
// triangulated) with lookups inside every leaf, and a relight (new emissions, iterations). Only
// hrad::Error may escape; a crash, a hang, a sanitizer report or a value that is not finite in
// those outputs is a finding.
#include "radiosity/solution_file.h"
#include "render/smooth.h"
#include "scene/scene.h"

#include <fuzzer/FuzzedDataProvider.h>
#include <tbb/global_control.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <string>
#include <vector>

namespace {

using hrad::SolutionFile;

struct Base {
  std::unique_ptr<hrad::Scene> scene;
  SolutionFile::Contents contents;
  std::string path;  // where an edited file is written
};

std::string writeScene(const std::string &dir, const std::string &name, const std::string &obj,
                       const std::string &mtl) {
  std::ofstream(dir + "/" + name + ".mtl") << mtl;
  std::ofstream(dir + "/" + name + ".obj") << "mtllib " + name + ".mtl\n" + obj;
  return dir + "/" + name + ".obj";
}

// An L-shaped floor (cut cells: clipped regions) under a lamp, beside a wall
std::string lFloor(const std::string &dir) {
  return writeScene(dir, "lfloor",
                    "usemtl white\nv -2 0 -2\nv -2 0 2\nv 0 0 2\nv 0 0 0\nv 2 0 0\nv 2 0 -2\n"
                    "f 1 2 3 4 5 6\nusemtl light\nv -0.4 2 -0.4\nv 0.4 2 -0.4\nv 0.4 2 0.4\n"
                    "v -0.4 2 0.4\nf 7 8 9 10\nusemtl white\nv -2 0 -2\nv -2 2 -2\nv -2 2 2\n"
                    "v -2 0 2\nf 11 12 13 14\n",
                    "newmtl light\nKd 0 0 0\nKe 10 10 10\nnewmtl white\nKd 0.7 0.7 0.7\n");
}

// A closed room of n x n quads per face under a small light: its patches gather on cluster links
std::string room(const std::string &dir, int n) {
  std::string obj =
      "usemtl light\nv 0.4 0.95 0.4\nv 0.6 0.95 0.4\nv 0.6 0.95 0.6\n"
      "v 0.4 0.95 0.6\nf 1 2 3 4\nusemtl white\n";
  int nv = 4;
  const double faces[6][9] = {{0, 0, 0, 0, 0, 1, 1, 0, 0}, {0, 1, 0, 1, 0, 0, 0, 0, 1},
                              {0, 0, 0, 1, 0, 0, 0, 1, 0}, {0, 0, 1, 0, 1, 0, 1, 0, 0},
                              {0, 0, 0, 0, 1, 0, 0, 0, 1}, {1, 0, 0, 0, 0, 1, 0, 1, 0}};
  char line[128];
  for (const auto &f : faces)
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        const int corners[4][2] = {{i, j}, {i + 1, j}, {i + 1, j + 1}, {i, j + 1}};
        for (const auto &c : corners) {
          double p[3];
          for (int k = 0; k < 3; ++k)
            p[k] = f[k] + f[3 + k] * c[0] / double(n) + f[6 + k] * c[1] / double(n);
          std::snprintf(line, sizeof line, "v %.17g %.17g %.17g\n", p[0], p[1], p[2]);
          obj += line;
        }
        std::snprintf(line, sizeof line, "f %d %d %d %d\n", nv + 1, nv + 2, nv + 3, nv + 4);
        obj += line;
        nv += 4;
      }
  return writeScene(dir, "room", obj,
                    "newmtl light\nKd 0 0 0\nKe 10 10 10\nnewmtl white\nKd 0.7 0.7 0.7\n");
}

struct Fixture {
  std::string dir;
  std::vector<Base> bases;
  tbb::global_control oneThread{tbb::global_control::max_allowed_parallelism, 1};

  Fixture() {
    dir = (std::filesystem::temp_directory_path() / "hrad-fuzz-solution-XXXXXX").string();
    if (!mkdtemp(dir.data())) std::abort();
    const std::string scenes = std::string(HRAD_SOURCE_DIR) + "/scenes/";
    for (const std::string &path :
         {scenes + "shadow/shadow.obj", scenes + "light-leak/light-leak.obj", lFloor(dir),
          room(dir, 4)}) {
      Base b;
      b.scene = std::make_unique<hrad::Scene>(hrad::loadScene(path));
      hrad::SolverOptions o;
      o.eps = 2e-2;
      o.minArea = 1e-3;
      o.visibilitySamples = 2;
      o.maxRefinePasses = 3;
      hrad::Solver solver(*b.scene, o);
      solver.solve();
      b.path = dir + "/edited" + std::to_string(bases.size()) + ".hrad";
      b.contents = std::move(*SolutionFile::decode(SolutionFile::encode(solver), b.path));
      bases.push_back(std::move(b));
    }
  }
  ~Fixture() {
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
  }
};

Fixture &fixture() {
  static Fixture f;
  return f;
}

// Values an edit writes: special ones, the old value nudged, or raw bits
double editDouble(FuzzedDataProvider &in, double old) {
  constexpr double inf = std::numeric_limits<double>::infinity();
  static const double special[] = {0.0,
                                   -0.0,
                                   1.0,
                                   -1.0,
                                   0.5,
                                   2.0,
                                   1e-300,
                                   1e300,
                                   inf,
                                   -inf,
                                   NAN,
                                   5e-324,
                                   1.7976931348623157e308,
                                   1e-12,
                                   1e-6,
                                   4.0};
  switch (in.ConsumeIntegralInRange(0, 3)) {
    case 0:
      return special[in.ConsumeIntegralInRange<size_t>(0, std::size(special) - 1)];
    case 1:
      return old * (1.0 + std::ldexp(double(in.ConsumeIntegral<int8_t>()), -20));
    case 2:
      return old + double(in.ConsumeIntegral<int8_t>()) / 16.0;
    default:
      return in.ConsumeFloatingPoint<double>();
  }
}
float editFloat(FuzzedDataProvider &in, float old) {
  return float(editDouble(in, double(old)));
}
template <class T>
T editInt(FuzzedDataProvider &in, T old, uint64_t n) {
  switch (in.ConsumeIntegralInRange(0, 3)) {
    case 0:
      // Wrapping (as unsigned: a signed option at its maximum plus one is no overflow)
      return T(uint64_t(old) + uint64_t(int64_t(in.ConsumeIntegralInRange<int>(-2, 2))));
    case 1:
      return T(n > 0 ? in.ConsumeIntegralInRange<uint64_t>(0, n) : 0);  // n itself too
    case 2:
      return std::numeric_limits<T>::max();
    default:
      return in.ConsumeIntegral<T>();
  }
}
hrad::Vec2 editVec2(FuzzedDataProvider &in, hrad::Vec2 v) {
  (in.ConsumeBool() ? v.x : v.y) = editDouble(in, in.ConsumeBool() ? v.x : v.y);
  return v;
}
hrad::Vec3 editVec3(FuzzedDataProvider &in, hrad::Vec3 v) {
  const int k = in.ConsumeIntegralInRange(0, 2);
  v[k] = editDouble(in, v[k]);
  return v;
}

template <class V>
size_t pick(FuzzedDataProvider &in, const V &v) {
  return in.ConsumeIntegralInRange<size_t>(0, v.size() - 1);
}

// Resizes, removes or duplicates an item of v
template <class V>
void editCount(FuzzedDataProvider &in, V &v) {
  switch (in.ConsumeIntegralInRange(0, 2)) {
    case 0:
      if (!v.empty()) v.erase(v.begin() + std::ptrdiff_t(pick(in, v)));
      break;
    case 1:
      if (!v.empty()) v.insert(v.begin() + std::ptrdiff_t(pick(in, v)), v[pick(in, v)]);
      break;
    default:
      v.resize(in.ConsumeIntegralInRange<size_t>(0, v.size() + 2));
      break;
  }
}

void editElement(FuzzedDataProvider &in, SolutionFile::Contents &c) {
  auto &elements = c.elements;
  if (elements.empty()) return;
  hrad::Element &e = elements[pick(in, elements)];
  const uint64_t n = elements.size();
  switch (in.ConsumeIntegralInRange(0, 10)) {
    case 0:
      e.cell.lo = editVec2(in, e.cell.lo);
      break;
    case 1:
      e.cell.hi = editVec2(in, e.cell.hi);
      break;
    case 2:
      e.centroid = editVec3(in, e.centroid);
      break;
    case 3:
      e.area = editDouble(in, e.area);
      break;
    case 4:
      e.patch = editInt(in, e.patch, c.header.patchCount);
      break;
    case 5:
      e.parent = editInt(in, e.parent, n);
      break;
    case 6:
      e.firstChild = editInt(in, e.firstChild, n);
      break;
    case 7:
      e.region = editInt(in, e.region, c.regions.size());
      break;
    case 8:
      e.childCount = editInt(in, e.childCount, 5);
      break;
    case 9:
      e.depth = editInt(in, e.depth, 40);
      break;
    default:
      e.reason = hrad::RefineReason(in.ConsumeIntegralInRange(0, 8));
      break;
  }
}

void editRegion(FuzzedDataProvider &in, SolutionFile::Contents &c) {
  if (c.regions.empty()) return;
  hrad::mesh::Region &r = c.regions[pick(in, c.regions)];
  switch (in.ConsumeIntegralInRange(0, 5)) {
    case 0:  // a vertex moved: along an axis, or onto another vertex of the ring
      if (!r.rings.empty()) {
        auto &ring = r.rings[pick(in, r.rings)];
        if (ring.empty()) break;
        auto &q = ring[pick(in, ring)];
        q = in.ConsumeBool() ? editVec2(in, q) : ring[pick(in, ring)];
      }
      break;
    case 1:
      if (!r.rings.empty()) editCount(in, r.rings[pick(in, r.rings)]);
      break;
    case 2:
      editCount(in, r.rings);
      break;
    case 3:
      if (!r.triangles.empty()) {
        auto &t = r.triangles[pick(in, r.triangles)];
        auto &q = t[in.ConsumeIntegralInRange(0, 2)];
        q = editVec2(in, q);
      }
      break;
    case 4:
      editCount(in, r.triangles);
      break;
    default:
      r.area = editDouble(in, r.area);
      break;
  }
}

void editLink(FuzzedDataProvider &in, SolutionFile::Contents &c) {
  auto &links = c.state.links;
  if (links.empty()) return;
  hrad::Link &l = links[pick(in, links)];
  const uint64_t n = c.elements.size();
  switch (in.ConsumeIntegralInRange(0, 6)) {
    case 0:
      l.receiver = editInt(in, l.receiver, n);
      break;
    case 1:
      l.source = editInt(in, l.source, n);
      break;
    case 2:
      l.F = editFloat(in, l.F);
      break;
    case 3:
      l.kernelSpread = editFloat(in, l.kernelSpread);
      break;
    case 4:
      l.visibilitySpread = editFloat(in, l.visibilitySpread);
      break;
    case 5:
      (in.ConsumeBool() ? l.slopeX : l.slopeY) = editFloat(in, l.slopeX);
      break;
    default:
      (in.ConsumeBool() ? l.sourceSlopeX : l.sourceSlopeY) = editFloat(in, l.sourceSlopeY);
  }
}

void editClusterLink(FuzzedDataProvider &in, SolutionFile::Contents &c) {
  auto &links = c.state.clusterLinks;
  if (links.empty()) return;
  hrad::ClusterLink &l = links[pick(in, links)];
  const uint64_t nodes = c.header.clusterNodes;
  switch (in.ConsumeIntegralInRange(0, 4)) {
    case 0:
      l.receiver = editInt(in, l.receiver, nodes);
      break;
    case 1:
      l.source = editInt(in, l.source, nodes);
      break;
    case 2:
      l.visibility = editFloat(in, l.visibility);
      break;
    case 3:
      l.geometricVisibility = editFloat(in, l.geometricVisibility);
      break;
    default:
      l.scale = editFloat(in, l.scale);
      break;
  }
}

void editRadiosity(FuzzedDataProvider &in, SolutionFile::Contents &c) {
  hrad::SolverState &s = c.state;
  const int what = in.ConsumeIntegralInRange(0, 8);
  if (what == 7) {  // the per-element arrays' count, all together (the format stores them so)
    const size_t n = in.ConsumeIntegralInRange<size_t>(0, s.B.size() + 2);
    s.B.resize(n), s.H.resize(n), s.Hleaf.resize(n), s.FleafSum.resize(n), s.spread.resize(n),
        s.enclosed.resize(n);
    return;
  }
  if (what == 8) {
    const size_t n = in.ConsumeIntegralInRange<size_t>(0, s.emission.size() + 2);
    s.emission.resize(n), s.reflectance.resize(n);
    return;
  }
  if (what >= 5) {
    if (s.emission.empty()) return;
    const size_t p = pick(in, s.emission);
    auto &v = what == 5 ? s.emission[p] : s.reflectance[p];
    v[in.ConsumeIntegralInRange(0, 2)] = editDouble(in, v.r);
    return;
  }
  if (s.B.empty()) return;
  const size_t id = pick(in, s.B);
  switch (what) {
    case 0:
      s.B[id][in.ConsumeIntegralInRange(0, 2)] = editDouble(in, s.B[id].g);
      break;
    case 1:
      s.Hleaf[id][in.ConsumeIntegralInRange(0, 2)] = editDouble(in, s.Hleaf[id].g);
      break;
    case 2:
      s.FleafSum[id] = editDouble(in, s.FleafSum[id]);
      break;
    case 3:
      s.spread[id] = editDouble(in, s.spread[id]);
      break;
    default:
      s.enclosed[id] = in.ConsumeIntegral<int8_t>();
      break;
  }
}

void editIndex(FuzzedDataProvider &in, SolutionFile::Contents &c) {
  auto &offset = c.state.linkOffset;
  switch (in.ConsumeIntegralInRange(0, 3)) {
    case 0:
      if (!offset.empty()) {
        uint32_t &o = offset[pick(in, offset)];
        o = editInt(in, o, c.state.links.size());
      }
      break;
    case 1:
      editCount(in, offset);
      break;
    case 2:
      editCount(in, c.state.links);
      break;
    default:
      editCount(in, c.state.clusterLinks);
      break;
  }
}

void editOptions(FuzzedDataProvider &in, SolutionFile::Contents &c) {
  hrad::SolverOptions &o = c.options;
  hrad::SolverState &s = c.state;
  switch (in.ConsumeIntegralInRange(0, 10)) {
    case 0:
      o.eps = editDouble(in, o.eps);
      break;
    case 1:
      o.minArea = editDouble(in, o.minArea);
      break;
    case 2:
      o.visibilitySamples = editInt(in, o.visibilitySamples, 300);
      break;
    case 3:
      o.tolerance = editDouble(in, o.tolerance);
      break;
    case 4:
      o.maxRefinePasses = editInt(in, o.maxRefinePasses, 10);
      break;
    case 5:
      o.maxIterations = editInt(in, o.maxIterations, 1000);
      break;
    case 6:
      o.oracle = hrad::OracleKind(in.ConsumeIntegralInRange(0, 3));
      break;
    case 7:
      o.normalizeEnclosed = in.ConsumeBool(), o.clusters = in.ConsumeBool();
      break;
    case 8:
      s.emittedLuminance = editDouble(in, s.emittedLuminance);
      break;
    case 9:
      s.minArea = editDouble(in, s.minArea);
      break;
    default:
      c.header.clusterNodes = editInt(in, c.header.clusterNodes, 1000);
      break;
  }
}

void expectFinite(const hrad::RGB &v, const char *what) {
  if (std::isfinite(v.r) && std::isfinite(v.g) && std::isfinite(v.b)) return;
  std::fprintf(stderr, "a loaded solution gave a value that is not finite: %s\n", what);
  std::abort();
}

// What `hrad render --mode smooth` builds, looked up inside every leaf
void smooth(const hrad::Solver &solver) {
  const hrad::SmoothRadiosity field(solver);
  const hrad::Hierarchy &h = solver.hierarchy();
  for (uint32_t id = 0; id < h.size(); ++id) {
    if (!h[id].isLeaf()) continue;
    const hrad::Vec2 q = 0.5 * (h[id].cell.lo + h[id].cell.hi);
    const hrad::SmoothRadiosity::Value v = field.lookup(h[id].patch, q);
    expectFinite(v.radiosity, "smooth radiosity");
    expectFinite(v.irradiance, "smooth irradiance");
  }
}

// What `hrad relight` does: every material given a new emission, then iterations
void relight(hrad::Solver &solver) {
  const hrad::Scene &scene = solver.scene();
  for (uint32_t m = 0; m < scene.materials.size(); ++m)
    solver.setMaterialEmission(m, hrad::RGB(m % 2 ? 2.0 : 0.5, 1.0, 0.25));
  solver.iterateOnly();
  const hrad::Hierarchy &h = solver.hierarchy();
  for (uint32_t id = 0; id < h.size(); ++id) {
    expectFinite(solver.radiosity(id), "relit radiosity");
    expectFinite(solver.irradiance(id), "relit irradiance");
  }
  expectFinite(solver.energy().absorbed, "relit absorbed power");
  expectFinite(solver.energy().escaped, "relit escaped power");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  Fixture &f = fixture();
  FuzzedDataProvider in(data, size);
  const Base &base = f.bases[in.ConsumeIntegralInRange<size_t>(0, f.bases.size() - 1)];
  SolutionFile::Contents c = base.contents;
  using Edit = void (*)(FuzzedDataProvider &, SolutionFile::Contents &);
  static const Edit edits[] = {editElement,   editRegion, editLink,   editClusterLink,
                               editRadiosity, editIndex,  editOptions};
  for (int k = 0; k < 16 && in.remaining_bytes() > 0; ++k)
    edits[in.ConsumeIntegralInRange<size_t>(0, std::size(edits) - 1)](in, c);
  try {
    // Written and read as a file, as hrad does
    std::ofstream(base.path, std::ios::binary | std::ios::trunc) << SolutionFile::encode(c);
    std::unique_ptr<hrad::Solver> solver = hrad::loadSolution(base.path, *base.scene);
    smooth(*solver);
    relight(*solver);
  } catch (const hrad::Error &) {
    // Refused (or a relight that diverges): expected for most edits
  }
  return 0;
}
