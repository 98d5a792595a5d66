// Per-element diagnostics of a solved scene: link counts, the oracle's error estimate, the input
// faces hrad check flagged, and the conforming leaf mesh every export writes.
//
// Error estimate. For a link receiver <- source the error oracle (radiosity/oracle.h) charges
//   err = rho_r A_r (B_s (kernelSpread + visibilitySpread) + F (Bmax_s - Bmin_s))   [W]
// against the threshold eps * (luminance of the emitted power) [W]. We report it relative to
// the threshold, with the current radiosities:
//   error(e)     = max over the links e gathers itself of err / threshold (0 without own links)
//   errorPath(e) = max of error over e and its ancestors (the light a leaf receives through
//                  links higher up carries their error too)
// The solver keeps a link when err <= threshold, so values above 1 mark links it could not
// refine further (minimum area or depth reached, or the refinement pass limit). The BF-A oracle's
// err = B_s F A_r is used when the solver ran with it.
//
// Display colours: radiance B / pi times displayScale, sRGB-encoded and clamped to [0, 1];
// displayScale = 0.18 / (area-weighted log-average of the leaves' radiance luminance), the
// photographic key of image/png.h's auto exposure, so exports of a dim and a bright scene look
// alike. Values are per leaf in the mesh; a shared vertex averages its triangles (area-weighted).
#pragma once

#include "check/check.h"
#include "radiosity/solver.h"

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace hrad {

// Refinement reason code written to the exports: 0 none, 1 near light, 2 shadow boundary,
// 3 gradient, 4 min-area stop (the order of hierarchy.h's RefineReason).
inline uint8_t reasonCode(RefineReason r) {
  return uint8_t(r);
}
inline constexpr int kReasonCount = 5;

// The leaves of every patch as one triangle mesh: one triangulateLeaves per patch, so triangles
// of one patch share whole edges (no T-junctions); patches do not share vertices.
struct LeafMesh {
  struct Part {
    uint32_t patch = 0;
    uint32_t firstVertex = 0, vertexCount = 0;
    uint32_t firstTriangle = 0, triangleCount = 0;
  };
  std::vector<Vec3> positions;                     // scene units
  std::vector<Vec3> normals;                       // unit, the patch normal
  std::vector<RGB> colors;                         // display colours, sRGB-encoded, [0, 1]
  std::vector<std::array<uint32_t, 3>> triangles;  // CCW from the front, global vertex ids
  std::vector<uint32_t> triangleElement;           // leaf element id per triangle
  std::vector<Part> parts;                         // one per patch, in patch order
};

struct Diagnostics {
  const Solver *solver = nullptr;
  CheckReport check;
  double threshold = 0.0;     // W: eps * luminance(emitted power)
  double displayScale = 1.0;  // linear factor on radiance before sRGB encoding
  // Per element (indexed by element id)
  std::vector<uint32_t> ownLinks;    // links the element gathers itself
  std::vector<uint32_t> totalLinks;  // own links plus those of all ancestors
  std::vector<float> error;          // see the concept block
  std::vector<float> errorPath;
  // Per patch: 1 if hrad check reported a warning or error about the patch's input face
  std::vector<uint8_t> flagged;
  std::vector<std::vector<std::string>> findingCodes;  // per patch: codes of those findings
  LeafMesh mesh;
};

// The oracle's error of one link, in watts, with the solver's current radiosities.
double linkError(const Solver &solver, const Link &link);

// Computes everything above. The solver must have been solved and must outlive the result.
Diagnostics analyze(const Solver &solver, CheckReport check);

// The leaf mesh alone (analyze() calls it).
LeafMesh buildLeafMesh(const Solver &solver, double displayScale);

// sRGB-encoded display colour of radiosity B (W/m^2) under displayScale.
RGB displayColor(const RGB &B, double displayScale);

}  // namespace hrad
