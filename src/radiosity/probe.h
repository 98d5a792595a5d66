// Irradiance at arbitrary points from a solved hierarchy ("hrad probe", validation, final gather).
//
// H(x, n) = sum over emitting patches of E * F(x -> patch) * V   (direct, many rays per patch)
//         + the direct light of luminaires, sun and sky (direct.h)
//         + sum over leaves of (B - E) * F(x -> leaf) * V        (indirect, a few rays per leaf)
// with F the closed-form point-to-polygon kernel and V the visible fraction of stratified points
// on the patch or leaf (seeded by the element and the point, so repeated calls agree).
#pragma once

#include "radiosity/solver.h"

namespace hrad {

struct ProbeOptions {
  int directSamples = 256;  // shadow rays per emitting patch. Higher: smoother penumbrae.
  int indirectSamples = 4;  // rays per leaf for reflected light.
  // Rays to the sky, to the sun's disc and to each luminous opening (a luminaire without one
  // takes one).
  DirectSampling direct{4096, 64, 256};
};

// Irradiance (W/m^2) on a small sensor at x facing unit normal n.
RGB probeIrradiance(const Solver &solver, const Vec3 &x, const Vec3 &n,
                    const ProbeOptions &options);

// Only the direct part (from emitters), and only the indirect part.
RGB probeDirect(const Solver &solver, const Vec3 &x, const Vec3 &n, const ProbeOptions &options);
RGB probeIndirect(const Solver &solver, const Vec3 &x, const Vec3 &n, const ProbeOptions &options);

}  // namespace hrad
