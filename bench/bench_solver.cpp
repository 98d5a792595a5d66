// bench_solver: the solver's speed, accuracy and memory on one scene (default: the Cornell box).
//
//   bench_solver [scene.obj] [--repeat N] [--fine-factor K]
//
// Figures (each timing is the minimum over --repeat runs, default 3: the machine is shared):
//   solve time at the default options (SolverOptions{}, the "high" preset), wall seconds;
//   error-time ladder: eps from 1e-3 to 2e-5 (other options default), time and error of each;
//   error: area-weighted mean relative irradiance error of the coarse leaves against a solve with
//     eps / K, minArea / K and 16 visibility samples (K = --fine-factor, default 50):
//       err = sum_leaves A |H_coarse - H_fine| / sum_leaves A H_fine   (luminance),
//     H_fine sampled at 16 stratified points of each coarse leaf (leaf lookup in the fine mesh);
//   link rate: link estimates per second of linking time;
//   ray rates: the oracle's segments of every final link (4 receiver points x visibility samples)
//     traced through Visibility::visible one link at a time (the solver's call pattern), against a
//     bare Embree loop over the same rays (rtcOccluded1 each, and rtcOccluded1M in chunks of 64,
//     with the incoherent and the coherent context flag; the fastest is the baseline)
//     on a scene built the same way; all loops run on all cores;
//   bytes per link: Solver::memoryBytes() / links, and sizeof(Link).
// Ratios are against baselines measured in the same run (the bare Embree rate, the fine solve).
#include "bench_util.h"
#include "core/random.h"
#include "core/stats.h"
#include "mesh/polygon2d.h"
#include "radiosity/oracle.h"
#include "radiosity/solver.h"

#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <string>
#include <thread>

using namespace hrad;

namespace {

using bench::cpuModel;
using bench::minSeconds;

// Area-weighted mean relative irradiance error of `coarse` against `fine` (same scene).
double meanRelativeError(const Solver &coarse, const Solver &fine) {
  const Hierarchy &hc = coarse.hierarchy(), &hf = fine.hierarchy();
  std::vector<uint32_t> leaves;
  for (uint32_t p = 0; p < hc.patchCount(); ++p) hc.leavesOf(p, leaves);
  double num = 0.0, den = 0.0;
  std::vector<Vec3> pts;
  for (uint32_t id : leaves) {
    const Element &e = hc[id];
    const Patch &P = hc.patchOf(id);
    hc.stratified(id, 16, 0xbe4c4u, pts);
    double Hf = 0.0;
    for (const Vec3 &x : pts) Hf += luminance(fine.irradiance(hf.findLeaf(e.patch, P.to2D(x))));
    Hf /= double(pts.size());
    num += e.area * std::abs(luminance(coarse.irradiance(id)) - Hf);
    den += e.area * Hf;
  }
  return den > 0.0 ? num / den : 0.0;
}

// The oracle's segments for every link of a solved hierarchy, grouped by link.
std::vector<Segment> linkSegments(const Solver &s, std::vector<size_t> &groups) {
  const Hierarchy &h = s.hierarchy();
  std::vector<Segment> segs;
  std::vector<Vec3> rp, sp;
  groups.assign(1, 0);
  for (const Link &l : s.links()) {
    h.quadrature(l.receiver, 4, rp);
    for (size_t k = 0; k < rp.size(); ++k) {
      h.stratified(l.source, s.options().visibilitySamples, hashIds(l.receiver, l.source, k), sp);
      for (const Vec3 &y : sp) segs.push_back({rp[k], y});
    }
    groups.push_back(segs.size());
  }
  return segs;
}

// The oracle's segments (ends lifted, oracle.h) of the links whose occluders (shaft culling) have
// at most Visibility::kListedPieces pieces, grouped by link, with those occluders: the segments
// the solver tests against their pair's occluders alone.
struct ListedSegments {
  std::vector<Segment> segs;
  std::vector<size_t> groups{0};
  std::vector<std::vector<uint32_t>> occluders;
};
ListedSegments listedSegments(const Solver &s) {
  const Hierarchy &h = s.hierarchy();
  const Visibility &vis = s.visibility();
  ListedSegments out;
  std::vector<Vec3> rp, sp;
  std::vector<std::vector<Vec3>> ra, rb;
  std::vector<double> weights;
  std::vector<uint32_t> list;
  for (const Link &l : s.links()) {
    const Vec3 &nr = h.patchOf(l.receiver).normal, &ns = h.patchOf(l.source).normal;
    h.polygons3D(l.receiver, ra), h.polygons3D(l.source, rb);
    if (!vis.occluders(ra, nr, rb, ns, nullptr, list) || list.empty() ||
        vis.shafts().pieceCount(list) > Visibility::kListedPieces)
      continue;
    h.quadrature(l.receiver, 4, rp);
    for (size_t k = 0; k < rp.size(); ++k) {
      h.stratified(l.source, s.options().visibilitySamples, hashIds(l.receiver, l.source, k), sp);
      appendWeightedSegments(rp[k], nr, sp, ns, vis.epsilon(), out.segs, weights);
    }
    out.groups.push_back(out.segs.size());
    out.occluders.push_back(list);
  }
  return out;
}

// A bare Embree scene of the patches, normalised like Visibility (centred, unit extent).
struct BareEmbree {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  Vec3 center{0.0};
  double scale = 1.0;

  explicit BareEmbree(const Scene &sc) {
    center = sc.bounds.center();
    scale = sc.bounds.extent() > 0.0 ? 1.0 / sc.bounds.extent() : 1.0;
    device = rtcNewDevice(nullptr);
    scene = rtcNewScene(device);
    rtcSetSceneFlags(scene, RTC_SCENE_FLAG_ROBUST);
    rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_HIGH);
    std::vector<float> v;
    for (const Patch &p : sc.patches) {
      if (p.reversed) continue;
      for (const mesh::Triangle2 &t : mesh::triangulatePolygon(p.polygon))
        for (const Vec2 &q : t) {
          Vec3 x = (p.to3D(q) - center) * scale;
          v.insert(v.end(), {float(x.x), float(x.y), float(x.z)});
        }
    }
    size_t nTris = v.size() / 9;
    RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto *vb = static_cast<float *>(rtcSetNewGeometryBuffer(
        g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), 3 * nTris + 1));
    std::copy(v.begin(), v.end(), vb);
    auto *ib = static_cast<uint32_t *>(rtcSetNewGeometryBuffer(
        g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(uint32_t), nTris));
    for (uint32_t i = 0; i < 3 * nTris; ++i) ib[i] = i;
    rtcCommitGeometry(g);
    rtcAttachGeometry(scene, g);
    rtcReleaseGeometry(g);
    rtcCommitScene(scene);
  }
  ~BareEmbree() {
    rtcReleaseScene(scene);
    rtcReleaseDevice(device);
  }

  std::vector<RTCRay> rays(const std::vector<Segment> &segs, double eps) const {
    std::vector<RTCRay> out(segs.size());
    for (size_t i = 0; i < segs.size(); ++i) {
      Vec3 a = (segs[i].from - center) * scale, d = (segs[i].to - segs[i].from) * scale;
      double len = glm::length(d);
      RTCRay &r = out[i];
      std::memset(&r, 0, sizeof r);
      r.org_x = float(a.x), r.org_y = float(a.y), r.org_z = float(a.z);
      r.dir_x = float(d.x), r.dir_y = float(d.y), r.dir_z = float(d.z);
      r.mask = 0xffffffffu;
      r.tnear = len > 2.0 * eps ? float(eps / len) : 1.f;
      r.tfar = len > 2.0 * eps ? float(1.0 - eps / len) : 0.f;
    }
    return out;
  }
};

}  // namespace

int main(int argc, char **argv) {
  std::string path = std::string(HRAD_SOURCE_DIR) + "/scenes/cornell-box/cornell_box.obj";
  int repeat = 3;
  double fineFactor = 50.0;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--repeat" && i + 1 < argc)
      repeat = std::max(1, std::atoi(argv[++i]));
    else if (a == "--fine-factor" && i + 1 < argc)
      fineFactor = std::atof(argv[++i]);
    else if (a.rfind("--", 0) != 0)
      path = a;
    else {
      std::fprintf(stderr, "usage: bench_solver [scene.obj] [--repeat N] [--fine-factor K]\n");
      return 2;
    }
  }
  std::printf("machine: %u hardware threads, %s\ncommand:", std::thread::hardware_concurrency(),
              cpuModel().c_str());
  for (int i = 0; i < argc; ++i) std::printf(" %s", argv[i]);
  std::printf("\nscene: %s\ntimings: minimum of %d runs\n\n", path.c_str(), repeat);

  Scene scene = loadScene(path);
  SolverOptions opts;
  // `repeat` solves of each configuration, interleaved (one of each in turn, so that a burst of
  // load on the shared machine falls on all of them alike): per configuration the last solver,
  // the shortest solve, and the stats of the solve with the shortest link construction (linking
  // minus the enclosure test, the link rate's denominator)
  struct Timed {
    std::unique_ptr<Solver> solver;
    SolveStats stats;
    double seconds = std::numeric_limits<double>::infinity();
    double linkSeconds = std::numeric_limits<double>::infinity();
  };
  auto timedSolves = [&](const std::vector<SolverOptions> &configs) {
    std::vector<Timed> r(configs.size());
    for (int i = 0; i < repeat; ++i)
      for (size_t c = 0; c < configs.size(); ++c) {
        auto s = std::make_unique<Solver>(scene, configs[c]);
        Timer t;
        s->solve();
        r[c].seconds = std::min(r[c].seconds, t.seconds());
        const SolveStats &st = s->stats();
        if (st.secondsLinking - st.secondsEnclosure < r[c].linkSeconds)
          r[c].linkSeconds = st.secondsLinking - st.secondsEnclosure, r[c].stats = st;
        r[c].solver = std::move(s);
      }
    return r;
  };
  // The same solve without shaft culling, and with it but every segment traced by Embree: the
  // baselines of what they save (same run)
  SolverOptions noShaftOpts = opts;
  noShaftOpts.shaftCulling = false;
  SolverOptions noListedOpts = opts;
  noListedOpts.listedRays = false;
  std::vector<Timed> runs = timedSolves({opts, noShaftOpts, noListedOpts});
  std::unique_ptr<Solver> coarse = std::move(runs[0].solver);
  const SolveStats best = runs[0].stats;
  const double tSolve = runs[0].seconds;
  struct Baseline {
    const char *what;
    SolveStats stats;
    size_t leaves;
    double seconds;
  };
  std::vector<Baseline> baselines;
  const char *what[] = {"without shaft culling",
                        "with shaft culling, every segment traced by Embree"};
  for (size_t c = 1; c < runs.size(); ++c)
    baselines.push_back(
        {what[c - 1], runs[c].stats, runs[c].solver->hierarchy().leafCount(), runs[c].seconds});
  SolverOptions fineOpts = opts;
  fineOpts.eps /= fineFactor;
  fineOpts.minArea /= fineFactor;
  fineOpts.visibilitySamples = 16;
  fineOpts.tolerance = 1e-6;
  Solver fine(scene, fineOpts);
  Timer tf;
  fine.solve();
  double tFine = tf.seconds();
  double err = meanRelativeError(*coarse, fine);

  // The error-time ladder: eps alone, the other options at their defaults
  struct Rung {
    double eps, seconds, error;
    size_t leaves;
  };
  std::vector<Rung> ladder;
  for (double e : {1e-3, 5e-4, 2e-4, 1e-4, 5e-5, 2e-5}) {
    SolverOptions o = opts;
    o.eps = e;
    std::unique_ptr<Solver> s;
    double sec = minSeconds(repeat, [&] {
      s = std::make_unique<Solver>(scene, o);
      s->solve();
    });
    ladder.push_back({e, sec, meanRelativeError(*s, fine), s->hierarchy().leafCount()});
  }

  const size_t links = coarse->links().size();
  std::printf(
      "solve (eps %g, min-area %g, %d visibility samples): %.3f s wall "
      "(linking %.3f s, of which the enclosure test %.3f s; iterating %.3f s)\n",
      opts.eps, opts.minArea, opts.visibilitySamples, tSolve, best.secondsLinking,
      best.secondsEnclosure, best.secondsSolving);
  std::printf(
      "  %zu patches, %zu elements, %zu leaves, %zu links, %llu rays, %llu link estimates\n",
      coarse->hierarchy().patchCount(), coarse->hierarchy().size(), coarse->hierarchy().leafCount(),
      links, (unsigned long long)best.rays, (unsigned long long)best.linkEstimates);
  std::printf(
      "reference solve (eps %g, min-area %g, 16 visibility samples): %.3f s, %zu leaves, "
      "%zu links\n",
      fineOpts.eps, fineOpts.minArea, tFine, fine.hierarchy().leafCount(), fine.links().size());
  std::printf("  coarse time / reference time: %.3f\n", tSolve / tFine);
  std::printf("mean relative irradiance error vs reference: %.4f (%.2f%%)\n", err, 100.0 * err);
  std::printf("eps ladder (other options default):\n     eps   seconds   leaves   error\n");
  const Rung *fastest1 = nullptr;
  for (const Rung &r : ladder) {
    std::printf("  %7.0e  %7.3f  %7zu  %6.2f%%\n", r.eps, r.seconds, r.leaves, 100.0 * r.error);
    if (r.error <= 0.01 && (!fastest1 || r.seconds < fastest1->seconds)) fastest1 = &r;
  }
  // Link construction: estimates, decisions, subdivision and the link index; the enclosure
  // test (16 rays per new leaf for the normalisation) is timed on its own
  const double linkRate =
      double(best.linkEstimates) / (best.secondsLinking - best.secondsEnclosure);
  std::printf(
      "link estimates per second of link construction (linking minus enclosure test): %.3g\n",
      linkRate);
  std::printf("link estimates per second of all linking: %.3g\n",
              double(best.linkEstimates) / best.secondsLinking);
  std::printf(
      "  %llu of the estimates (%.0f%%) found nothing between their elements (shaft culling) and "
      "cast no ray\n",
      (unsigned long long)best.clearEstimates,
      100.0 * double(best.clearEstimates) / double(best.linkEstimates));
  for (const Baseline &b : baselines) {
    const double rate =
        double(b.stats.linkEstimates) / (b.stats.secondsLinking - b.stats.secondsEnclosure);
    std::printf(
        "  %s: %.3g estimates/s, %llu rays, %zu leaves, solve %.3f s; the default %.2f x the "
        "estimates/s, %.2f x the rays, %.2f x the solve time\n",
        b.what, rate, (unsigned long long)b.stats.rays, b.leaves, b.seconds, linkRate / rate,
        double(best.rays) / double(b.stats.rays), tSolve / b.seconds);
  }
  std::printf("solver rays per second of linking (all linking work included): %.3g\n",
              double(best.rays) / best.secondsLinking);

  // Visibility through the solver's interface vs bare Embree, same rays, all cores
  std::vector<size_t> groups;
  std::vector<Segment> segs = linkSegments(*coarse, groups);
  const Visibility &vis = coarse->visibility();
  std::vector<uint8_t> out(segs.size());
  double tVis = minSeconds(repeat, [&] {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, groups.size() - 1, 64), [&](const auto &r) {
      for (size_t g = r.begin(); g != r.end(); ++g)
        vis.visible(std::span<const Segment>(segs.data() + groups[g], groups[g + 1] - groups[g]),
                    std::span<uint8_t>(out.data() + groups[g], groups[g + 1] - groups[g]));
    });
  });
  size_t visibleCount = 0;
  for (uint8_t b : out) visibleCount += b;

  BareEmbree bare(scene);
  const double epsNorm = vis.epsilon() * bare.scale;
  const std::vector<RTCRay> rays0 = bare.rays(segs, epsNorm);
  std::vector<RTCRay> rays = rays0;
  size_t bareVisible = 0;
  double tBare1 = minSeconds(repeat, [&] {
    rays = rays0;
    tbb::parallel_for(tbb::blocked_range<size_t>(0, rays.size(), 1024), [&](const auto &r) {
      RTCIntersectContext ctx;
      rtcInitIntersectContext(&ctx);
      for (size_t i = r.begin(); i != r.end(); ++i) rtcOccluded1(bare.scene, &ctx, &rays[i]);
    });
  });
  for (const RTCRay &r : rays) bareVisible += r.tfar != -std::numeric_limits<float>::infinity();
  auto streams = [&](RTCIntersectContextFlags flags) {
    return minSeconds(repeat, [&] {
      rays = rays0;
      tbb::parallel_for(
          tbb::blocked_range<size_t>(0, rays.size() / 64 + 1, 16), [&](const auto &r) {
            RTCIntersectContext ctx;
            rtcInitIntersectContext(&ctx);
            ctx.flags = flags;
            for (size_t c = r.begin(); c != r.end(); ++c) {
              size_t b = c * 64, n = std::min<size_t>(64, rays.size() - std::min(rays.size(), b));
              if (n) rtcOccluded1M(bare.scene, &ctx, &rays[b], unsigned(n), sizeof(RTCRay));
            }
          });
    });
  };
  const double tBareM = streams(RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT);
  const double tBareMC = streams(RTC_INTERSECT_CONTEXT_FLAG_COHERENT);
  const double n = double(segs.size());
  const double bareRate = n / std::min({tBare1, tBareM, tBareMC});
  std::printf("visibility, %zu rays of the final links (%.1f%% visible; bare loop %.1f%%):\n",
              segs.size(), 100.0 * double(visibleCount) / n, 100.0 * double(bareVisible) / n);
  std::printf("  Visibility::visible per link: %.3g rays/s = %.2f x bare\n", n / tVis,
              n / tVis / bareRate);
  std::printf("  bare rtcOccluded1:            %.3g rays/s = %.2f x bare\n", n / tBare1,
              n / tBare1 / bareRate);
  std::printf("  bare rtcOccluded1M (64):      %.3g rays/s = %.2f x bare\n", n / tBareM,
              n / tBareM / bareRate);
  std::printf("  bare rtcOccluded1M coherent:  %.3g rays/s = %.2f x bare\n", n / tBareMC,
              n / tBareMC / bareRate);
  // The exact test against a pair's occluders alone, against Embree on the same segments
  const ListedSegments listed = listedSegments(*coarse);
  const size_t nl = listed.segs.size();
  std::vector<uint8_t> outListed(nl), outEmbree(nl);
  auto perLink = [&](bool useList, std::vector<uint8_t> &o) {
    return minSeconds(repeat, [&] {
      tbb::parallel_for(
          tbb::blocked_range<size_t>(0, listed.groups.size() - 1, 64), [&](const auto &r) {
            for (size_t g = r.begin(); g != r.end(); ++g) {
              const std::span<const Segment> sg(listed.segs.data() + listed.groups[g],
                                                listed.groups[g + 1] - listed.groups[g]);
              const std::span<uint8_t> og(o.data() + listed.groups[g], sg.size());
              if (useList)
                vis.visible(sg, og, listed.occluders[g]);
              else
                vis.visible(sg, og);
            }
          });
    });
  };
  const double tListed = perLink(true, outListed), tEmbree = perLink(false, outEmbree);
  size_t differ = 0;
  for (size_t i = 0; i < nl; ++i) differ += outListed[i] != outEmbree[i];
  std::printf(
      "listed segments, %zu of the final links' (%.0f%%; links whose occluders have at most %zu "
      "pieces):\n  against their occluders alone: %.3g rays/s = %.2f x Embree's path on the same "
      "segments (%.3g rays/s); answers differ on %zu\n",
      nl, 100.0 * double(nl) / n, Visibility::kListedPieces, double(nl) / tListed,
      tEmbree / tListed, double(nl) / tEmbree, differ);
  std::printf(
      "memory: %zu bytes in the solver, %.1f bytes per link (sizeof(Link) = %zu), "
      "peak RSS %.1f MB\n",
      coarse->memoryBytes(), double(coarse->memoryBytes()) / double(links), sizeof(Link),
      double(peakMemoryBytes()) / 1e6);
  std::printf(
      "\ntargets: error <= 1%% in < 1 s: %s (%s); >= 1e6 link estimates/s: %s; "
      "visibility >= 50%% of bare: %s; <= 100 bytes/link: %s\n",
      fastest1 && fastest1->seconds < 1.0 ? "met" : "MISSED",
      fastest1 ? ("eps " + std::to_string(fastest1->eps) + ", " +
                  std::to_string(fastest1->seconds) + " s")
                     .c_str()
               : "no rung of the ladder reaches 1%",
      linkRate >= 1e6 ? "met" : "MISSED", n / tVis >= 0.5 * bareRate ? "met" : "MISSED",
      double(coarse->memoryBytes()) / double(links) <= 100.0 ? "met" : "MISSED");
  return 0;
}
