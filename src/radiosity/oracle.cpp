#include "radiosity/oracle.h"

#include "core/error.h"
#include "core/random.h"
#include "radiosity/formfactor.h"

#include <algorithm>

namespace hrad {

bool mayExchange(const Patch &a, const Patch &b) {
  auto anyInFront = [](const Patch &plane, const Patch &other) {
    double scale = std::sqrt(plane.area) + std::sqrt(other.area);
    for (const Vec3 &v : other.vertices)
      if (glm::dot(v - plane.vertices[0], plane.normal) > 1e-9 * scale) return true;
    return false;
  };
  return anyInFront(a, b) && anyInFront(b, a);
}

namespace {

// Relative gradient of the least-squares plane through the kernel values f[k] at the receiver
// points, in the receiver's patch frame; limited so that the plane stays >= 0 on the cell.
Vec2 kernelSlope(const Hierarchy &h, uint32_t receiver, const std::vector<Vec3> &points,
                 const double *f) {
  const size_t n = points.size();
  if (n < 3) return Vec2(0.0);
  const Patch &P = h.patchOf(receiver);
  Vec2 q[16], qm(0.0);
  double fm = 0.0;
  for (size_t k = 0; k < n; ++k) {
    q[k] = P.to2D(points[k]);
    qm += q[k];
    fm += f[k];
  }
  qm /= double(n), fm /= double(n);
  if (!(fm > 0.0)) return Vec2(0.0);
  double sxx = 0.0, sxy = 0.0, syy = 0.0, sxf = 0.0, syf = 0.0;
  for (size_t k = 0; k < n; ++k) {
    Vec2 d = q[k] - qm;
    double df = f[k] - fm;
    sxx += d.x * d.x, sxy += d.x * d.y, syy += d.y * d.y, sxf += d.x * df, syf += d.y * df;
  }
  const double det = sxx * syy - sxy * sxy;
  if (!(det > 1e-9 * (sxx + syy) * (sxx + syy))) return Vec2(0.0);
  Vec2 g((syy * sxf - sxy * syf) / det, (sxx * syf - sxy * sxf) / det);
  g /= fm;
  // The plane's minimum over the cell is at a corner (the element's region lies in its cell)
  const Element &e = h[receiver];
  const Vec2 c = P.to2D(e.centroid);
  double lowest = 0.0;
  for (Vec2 corner :
       {e.cell.lo, e.cell.hi, Vec2(e.cell.lo.x, e.cell.hi.y), Vec2(e.cell.hi.x, e.cell.lo.y)})
    lowest = std::min(lowest, glm::dot(g, corner - c));
  if (lowest < -1.0) g /= -lowest;
  // Per unit of the scene's extent, the unit of Hierarchy::centroidOffset (dimensionless, so a
  // scaled scene stores the same floats)
  return g / h.inverseExtent();
}

// The receiver side of an estimate: kernels at n quadrature points, their spread and slope.
struct ReceiverKernels {
  double f[16];
  size_t n = 0;
};

bool receiverKernels(const Hierarchy &h, uint32_t receiver, uint32_t source, int points,
                     OracleScratch &s, ReceiverKernels &k, LinkEstimate &est) {
  const Patch &R = h.patchOf(receiver);
  const Patch &S = h.patchOf(source);
  h.quadrature(receiver, points, s.receiverPoints);
  k.n = s.receiverPoints.size();
  HRAD_CHECK(k.n < 16);
  // The kernels at the points and at the centroid: the one-point rule against the quadrature
  // is an estimate of the quadrature error that symmetric configurations (where all points
  // agree) cannot hide.
  s.receiverPoints.push_back(h[receiver].centroid);
  planePointsToPolygons(s.receiverPoints, R.normal, s.sourcePolys, S.normal, k.f);
  s.receiverPoints.pop_back();
  const double fc = k.f[k.n];
  double fmin = 1e300, fmax = -1e300, fsum = 0.0;
  for (size_t i = 0; i < k.n; ++i) {
    const double f = k.f[i];
    fmin = std::min(fmin, f), fmax = std::max(fmax, f);
    fsum += f;
  }
  if (!(fmax > 0.0)) return false;
  est.unoccluded = fsum / double(k.n);
  est.kernelSpread = std::max(fmax - fmin, std::abs(fc - est.unoccluded));
  est.slope = kernelSlope(h, receiver, s.receiverPoints, k.f);
  return true;
}

// Kernel-weighted visibility from each receiver point, accumulated over rounds of samples.
struct VisibilityTally {
  double wv[16], wsum[16];
  int open = 0, blocked = 0;
  // Through thin glass (Visibility::passedFractions) rays carry any fraction in [0, 1]: the least
  // and largest seen. Rays that all pass the same fraction (all through one pane) see the source
  // uniformly; only rays that differ mark a shadow boundary. (Untouched by opaque rays, whose 0
  // and 1 the counts tell.)
  double lowest = 1.0, highest = 0.0;
  void reset(size_t n) {
    std::fill(wv, wv + n, 0.0);
    std::fill(wsum, wsum + n, 0.0);
    open = blocked = 0;
    lowest = 1.0, highest = 0.0;
  }
  bool partial() const { return (open > 0 && blocked > 0) || highest > lowest; }
  // Nothing between the elements (shaft culling): every point sees all of the source
  void setClear(size_t n) {
    std::fill(wv, wv + n, 1.0);
    std::fill(wsum, wsum + n, 1.0);
    open = 1, blocked = 0;
    lowest = 1.0, highest = 0.0;
  }
};

// castRound() for a pair whose occluders the listed test takes: each receiver point's segments
// are built by coordinate straight into blocks (SegmentBlock) with appendWeightedSegments'
// arithmetic, so weights and answers are those of the general path, without its copies. Built
// for AVX2 and the baseline (core/math.h: HRAD_VECTOR_CLONES).
HRAD_VECTOR_CLONES void castListedRound(const Hierarchy &h, const Visibility &vis,
                                        uint32_t receiver, uint32_t source,
                                        const ReceiverKernels &k, int first, int count,
                                        OracleScratch &s, VisibilityTally &t, LinkEstimate &est) {
  const Vec3 nr = h.patchOf(receiver).normal, ns = h.patchOf(source).normal;
  const double lift = vis.epsilon();
  s.sourceX.resize(size_t(count)), s.sourceY.resize(size_t(count)), s.sourceZ.resize(size_t(count));
  const double *yx = s.sourceX.data(), *yy = s.sourceY.data(), *yz = s.sourceZ.data();
  SegmentBlock b;
  double w[SegmentBlock::kSize], open[SegmentBlock::kSize];
  // The block's runs of segments from one receiver point: point, first segment
  uint8_t runPoint[SegmentBlock::kSize + 1], runStart[SegmentBlock::kSize + 1];
  size_t runs = 0;
  double wsum[16] = {}, wv[16] = {};  // this round's sums per receiver point
  int opened = 0, rays = 0;
  auto flush = [&]() {
    int active = 0, seen = 0;
    for (size_t j = 0; j < b.n; ++j) active += w[j] > 0.0 ? 1 : 0;
    vis.openSegments(s.occluders, b, open, size_t(active));
    // Without branches: in a penumbra the answers alternate unpredictably. A segment of weight
    // 0 (facing away) adds nothing and counts as no ray. Each point's sums run in the order of
    // its segments, as the general path adds them.
    runStart[runs] = uint8_t(b.n);
    for (size_t r = 0; r < runs; ++r) {
      double sw = wsum[runPoint[r]], sv = wv[runPoint[r]];
      for (size_t j = runStart[r]; j < runStart[r + 1]; ++j) {
        sw += w[j];
        sv += open[j] != 0.0 ? w[j] : 0.0;
        seen += w[j] > 0.0 && open[j] != 0.0 ? 1 : 0;
      }
      wsum[runPoint[r]] = sw, wv[runPoint[r]] = sv;
    }
    opened += seen;
    rays += active;
    b.n = 0, runs = 0;
  };
  for (size_t i = 0; i < k.n; ++i) {
    if (k.f[i] <= 0.0) continue;
    h.stratified(source, first, count, hashIds(receiver, source, i), s.sourceX.data(),
                 s.sourceY.data(), s.sourceZ.data());
    const Vec3 &x = s.receiverPoints[i];
    for (int j = 0; j < count;) {
      const int m = std::min(count - j, int(SegmentBlock::kSize - b.n));
      runPoint[runs] = uint8_t(i), runStart[runs] = uint8_t(b.n), ++runs;
      for (int q = 0; q < m; ++q, ++j) {
        // kernelWeight(), then appendWeightedSegments()'s lifted ends
        const size_t o = b.n + size_t(q);
        const double dx = yx[j] - x.x, dy = yy[j] - x.y, dz = yz[j] - x.z;
        const double r2 = dx * dx + dy * dy + dz * dz;
        const double cx = dx * nr.x + dy * nr.y + dz * nr.z;
        const double cy = -(dx * ns.x + dy * ns.y + dz * ns.z);
        w[o] = cx > 0.0 && cy > 0.0 && r2 > 0.0 ? cx * cy / (r2 * r2) : 0.0;
        const double lx = std::min(lift, 0.25 * cx), ly = std::min(lift, 0.25 * cy);
        const double fx = x.x + lx * nr.x, fy = x.y + lx * nr.y, fz = x.z + lx * nr.z;
        b.ax[o] = fx, b.ay[o] = fy, b.az[o] = fz;
        b.dx[o] = (yx[j] + ly * ns.x) - fx;
        b.dy[o] = (yy[j] + ly * ns.y) - fy;
        b.dz[o] = (yz[j] + ly * ns.z) - fz;
      }
      b.n += size_t(m);
      if (b.n == SegmentBlock::kSize) flush();
    }
  }
  if (b.n > 0) flush();
  for (size_t i = 0; i < k.n; ++i) t.wsum[i] += wsum[i], t.wv[i] += wv[i];
  est.rays += uint32_t(rays);
  t.open += opened;
  t.blocked += rays - opened;
}

// Casts samples first .. first + count - 1 of every receiver point's sequence to the source;
// `listed`: the pair's occluders (s.occluders) are known, and test its segments where they can.
void castRound(const Hierarchy &h, const Visibility &vis, uint32_t receiver, uint32_t source,
               const ReceiverKernels &k, int first, int count, OracleScratch &s, VisibilityTally &t,
               LinkEstimate &est, bool listed) {
  // (the listed test takes every occluder as opaque)
  const bool glass = vis.hasGlass() && !(listed && !vis.anyGlass(s.occluders));
  if (listed && !glass && vis.testsListed(s.occluders))
    return castListedRound(h, vis, receiver, source, k, first, count, s, t, est);
  const Vec3 &nr = h.patchOf(receiver).normal, &ns = h.patchOf(source).normal;
  int counts[16];
  s.segments.clear();
  s.weights.clear();
  for (size_t i = 0; i < k.n; ++i) {
    counts[i] = 0;
    if (k.f[i] <= 0.0) continue;
    h.stratified(source, first, count, hashIds(receiver, source, i), s.sourcePoints);
    counts[i] = appendWeightedSegments(s.receiverPoints[i], nr, s.sourcePoints, ns, vis.epsilon(),
                                       s.segments, s.weights);
  }
  est.rays += uint32_t(s.segments.size());
  if (glass) {
    // The fraction each ray passes through the glass it crosses
    s.passed.resize(s.segments.size());
    vis.passedFractions(s.segments, s.passed);
    size_t seg = 0;
    int open = 0;
    for (size_t i = 0; i < k.n; ++i) {
      double wsum = 0.0, wv = 0.0;
      for (int m = 0; m < counts[i]; ++m, ++seg) {
        const double w = s.weights[seg], v = s.passed[seg];
        wsum += w;
        wv += w * v;
        open += v == 1.0 ? 1 : 0;
        t.lowest = std::min(t.lowest, v), t.highest = std::max(t.highest, v);
      }
      t.wsum[i] += wsum, t.wv[i] += wv;
    }
    t.open += open;
    t.blocked += int(seg) - open;
    return;
  }
  // (here the occluders, if listed, have more pieces than the listed test takes)
  s.visible.resize(s.segments.size());
  vis.visible(s.segments, s.visible);
  // Without branches: in a penumbra the answers alternate unpredictably
  size_t seg = 0;
  int open = 0;
  for (size_t i = 0; i < k.n; ++i) {
    double wsum = 0.0, wv = 0.0;
    for (int m = 0; m < counts[i]; ++m, ++seg) {
      const double w = s.weights[seg];
      wsum += w;
      wv += s.visible[seg] ? w : 0.0;
      open += s.visible[seg] ? 1 : 0;
    }
    t.wsum[i] += wsum, t.wv[i] += wv;
  }
  t.open += open;
  t.blocked += int(seg) - open;
}

// F and the visibility term from the tally so far.
void settle(const ReceiverKernels &k, const VisibilityTally &t, LinkEstimate &est) {
  double fv = 0.0;
  for (size_t i = 0; i < k.n; ++i) {
    if (k.f[i] <= 0.0) continue;
    // No sample with positive weight: only a sliver of the source is in front of this point
    fv += t.wsum[i] > 0.0 ? k.f[i] * t.wv[i] / t.wsum[i] : k.f[i];
  }
  est.F = fv / double(k.n);
  est.visibilitySpread = t.partial() ? est.unoccluded : 0.0;
}

// True when the link is split, and split the same way, for every F in [0, unoccluded]: the rule
// then does not depend on the rays still to be cast (they only change F).
bool splitsForAnyF(const SplitTest &test, const LinkEstimate &est) {
  LinkEstimate lo = est, hi = est;
  lo.F = 0.0, hi.F = est.unoccluded;
  const int a = test(lo);
  return a != 0 && a == test(hi);
}

// True when the link is kept for every F in [0, unoccluded] (the rule's keep condition is
// monotone in F, so the two ends decide).
bool keepsForAnyF(const SplitTest &test, const LinkEstimate &est) {
  LinkEstimate lo = est, hi = est;
  lo.F = 0.0, hi.F = est.unoccluded;
  return test(lo) == 0 && test(hi) == 0;
}

}  // namespace

LinkEstimate estimateLink(const Hierarchy &h, const Visibility &vis, uint32_t receiver,
                          uint32_t source, const OracleParams &params, OracleScratch &s,
                          bool parentUnoccluded, const std::span<const uint32_t> *parentOccluders,
                          const SplitTest &splitTest) {
  LinkEstimate est;
  const Patch &R = h.patchOf(receiver), &S = h.patchOf(source);
  h.polygons3D(source, s.sourcePolys);
  ReceiverKernels k;
  if (!receiverKernels(h, receiver, source, params.quadraturePoints, s, k, est)) return est;
  const int nv = params.visibilitySamples;
  // A search of the whole scene for the pair's occluders pays when its answer is handed down to
  // the pairs a link is split into: made once the estimate is split, where the rule may split it
  // (below)
  bool searchOnSplit = false;
  auto split = [&](LinkEstimate &e) {
    e.stoppedEarly = true;
    if (searchOnSplit)
      e.occludersKnown =
          vis.occluders(s.receiverPolys, R.normal, s.sourcePolys, S.normal, nullptr, s.occluders);
    return e;
  };
  auto stop = [&]() { return split(est); };
  // The last stage, for a link that is kept: the source slope, from the reciprocal kernel at the
  // source's quadrature points (s.receiverPolys holds the receiver's outline)
  auto finish = [&](LinkEstimate &e) {
    if (!(e.F > 0.0)) return e;
    if (splitTest && splitTest(e) != 0) return split(e);
    h.quadrature(source, params.quadraturePoints, s.sourcePoints);
    double g[kMaxPlanePoints];
    planePointsToPolygons(s.sourcePoints, S.normal, s.receiverPolys, R.normal, g);
    e.sourceSlope = kernelSlope(h, source, s.sourcePoints, g);
    return e;
  };

  // Nothing between the two elements (shaft culling): visibility 1, no rays
  h.polygons3D(receiver, s.receiverPolys);
  VisibilityTally t;
  t.reset(k.n);
  s.occluders.clear();
  if (parentOccluders && parentOccluders->empty())
    est.occludersKnown = true;  // the pair it was split from was clear
  else if (params.shaftCulling && (parentOccluders || !splitTest))
    // Among the occluders of the pair it was split from; or, without a rule, for whoever asks
    est.occludersKnown = vis.occluders(s.receiverPolys, R.normal, s.sourcePolys, S.normal,
                                       parentOccluders, s.occluders);
  else
    // Any other pair searches nothing before its rays: only they are at stake, and in real
    // models few such searches end clear, or with a list short enough for the listed test,
    // before visiting more of the tree than the rays cost (docs/algorithms.md, shaft culling)
    searchOnSplit = params.shaftCulling && splitTest;
  est.shaftClear = est.occludersKnown && s.occluders.empty();
  if (est.shaftClear) {
    t.setClear(k.n);
    settle(k, t, est);
    return finish(est);
  }

  // Half of every receiver point's samples, at least two (4 of 8)
  const int first = std::min(nv, std::max(2, nv / 2));
  // The rays of a pair whose occluders are known test only those
  const bool listed = params.listedRays && est.occludersKnown;
  castRound(h, vis, receiver, source, k, 0, first, s, t, est, listed);
  settle(k, t, est);
  if (splitTest && t.partial() && splitsForAnyF(splitTest, est)) return stop();
  const bool unoccluded = parentUnoccluded && t.blocked == 0 && t.open > 0;
  // Partial visibility and kept for any F: the 3x3 estimate below replaces this one, so the
  // rest of the 2x2 samples would change nothing
  const bool reestimate =
      t.partial() && params.quadraturePoints < 9 && splitTest && keepsForAnyF(splitTest, est);
  if (!unoccluded && !reestimate && nv > first) {
    castRound(h, vis, receiver, source, k, first, nv - first, s, t, est, listed);
    settle(k, t, est);
  }

  // A shadow boundary crosses the link: the four-point rule cannot integrate a visibility step,
  // so estimate again on a 3x3 grid of receiver points
  if (t.partial() && params.quadraturePoints < 9) {
    if (splitTest && splitTest(est) != 0) return stop();
    LinkEstimate fine;
    fine.rays = est.rays;
    fine.occludersKnown = est.occludersKnown;
    fine.shaftClear = est.occludersKnown && s.occluders.empty();
    if (receiverKernels(h, receiver, source, 9, s, k, fine)) {
      t.reset(k.n);
      // No occluder after all: the blocked rays above met Embree's single-precision copy of a
      // surface the exact geometry keeps out of the way
      if (fine.shaftClear)
        t.setClear(k.n);
      else
        castRound(h, vis, receiver, source, k, 0, nv, s, t, fine,
                  params.listedRays && fine.occludersKnown);
      settle(k, t, fine);
    }
    est = fine;
  }
  return finish(est);
}

}  // namespace hrad
