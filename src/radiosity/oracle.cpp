#include "radiosity/oracle.h"

#include "core/error.h"
#include "core/random.h"
#include "radiosity/formfactor.h"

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

LinkEstimate estimateWith(const Hierarchy &h, const Visibility &vis, uint32_t receiver,
                          uint32_t source, int quadraturePoints, int visibilitySamples,
                          const Vec2 *knownSourceSlope, OracleScratch &s) {
  LinkEstimate est;
  const Patch &R = h.patchOf(receiver);
  const Patch &S = h.patchOf(source);
  h.quadrature(receiver, quadraturePoints, s.receiverPoints);
  s.sourcePolys.clear();
  h.polygons3D(source, s.sourcePolys);
  const size_t nq = s.receiverPoints.size();
  HRAD_CHECK(nq <= 16);

  // Unoccluded kernel at each receiver point
  double fk[16];
  double fmin = 1e300, fmax = -1e300, fsum = 0.0;
  for (size_t k = 0; k < nq; ++k) {
    double f = 0.0;
    for (const auto &poly : s.sourcePolys)
      f += pointToPolygon(s.receiverPoints[k], R.normal, poly, S.normal);
    fk[k] = f;
    fmin = std::min(fmin, f), fmax = std::max(fmax, f);
    fsum += f;
  }
  if (!(fmax > 0.0)) return est;
  // The one-point rule at the centroid against the quadrature: an estimate of the quadrature
  // error that symmetric configurations (where all points agree) cannot hide.
  double fc = 0.0;
  const Vec3 centroid = h[receiver].centroid;
  for (const auto &poly : s.sourcePolys) fc += pointToPolygon(centroid, R.normal, poly, S.normal);
  const double spread = std::max(fmax - fmin, std::abs(fc - fsum / double(nq)));
  est.slope = kernelSlope(h, receiver, s.receiverPoints, fk);
  if (knownSourceSlope) {
    est.sourceSlope = *knownSourceSlope;  // it does not depend on the receiver's points
  } else {
    // Reciprocal kernel at the source's quadrature points
    s.receiverPolys.clear();
    h.polygons3D(receiver, s.receiverPolys);
    h.quadrature(source, quadraturePoints, s.sourcePoints);
    double gk[16];
    for (size_t k = 0; k < s.sourcePoints.size(); ++k) {
      gk[k] = 0.0;
      for (const auto &poly : s.receiverPolys)
        gk[k] += pointToPolygon(s.sourcePoints[k], S.normal, poly, R.normal);
    }
    est.sourceSlope = kernelSlope(h, source, s.sourcePoints, gk);
  }

  // Visibility from each receiver point to stratified source points, weighted by the point
  // kernel (points behind the receiver's tangent plane carry no weight)
  const int nv = visibilitySamples;
  int counts[16];
  s.segments.clear();
  s.weights.clear();
  for (size_t k = 0; k < nq; ++k) {
    counts[k] = 0;
    if (fk[k] <= 0.0) continue;
    const Vec3 &x = s.receiverPoints[k];
    h.stratified(source, nv, hashIds(receiver, source, k), s.sourcePoints);
    for (const Vec3 &y : s.sourcePoints) {
      double w = kernelWeight(x, R.normal, y, S.normal);
      if (w <= 0.0) continue;
      s.segments.push_back({x, y});
      s.weights.push_back(w);
      ++counts[k];
    }
  }
  s.visible.resize(s.segments.size());
  vis.visible(s.segments, s.visible);
  est.rays = uint32_t(s.segments.size());

  double fvSum = 0.0;
  int blocked = 0, open = 0;
  size_t seg = 0;
  for (size_t k = 0; k < nq; ++k) {
    if (fk[k] <= 0.0) continue;
    if (counts[k] == 0) {
      fvSum += fk[k];  // only a sliver of the source is in front: no sample landed on it
      continue;
    }
    double wv = 0.0, wsum = 0.0;
    for (int m = 0; m < counts[k]; ++m, ++seg) {
      wsum += s.weights[seg];
      if (s.visible[seg]) {
        wv += s.weights[seg];
        ++open;
      } else {
        ++blocked;
      }
    }
    fvSum += fk[k] * wv / wsum;
  }
  est.unoccluded = fsum / double(nq);
  est.F = fvSum / double(nq);
  est.kernelSpread = spread;
  est.visibilitySpread = (open > 0 && blocked > 0) ? est.unoccluded : 0.0;
  return est;
}

}  // namespace

LinkEstimate estimateLink(const Hierarchy &h, const Visibility &vis, uint32_t receiver,
                          uint32_t source, const OracleParams &params, OracleScratch &s) {
  LinkEstimate est = estimateWith(h, vis, receiver, source, params.quadraturePoints,
                                  params.visibilitySamples, nullptr, s);
  // A shadow boundary crosses the link: the four-point rule cannot integrate a visibility step,
  // so estimate again on a 3x3 grid of receiver points
  if (est.visibilitySpread > 0.0 && params.quadraturePoints < 9) {
    uint32_t rays = est.rays;
    const Vec2 sourceSlope = est.sourceSlope;
    est = estimateWith(h, vis, receiver, source, 9, params.visibilitySamples, &sourceSlope, s);
    est.rays += rays;
  }
  return est;
}

}  // namespace hrad
