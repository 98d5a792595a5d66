// The refinement oracle: an estimate of a candidate link's form factor and of its error.
//
// For a link receiver <- source, the unoccluded kernel F_k = F(x_k -> source) is evaluated in
// closed form at the receiver's quadrature points x_k, and the visibility V_k from each x_k by
// rays to stratified points on the source, each weighted by the point-to-point kernel. The estimate
// is F = mean(F_k V_k). Two error terms are kept with the link so later passes can re-weigh them
// when radiosities change:
//   kernelSpread     = max(max F_k - min F_k, |F(centroid) - mean F_k|)
//                      (variation of the kernel over the receiver, and the quadrature's error)
//   visibilitySpread = mean F_k if some but not all rays are blocked (a shadow boundary), else 0
// In a scene with thin glass each ray carries the fraction the panes it crosses pass
// (Visibility::passedFractions) instead of 0 or 1: rays that all pass the same fraction (wholly
// through one pane) are uniform visibility, only rays that differ are partial.
// The kernel's first-order variation over the receiver is kept too: `slope`, the least-squares
// plane through the F_k in the receiver's patch frame, relative to mean F_k (per unit length), so
// the irradiance the link delivers can be pushed down as a linear function (solver.h); stored
// per unit of the scene's extent (Hierarchy::centroidOffset), so it is dimensionless. It is
// scaled down where needed so that 1 + slope . (q - centroid) >= 0 on the whole receiver cell.
// `sourceSlope` is the same over the source, from the reciprocal kernel (source points to the
// receiver polygon): the parts of the source nearer the receiver send it more of their light.
// The error oracle weighs them by the power they move:
//   err = rho_r A_r (B_f (kernelSpread + visibilitySpread) + F (Bmax_s - Bmin_s))
// in watts, against eps * (emitted power), with rho_r no less than
// Solver::kMinErrorReflectance and B_f the source's radiosity, raised where the receiver's
// enclosed leaves are brighter than twice it (Solver::decide: their light is normalised by the
// form-factor sums these errors are part of). A link with partial visibility is estimated again on
// a 3x3 grid of receiver points, since four points cannot integrate a visibility step. The BF-A
// oracle (Hanrahan, Salzman, Aupperle 1991) uses err = B_s F A_r instead.
//
// The estimate is staged so that work the decision does not need is skipped:
//   1. the receiver kernels; then shaft culling (visibility/shaft.h): the patches that may lie
//      between the two elements, found among those of the pair they were split from
//      (`parentOccluders`; in the whole scene without a `splitTest`). With none, the visibility
//      is 1, no ray is cast and stages 2-4 are skipped. Otherwise the first half of every
//      receiver point's visibility samples (at least two). A pair without its parent's
//      occluders searches the whole scene only once its estimate is split, so that the answer
//      is handed down to the pairs it is split into (in real models a search before the rays
//      costs more than the rays it spares);
//   2. if those rays are both clear and blocked, visibility is partial whatever the rest show:
//      when the link must be split for any F in [0, unoccluded], stop;
//   3. if asked (`parentUnoccluded`: the solver's inheritVisibility option and a parent link none
//      of whose rays was blocked), the pair is taken as unoccluded when those first samples are
//      all clear too (each level adds fresh rays); otherwise the remaining samples are cast;
//      (skipped when visibility is already partial and the link is kept for any F: the 3x3
//      estimate of stage 4 replaces this one);
//   4. partial visibility: stop if the link must be split, else estimate again on 3x3 points;
//   5. the source slope is computed only for a link that is kept.
// The caller's split test (the solver's decision rule) drives the early stops; without one every
// stage is carried out.
#pragma once

#include "hierarchy/hierarchy.h"
#include "radiosity/formfactor.h"
#include "visibility/visibility.h"

#include <cstdint>
#include <functional>
#include <span>
#include <vector>

namespace hrad {

struct LinkEstimate {
  double F = 0.0;           // estimated form factor receiver -> source (with visibility)
  double unoccluded = 0.0;  // mean unoccluded kernel
  double kernelSpread = 0.0;
  double visibilitySpread = 0.0;
  Vec2 slope{0.0};
  Vec2 sourceSlope{0.0};  // the same over the source, of the kernel from source points to the
                          // receiver
  uint32_t rays = 0;
  // The patches that may block a segment between the two elements were found (shaft culling,
  // OracleScratch::occluders): those of any pair of their sub-elements are among them.
  // shaftClear: there are none; the visibility is 1, without rays.
  bool occludersKnown = false;
  bool shaftClear = false;
  // The estimate stopped once the link was certain to be split: F may rest on fewer rays and
  // sourceSlope was not computed (a split link is replaced by its children).
  bool stoppedEarly = false;
};

struct OracleParams {
  int quadraturePoints = 4;   // receiver points (1, 4 or 9)
  int visibilitySamples = 4;  // rays from each receiver point to the source
  bool shaftCulling = true;   // decide pairs with nothing between them without rays
  // Test the segments of a pair whose occluders are known against those alone, exactly
  // (Visibility::visible with occluders); else every segment goes to Embree
  bool listedRays = true;
};

// Scratch buffers reused across estimates by one thread.
struct OracleScratch {
  std::vector<Vec3> receiverPoints, sourcePoints;
  std::vector<std::vector<Vec3>> sourcePolys, receiverPolys;
  std::vector<Segment> segments;
  std::vector<double> sourceX, sourceY, sourceZ;  // sample points by coordinate (listed rounds)
  std::vector<uint8_t> visible;
  std::vector<double> passed;  // in scenes with thin glass (Visibility::passedFractions)
  std::vector<double> weights;
  std::vector<uint32_t> occluders;  // of the last estimate, if LinkEstimate::occludersKnown
};

// What the caller's decision rule does with a link of this estimate: 0 keeps it, any other
// value is one way of splitting it (two estimates split the same way when the values agree).
using SplitTest = std::function<int(const LinkEstimate &)>;

LinkEstimate estimateLink(const Hierarchy &h, const Visibility &vis, uint32_t receiver,
                          uint32_t source, const OracleParams &params, OracleScratch &scratch,
                          bool parentUnoccluded = false,
                          const std::span<const uint32_t> *parentOccluders = nullptr,
                          const SplitTest &splitTest = {});

// Visibility samples from a receiving point (x, nx) to points on a surface of normal ny: appends
// the segments of positive point-to-point kernel weight (formfactor.h) and their weights, and
// returns how many. The kernel-weighted visible fraction of those segments, times the
// closed-form unoccluded factor, is the occluded form factor (oracle, probes). Both ends are
// lifted off their surfaces along their normals, by `lift` (Visibility::epsilon()) or a quarter
// of the other end's height over the surface if less: Embree's single-precision triangles lie up
// to about 1e-7 of the scene's extent off the exact planes, so a segment leaving a surface at a
// grazing angle could otherwise hit that surface again; surfaces a hair apart keep their order.
inline int appendWeightedSegments(const Vec3 &x, const Vec3 &nx, std::span<const Vec3> points,
                                  const Vec3 &ny, double lift, std::vector<Segment> &segments,
                                  std::vector<double> &weights) {
  int n = 0;
  for (const Vec3 &y : points) {
    const double w = kernelWeight(x, nx, y, ny);
    if (w <= 0.0) continue;
    const Vec3 d = y - x;
    const double hx = glm::dot(d, nx), hy = -glm::dot(d, ny);  // > 0 where w > 0
    segments.push_back({x + std::min(lift, 0.25 * hx) * nx, y + std::min(lift, 0.25 * hy) * ny});
    weights.push_back(w);
    ++n;
  }
  return n;
}

// True when some part of `b` can lie in front of `a` and vice versa (a cheap root-pair filter).
bool mayExchange(const Patch &a, const Patch &b);

}  // namespace hrad
