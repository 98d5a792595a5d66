#include "radiosity/direct.h"

#include "core/error.h"
#include "core/random.h"
#include "core/sampling.h"
#include "mesh/polygon2d.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>

namespace hrad {

namespace {

// 4-point Gauss-Legendre on [0, 1]
constexpr double kGaussX[4] = {0.0694318442029737, 0.3300094782075719, 0.6699905217924281,
                               0.9305681557970263};
constexpr double kGaussW[4] = {0.1739274225687269, 0.3260725774312731, 0.3260725774312731,
                               0.1739274225687269};
// The sky quadrature: bands in zenith angle and pieces of the lit azimuth interval, each with
// the 4 points above
constexpr int kThetaBands = 16, kPhiPieces = 16;

// Seeds of the direction sets (hashed with the caller's seed)
constexpr uint64_t kSkySeed = 0x5c1u, kSunSeed = 0x5a2u, kPointSeed = 0xd1ec7u,
                   kOpeningSeed = 0x09e2u;

}  // namespace

DirectLight::DirectLight(const Scene &scene, const Visibility &visibility)
    : scene_(&scene), visibility_(&visibility) {
  const light::Daylight &day = scene.daylight;
  up_ = day.frame.up();
  if (day.sun) sunDir_ = glm::normalize(day.frame.toScene(day.sun->direction));
  inverseMetres2_ = 1.0 / (scene.metresPerUnit * scene.metresPerUnit);
  weights_.luminaires.assign(scene.luminaires.size(), RGB(1.0));
  // Each luminous opening triangulated in its plane (the scene reader checked that it is
  // planar and simple)
  openings_.resize(scene.luminaires.size());
  for (size_t i = 0; i < scene.luminaires.size(); ++i) {
    const std::vector<Vec3> &poly = scene.luminaires[i].opening;
    if (poly.size() < 3) continue;
    Vec3 newell(0.0), center(0.0);
    for (size_t k = 0; k < poly.size(); ++k)
      newell += glm::cross(poly[k], poly[(k + 1) % poly.size()]), center += poly[k];
    center /= double(poly.size());
    Vec3 t, b;
    basisAround(glm::normalize(newell), t, b);
    mesh::Ring ring;
    for (const Vec3 &q : poly)
      ring.push_back(Vec2(glm::dot(q - center, t), glm::dot(q - center, b)));
    if (mesh::signedArea(ring) < 0.0) std::reverse(ring.begin(), ring.end());
    Opening &o = openings_[i];
    o.center = center;
    o.normal = glm::normalize(newell);
    for (const Vec3 &q : poly) o.radius = std::max(o.radius, glm::length(q - center));
    double sum = 0.0;
    for (const mesh::Triangle2 &tri : mesh::triangulatePolygon(ring)) {
      std::array<Vec3, 3> T;
      for (int k = 0; k < 3; ++k)
        T[size_t(k)] = center + tri[size_t(k)].x * t + tri[size_t(k)].y * b;
      const double a = 0.5 * glm::length(glm::cross(T[1] - T[0], T[2] - T[0]));
      if (!(a > 0.0)) continue;
      o.triangles.push_back(T);
      o.cumulativeArea.push_back(sum += a);
    }
    hasOpenings_ = hasOpenings_ || !o.triangles.empty();
  }
  if (!hasDaylight()) return;
  // The unobstructed sky of each distinct patch normal, computed once
  std::map<std::array<double, 3>, uint32_t> index;
  std::vector<Vec3> normals;
  std::vector<uint32_t> of(scene.patches.size());
  for (size_t p = 0; p < scene.patches.size(); ++p) {
    const Vec3 &n = scene.patches[p].normal;
    auto [it, fresh] = index.try_emplace({n.x, n.y, n.z}, uint32_t(normals.size()));
    if (fresh) normals.push_back(n);
    of[p] = it->second;
  }
  std::vector<RGB> sky(normals.size());
  tbb::parallel_for(tbb::blocked_range<size_t>(0, normals.size(), 8), [&](const auto &range) {
    for (size_t i = range.begin(); i != range.end(); ++i) sky[i] = skyQuadrature(normals[i]);
  });
  patchSky_.resize(scene.patches.size());
  for (size_t p = 0; p < of.size(); ++p) patchSky_[p] = sky[of[p]];
}

void DirectLight::setWeights(SourceWeights w) {
  HRAD_CHECK(w.luminaires.size() == scene_->luminaires.size());
  weights_ = std::move(w);
}

bool DirectLight::unitWeights() const {
  for (const RGB &w : weights_.luminaires)
    if (w != RGB(1.0)) return false;
  return weights_.sun == RGB(1.0) && weights_.sky == RGB(1.0);
}

RGB DirectLight::skyRadiance(const Vec3 &dir) const {
  return weights_.sky * scene_->daylight.radianceFrom(dir);
}

RGB DirectLight::unoccludedSky(const Vec3 &n) const {
  return hasDaylight() ? skyQuadrature(n) : RGB(0.0);
}

RGB DirectLight::skyQuadrature(const Vec3 &n) const {
  const light::Daylight &day = scene_->daylight;
  const Vec3 nl = day.frame.toLocal(n);
  // The ground below the horizon: uniform radiance over the part of the lower hemisphere in
  // front of the plane, whose cosine-weighted solid angle is pi (1 - cos beta) / 2
  RGB sum = day.groundRadiance() * (kPi * 0.5 * (1.0 - std::clamp(nl.z, -1.0, 1.0)));
  if (!day.sky) return sum;
  // The sky: integral of L (n . w) sin theta over theta in [0, pi/2] and the azimuths where
  // n . w = nl.z cos theta + rho sin theta cos(phi - phi0) > 0, cut out exactly
  const double rho = std::hypot(nl.x, nl.y), phi0 = std::atan2(nl.y, nl.x);
  const double bandWidth = 0.5 * kPi / kThetaBands;
  for (int band = 0; band < kThetaBands; ++band)
    for (int i = 0; i < 4; ++i) {
      const double theta = (band + kGaussX[i]) * bandWidth;
      const double st = std::sin(theta), ct = std::cos(theta);
      const double a = nl.z * ct, b = rho * st;
      double lo = 0.0, width = 2.0 * kPi;
      if (b <= 1e-300 || a >= b) {
        if (!(a > 0.0)) continue;  // (also a = b = 0)
      } else if (a <= -b) {
        continue;
      } else {
        const double half = std::acos(-a / b);
        lo = phi0 - half, width = 2.0 * half;
      }
      const double pieceWidth = width / kPhiPieces;
      RGB ring(0.0);
      for (int piece = 0; piece < kPhiPieces; ++piece)
        for (int j = 0; j < 4; ++j) {
          const double phi = lo + (piece + kGaussX[j]) * pieceWidth;
          const Vec3 w(st * std::cos(phi), st * std::sin(phi), ct);
          const double c = std::max(0.0, glm::dot(nl, w));
          ring += (kGaussW[j] * pieceWidth * c) * day.sky->radiance(w);
        }
      sum += (kGaussW[i] * bandWidth * st) * ring;
    }
  return sum;
}

DirectSample DirectLight::at(const Vec3 &x, const Vec3 &n, const DirectSampling &sampling,
                             uint64_t seed, uint32_t patch) const {
  DirectSample out;
  const Visibility &vis = *visibility_;
  // Lifted off the surface, so that grazing rays do not meet its own plane
  const Vec3 o = x + 2.0 * vis.epsilon() * n;
  for (size_t i = 0; i < scene_->luminaires.size(); ++i) {
    const RGB &weight = weights_.luminaires[i];
    if (!(maxComponent(weight) > 0.0)) continue;
    out.luminaires += weight * luminaireAt(i, x, o, n, sampling.openingPoints, seed, out);
  }
  const light::Daylight &day = scene_->daylight;
  if (day.sun && sampling.sunRays > 0 && maxComponent(weights_.sun) > 0.0) {
    const double c = glm::dot(n, sunDir_);
    if (c > 0.0) {
      const uint64_t h = hashIds(seed, kSunSeed);
      RGB T(0.0);
      for (int k = 0; k < sampling.sunRays; ++k) {
        const Vec3 s = day.frame.toScene(day.sun->sample(radicalInverse2(uint32_t(k), uint32_t(h)),
                                                         sobol2(uint32_t(k), uint32_t(h >> 32))));
        const RGB t = vis.transmittanceToInfinity(o, s);
        out.count(t);
        T += t;
      }
      out.sun = weights_.sun * (day.sun->normalIrradiance() * T * (c / sampling.sunRays));
    }
  }
  // (The unobstructed sky only when rays are to be cast: its quadrature costs thousands of
  // radiance evaluations where no patch has it ready)
  if ((day.sky || maxComponent(day.groundReflectance) > 0.0) && sampling.skyRays > 0 &&
      maxComponent(weights_.sky) > 0.0) {
    const RGB Hu =
        patch != kInvalidId && patch < patchSky_.size() ? patchSky_[patch] : skyQuadrature(n);
    if (maxComponent(Hu) > 0.0) {
      Vec3 t, b;
      basisAround(n, t, b);
      const uint64_t h = hashIds(seed, kSkySeed);
      RGB sumL(0.0), sumLT(0.0), sumT(0.0);
      for (int k = 0; k < sampling.skyRays; ++k) {
        const Vec3 w = cosineDirection(radicalInverse2(uint32_t(k), uint32_t(h)),
                                       sobol2(uint32_t(k), uint32_t(h >> 32)), n, t, b);
        const RGB L = day.radianceFrom(w);
        const RGB T = vis.transmittanceToInfinity(o, w);
        sumL += L, sumLT += L * T, sumT += T;
      }
      for (int c = 0; c < 3; ++c)
        out.sky[c] = Hu[c] * (sumL[c] > 0.0 ? sumLT[c] / sumL[c] : sumT[c] / sampling.skyRays);
      out.sky = weights_.sky * out.sky;
    }
  }
  return out;
}

RGB DirectLight::luminaireAt(size_t i, const Vec3 &x, const Vec3 &o, const Vec3 &n,
                             int openingPoints, uint64_t seed, DirectSample &out) const {
  const light::Luminaire &l = scene_->luminaires[i];
  const Opening &opening = openings_[i];
  // From point y of the source: I(-w) cos / d^2 through the segment's transmittance
  auto from = [&](const Vec3 &y) {
    const Vec3 d = y - x;
    const double r2 = glm::dot(d, d);
    if (!(r2 > 0.0)) return RGB(0.0);
    const Vec3 w = d / std::sqrt(r2);
    const double c = glm::dot(n, w);
    if (!(c > 0.0)) return RGB(0.0);
    const RGB I = l.radiantIntensityToward(-w);
    if (!(maxComponent(I) > 0.0)) return RGB(0.0);
    const RGB T = visibility_->transmittance(o, y);
    out.count(T);
    return I * T * (c / r2 * inverseMetres2_);
  };
  if (opening.triangles.empty() || openingPoints < 1) return from(l.position);
  // Stratified points on the opening: the first coordinate picks a triangle by area and, what is
  // left of it, the point's place in the triangle with the second
  const uint64_t h = hashIds(seed, kOpeningSeed, i);
  const double area = opening.cumulativeArea.back();
  RGB sum(0.0);
  for (int k = 0; k < openingPoints; ++k) {
    const double u = radicalInverse2(uint32_t(k), uint32_t(h)) * area,
                 v = sobol2(uint32_t(k), uint32_t(h >> 32));
    const size_t t = std::min(
        size_t(std::upper_bound(opening.cumulativeArea.begin(), opening.cumulativeArea.end(), u) -
               opening.cumulativeArea.begin()),
        opening.triangles.size() - 1);
    const double below = t == 0 ? 0.0 : opening.cumulativeArea[t - 1];
    const double ut = std::clamp((u - below) / (opening.cumulativeArea[t] - below), 0.0, 1.0);
    const double s = std::sqrt(ut);
    const std::array<Vec3, 3> &T = opening.triangles[t];
    sum += from((1.0 - s) * T[0] + s * (1.0 - v) * T[1] + s * v * T[2]);
  }
  return sum / double(openingPoints);
}

RGB DirectLight::openingRadiance(const Vec3 &origin, const Vec3 &dir, double tMax,
                                 double *tHit) const {
  RGB L(0.0);
  double best = tMax;
  for (size_t i = 0; hasOpenings_ && i < openings_.size(); ++i) {
    const Opening &o = openings_[i];
    if (o.triangles.empty()) continue;
    // The ray against the opening's plane, then its triangles (the plane's point is inside one
    // or none of them)
    const double c = glm::dot(dir, o.normal);
    if (c == 0.0) continue;
    const double t = glm::dot(o.center - origin, o.normal) / c;
    if (!(t > 0.0 && t < best)) continue;
    const Vec3 x = origin + t * dir;
    if (glm::dot(x - o.center, x - o.center) > o.radius * o.radius * (1.0 + 1e-12)) continue;
    bool inside = false;
    for (const std::array<Vec3, 3> &T : o.triangles) {
      // x in the triangle: the three edge functions (about the plane's normal) of one sign
      double s[3];
      for (int k = 0; k < 3; ++k)
        s[k] =
            glm::dot(glm::cross(T[size_t((k + 1) % 3)] - T[size_t(k)], x - T[size_t(k)]), o.normal);
      if ((s[0] >= 0.0 && s[1] >= 0.0 && s[2] >= 0.0) ||
          (s[0] <= 0.0 && s[1] <= 0.0 && s[2] <= 0.0)) {
        inside = true;
        break;
      }
    }
    if (!inside) continue;
    const light::Luminaire &l = scene_->luminaires[i];
    const RGB I = weights_.luminaires[i] * l.radiantIntensityToward(-dir);
    if (!(maxComponent(I) > 0.0)) continue;  // dark toward the origin: not drawn
    const double area = o.cumulativeArea.back() * scene_->metresPerUnit * scene_->metresPerUnit;
    L = I / (area * std::abs(c)), best = t;
  }
  if (tHit) *tHit = best;
  return L;
}

double DirectLight::unoccludedBound(const Vec3 &x, const Vec3 &n, uint32_t patch) const {
  RGB sum(0.0);
  for (size_t i = 0; i < scene_->luminaires.size(); ++i) {
    const light::Luminaire &l = scene_->luminaires[i];
    const RGB I =
        light::radiometricIntensity(l.multiplier * l.distribution->maxIntensity(), l.color);
    const Opening &opening = openings_[i];
    if (!opening.triangles.empty()) {
      // Somewhere on the opening: no closer than its sphere, from any direction in front
      const double r = glm::length(opening.center - x) - opening.radius;
      const double reach = std::max(r, 1e-3 * opening.radius);
      if (glm::dot(n, opening.center - x) > -opening.radius)
        sum += I / (reach * reach) * inverseMetres2_;
      continue;
    }
    const Vec3 d = l.position - x;
    const double r2 = glm::dot(d, d);
    if (!(r2 > 0.0)) continue;
    const double c = glm::dot(n, d / std::sqrt(r2));
    if (c > 0.0) sum += I * (c / r2 * inverseMetres2_);
  }
  const light::Daylight &day = scene_->daylight;
  if (day.sun) sum += day.sun->normalIrradiance() * std::max(0.0, glm::dot(n, sunDir_));
  if (hasDaylight())
    sum += patch != kInvalidId && patch < patchSky_.size() ? patchSky_[patch] : skyQuadrature(n);
  return luminance(sum);
}

ElementDirect DirectLight::element(const Hierarchy &h, uint32_t id, int points,
                                   const DirectSampling &sampling, uint64_t salt) const {
  thread_local std::vector<Vec3> xs;
  h.stratified(id, points, hashIds(id, kPointSeed, 2 * salt), xs);
  const Patch &P = h.patchOf(id);
  const uint32_t patch = h[id].patch;
  const uint64_t seed = hashIds(id, kPointSeed, 2 * salt + 1);
  ElementDirect e;
  double lo = 1e300, hi = -1e300;
  bool clear = false, blocked = false;
  for (const Vec3 &x : xs) {
    const DirectSample s = at(x, P.normal, sampling, seed, patch);
    const RGB H = s.total();
    e.H += H, e.daylight += s.daylight();
    const double y = luminance(H);
    lo = std::min(lo, y), hi = std::max(hi, y);
    clear = clear || s.someClear, blocked = blocked || s.someBlocked;
  }
  const double inv = 1.0 / double(xs.size());
  e.H *= inv, e.daylight *= inv;
  e.spread = xs.empty() ? 0.0 : hi - lo;
  e.shadow = clear && blocked;
  return e;
}

RGB DirectLight::luminairePower() const {
  RGB sum(0.0);
  for (size_t i = 0; i < scene_->luminaires.size(); ++i) {
    const light::Luminaire &l = scene_->luminaires[i];
    sum += weights_.luminaires[i] * light::radiometricFromPhotometric(l.flux(), l.color);
  }
  return sum * inverseMetres2_;
}

RGB DirectLight::luminaireEscaped() const {
  const auto &lums = scene_->luminaires;
  if (!escapedFraction_) escapedFraction_ = escapedFractions();
  const std::vector<double> &fraction = *escapedFraction_;
  RGB sum(0.0);
  for (size_t i = 0; i < lums.size(); ++i)
    sum += weights_.luminaires[i] *
           (fraction[i] * light::radiometricFromPhotometric(lums[i].flux(), lums[i].color));
  return sum * inverseMetres2_;
}

std::vector<double> DirectLight::escapedFractions() const {
  const auto &lums = scene_->luminaires;
  std::vector<double> fraction(lums.size(), 0.0);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, lums.size()), [&](const auto &range) {
    for (size_t i = range.begin(); i != range.end(); ++i) {
      const light::Luminaire &l = lums[i];
      // Cells of equal solid angle dz dphi; each direction weighted by the intensity there
      double all = 0.0, escaped = 0.0;
      for (int iz = 0; iz < kEscapeZ; ++iz) {
        const double z = -1.0 + 2.0 * (iz + 0.5) / kEscapeZ;
        const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
        for (int ip = 0; ip < kEscapePhi; ++ip) {
          const double phi = 2.0 * kPi * (ip + 0.5) / kEscapePhi;
          const Vec3 w = l.frame.toScene(Vec3(r * std::cos(phi), r * std::sin(phi), z));
          const double I = l.intensityToward(w);
          if (!(I > 0.0)) continue;
          all += I;
          const RayHit hit = visibility_->intersect(l.position, w, 0.0);
          // Through glass the light goes on: what reaches infinity escapes as well
          double lost = !hit.hit || !hit.frontFace ? 1.0 : 0.0;
          if (hit.hit && hit.frontFace && visibility_->hasGlass())
            lost = luminance(visibility_->transmittanceToInfinity(l.position, w));
          escaped += I * lost;
        }
      }
      fraction[i] = all > 0.0 ? escaped / all : 0.0;
    }
  });
  return fraction;
}

}  // namespace hrad
