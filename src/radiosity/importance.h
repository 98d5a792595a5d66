// View importance (Smits, Arvo & Salesin 1992): how much each element's radiosity matters to
// the images of given views, so that refinement spends its links where they are seen.
//
// Importance is the adjoint of radiosity: light "emitted" by the camera. Its initial value on an
// element is the part of the image it covers directly, from the camera's primary rays
// (render/importance.h casts them); it then travels along the links reversed, from each receiver
// back to the sources it gathers from, reflected by the receiver:
//   Y = Y0 + (rho F)^T Y,
// so a wall that lights the seen room from behind the camera matters as much as the light it
// sends there, and a room that the view reaches along no link does not matter at all.
//
// Densities: y = Y / A per element (interior elements: the area average of their leaves, as
// radiosity). Each view's primary rays are weighted so that its direct density averages 1 over
// the area the view sees (a ray's weight is the seen area over the number of rays that meet a
// front face), so y is dimensionless: a view that sees every surface of a scene evenly gives
// y = 1 everywhere, and the importance-weighted rule then refines as the view-independent one.
// Several views add their densities (each normalised to its own seen area).
//
// The solver weighs each element link's error by its receiver's density (RefinementPass::decide:
// err y_r against the same threshold, eps times the emitted power); cluster links and the direct
// light of luminaires, sun and sky keep the view-independent rule. docs/algorithms.md.
#pragma once

#include "core/math.h"
#include "hierarchy/hierarchy.h"
#include "radiosity/link.h"
#include "scene/scene.h"

#include <cstdint>
#include <vector>

namespace hrad {

// Where one primary ray of a view meets a front face: the patch, the point in its frame
// (Patch::to2D) and the ray's weight, in scene units^2 (the view's seen area over its rays that
// meet a front face, times the transmittance of the thin glass it passed).
struct ImportanceSample {
  uint32_t patch = 0;
  Vec2 q{0.0};
  double weight = 0.0;
};

// The views a solve is refined for: the cameras as resolved (name, eye, target, up, vertical
// field of view and the image size, recorded in saved solutions) and their primary rays' hits.
struct ViewImportance {
  std::vector<Camera> views;
  std::vector<ImportanceSample> samples;
};

// True when two cameras show the same image: eye, target, up, field of view and aspect ratio
// equal to 1e-9 relative (of the eye-target distance for positions), whatever their names and
// sizes.
bool sameView(const Camera &a, const Camera &b);

// Per element: the importance density y of the views whose primary rays are `samples`, over the
// hierarchy `h` and the links `links` (sorted by receiver), with per-patch `reflectance`
// (luminance). Iterates the reversed push-pull until the largest change of a leaf's density is
// below 1e-3 of the largest density (or 200 sweeps: a reflectance near 1 converges slowly, and
// a weight needs no more). Empty `samples`: every density is 0.
std::vector<float> importanceDensity(const Hierarchy &h, const std::vector<Link> &links,
                                     const std::vector<double> &reflectance,
                                     const std::vector<ImportanceSample> &samples);

}  // namespace hrad
