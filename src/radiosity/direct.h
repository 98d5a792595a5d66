// Direct light from sources that are not patches (docs/lighting.md): luminaires as point
// sources, the sun's disc, and the sky with the ground below the horizon, arriving at surface
// points through shadow rays (Visibility::transmittance: glass passes its transmittance).
//
// At a point x with unit normal n (irradiance in W/m^2):
//   luminaire l:  I_l(-w) cos / d^2, w the unit direction from x to the luminaire, d in metres
//                 (Scene::metresPerUnit), times the transmittance of the segment; with a
//                 luminous opening, the mean of that over `openingPoints` stratified points of
//                 the opening (each a point source of I_l / openingPoints: the opening's
//                 radiance is I_l(w) / (A cos theta_s), and its irradiance at x the mean over
//                 the opening of I_l cos / d^2), so near it the light is that of an area source
//                 with soft shadows, far from it that of the point source;
//   sun:          E_n max(0, n . s) times the mean transmittance of rays toward `sunRays`
//                 stratified directions on its disc (a penumbra is a fraction of them);
//   sky:          H_u(n) times the radiance-weighted transmittance of `skyRays` stratified
//                 cosine-weighted directions about n, sum L T / sum L per channel, with H_u(n) the
//                 unobstructed irradiance of the sky and the ground on a plane facing n (a product
//                 quadrature, exact where the sky is a polynomial in cos theta, and pi L_g
//                 (1 - n . up) / 2 for the ground). The ratio estimator is exact where the whole
//                 hemisphere is clear or blocked, whatever the sample count.
// Every direction and point is drawn from a seed, so repeated calls agree.
// Each source's light is multiplied by its weight (SourceWeights, 1 by default): the light
// groups (light_groups.h) solve each group with its own sources alone (weight 1, the others 0)
// and relight with a mix of them. Every luminaire's, the sun's and the sky's term is a sum of its
// own rays, so the terms of the groups add up to the light of all of them to round-off.
#pragma once

#include "core/color.h"
#include "core/math.h"
#include "hierarchy/hierarchy.h"
#include "scene/scene.h"
#include "visibility/visibility.h"

#include <cstdint>
#include <optional>
#include <vector>

namespace hrad {

struct DirectSampling {
  // Cosine-weighted sky directions per point. Typical 32..256; higher: less noise where part of
  // the sky is hidden (openings, their edges), slower.
  int skyRays = 32;
  // Directions on the sun's disc per point. Typical 4..64; higher: smoother penumbrae.
  int sunRays = 4;
  // Points on a luminaire's luminous opening per point (a luminaire without one takes one ray).
  // Typical 8..256; higher: smoother penumbrae near the luminaire.
  int openingPoints = 16;
};

// The weights of the sources' light, per channel: one per luminaire (Scene::luminaires), the
// sun's and the sky's (with the ground below the horizon). A source of weight 0 casts no rays.
struct SourceWeights {
  std::vector<RGB> luminaires;
  RGB sun{1.0}, sky{1.0};
};

struct DirectSample {
  RGB luminaires{0.0}, sun{0.0}, sky{0.0};  // W/m^2
  // Of the luminaires' and the sun's rays: some passed unhindered, some did not
  bool someClear = false, someBlocked = false;

  RGB total() const { return luminaires + sun + sky; }
  // Records the outcome of a ray of a luminaire or the sun that passed transmittance T
  void count(const RGB &T) { (T == RGB(1.0) ? someClear : someBlocked) = true; }
  RGB daylight() const { return sun + sky; }
};

// What an element receives, as the mean over its sample points, and how it varies over them.
struct ElementDirect {
  RGB H{0.0};           // mean direct irradiance, W/m^2
  RGB daylight{0.0};    // its part from the sun and the sky
  double spread = 0.0;  // max - min over the points of the luminance of the direct irradiance
  bool shadow = false;  // a shadow boundary of a luminaire or the sun crosses the element
};

class DirectLight {
 public:
  DirectLight(const Scene &scene, const Visibility &visibility);

  // No luminaire, sun or sky: the scene is lit by emitting patches alone.
  bool empty() const { return scene_->luminaires.empty() && !hasDaylight(); }
  bool hasDaylight() const { return bool(scene_->daylight.sky) || bool(scene_->daylight.sun); }
  const Scene &scene() const { return *scene_; }

  // Direct irradiance at x (on patch `patch`, or kInvalidId for any point) facing unit n.
  DirectSample at(const Vec3 &x, const Vec3 &n, const DirectSampling &sampling, uint64_t seed,
                  uint32_t patch = kInvalidId) const;
  // The weights every answer below is multiplied by (all 1 after construction); `w.luminaires`
  // must have one entry per luminaire.
  void setWeights(SourceWeights w);
  const SourceWeights &weights() const { return weights_; }
  bool unitWeights() const;

  // The mean over `points` stratified points of element `id`, all with the same directions (so
  // that the spread between them is the light's variation, not the sampling's); `salt` selects
  // independent points and directions.
  ElementDirect element(const Hierarchy &h, uint32_t id, int points, const DirectSampling &sampling,
                        uint64_t salt = 0) const;

  // The luminance of the direct irradiance at x facing n if nothing blocked it and every
  // luminaire sent its largest intensity toward x: the scale of the light an element around x
  // may receive somewhere on it (a spot's beam may light a corner of an element whose centre it
  // misses), for the number of points to look for it with.
  double unoccludedBound(const Vec3 &x, const Vec3 &n, uint32_t patch = kInvalidId) const;
  // The sky's and the ground's irradiance on an unobstructed plane facing unit n, W/m^2.
  RGB unoccludedSky(const Vec3 &n) const;
  // What a ray leaving the model in scene direction dir (unit) sees: the sky above the
  // horizon, the ground below (the sun's disc excluded), times the sky's weight.
  RGB skyRadiance(const Vec3 &dir) const;
  // The radiance (W sr^-1 m^-2, times the luminaire's weight) of the nearest luminous opening
  // that the ray origin + t dir (dir unit, t in (0, tMax)) meets, I(-dir) / (A |cos theta|) with
  // A its area in m^2 and theta the angle between dir and its plane's normal, and its t in `t`
  // (the opening's face is drawn where it sends light toward the origin); 0 and tMax where it
  // meets none. Point sources have no face.
  RGB openingRadiance(const Vec3 &origin, const Vec3 &dir, double tMax, double *t = nullptr) const;
  bool hasOpenings() const { return hasOpenings_; }
  // The luminaires' emitted power in the energy report's unit: their flux in watts
  // (683 lm/W x Y) divided by metresPerUnit^2, so that it adds to sums of W/m^2 x scene areas
  // (weighted).
  RGB luminairePower() const;
  // The part of it that meets no front face (leaves the model or lands on a back face), from a
  // grid of directions around each luminaire weighted by its intensity (the rays are cast
  // once; later calls weigh the fractions found).
  RGB luminaireEscaped() const;

  // Rays of the luminaires' escape estimate: kEscapeZ x kEscapePhi per luminaire.
  static constexpr int kEscapeZ = 128, kEscapePhi = 256;

 private:
  RGB skyQuadrature(const Vec3 &n) const;
  std::vector<double> escapedFractions() const;
  // The light of luminaire i at x facing n (weight 1), and its rays' outcomes in `out`
  RGB luminaireAt(size_t i, const Vec3 &x, const Vec3 &o, const Vec3 &n, int openingPoints,
                  uint64_t seed, DirectSample &out) const;

  // A luminous opening as triangles, and the running sum of their areas (the last is the area)
  struct Opening {
    std::vector<std::array<Vec3, 3>> triangles;
    std::vector<double> cumulativeArea;
    Vec3 center{0.0};
    Vec3 normal{0.0};     // unit, of the opening's plane
    double radius = 0.0;  // of a sphere about `center` holding the opening
  };
  bool hasOpenings_ = false;
  std::vector<Opening> openings_;  // per luminaire; empty triangles for a point source

  const Scene *scene_;
  const Visibility *visibility_;
  std::vector<RGB> patchSky_;  // unoccludedSky of each patch's normal
  Vec3 sunDir_{0.0};           // scene frame
  Vec3 up_{0.0, 1.0, 0.0};
  double inverseMetres2_ = 1.0;  // 1 / metresPerUnit^2
  SourceWeights weights_;
  // Per luminaire: the part of its light that meets no front face (luminaireEscaped)
  mutable std::optional<std::vector<double>> escapedFraction_;
};

}  // namespace hrad
