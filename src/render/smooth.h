// Smooth radiosity: a continuous reconstruction of the solver's piecewise-constant leaf values.
//
// Per root patch, the leaves' regions are triangulated conformingly (mesh::triangulateLeaves: no
// T-junctions, neighbouring triangles share whole edges). Each vertex gets the area-weighted
// average radiosity B and irradiance H of the leaves of the SAME patch that touch it; inside a
// triangle the values are interpolated barycentrically. So the field is continuous across leaf
// boundaries within a patch (no cracks, no T-seams), and never blends across patches, materials
// or creases (a patch is planar and has one material).
//
// Units: B and H in W/m^2, as Solver::radiosity and Solver::irradiance. B includes emission.
// Invariants: the area-weighted mean of the vertex-interpolated field over a leaf is not kept
// exactly equal to the leaf's value (interpolation smooths), but a constant field is reproduced
// exactly, and values stay within the range of the neighbouring leaves.
#pragma once

#include "radiosity/solver.h"

#include <array>
#include <cstdint>
#include <vector>

namespace hrad {

class SmoothRadiosity {
 public:
  // Triangulates every patch (in parallel). Throws nothing for valid hierarchies.
  explicit SmoothRadiosity(const Solver &solver);

  struct Value {
    RGB radiosity{0.0};          // B, W/m^2, including emission
    RGB irradiance{0.0};         // H, W/m^2
    uint32_t leaf = kInvalidId;  // the leaf element containing the point
  };
  // The interpolated values at patch-frame point q of `patch`. Points slightly outside the patch
  // (ray hits on its boundary) get the value at the nearest point of the nearest triangle.
  Value lookup(uint32_t patch, const Vec2 &q) const;

  size_t triangleCount() const;
  size_t memoryBytes() const;

 private:
  struct PatchMesh {
    std::vector<Vec2> vertices;
    std::vector<RGB> B, H;                           // per vertex
    std::vector<std::array<uint32_t, 3>> triangles;  // sorted by leaf
  };
  void buildPatch(uint32_t patch);

  const Solver *solver_;
  std::vector<PatchMesh> patches_;
  // Per element id: the leaf's triangles are patches_[patch].triangles[first .. first + count).
  std::vector<uint32_t> triFirst_, triCount_;
};

}  // namespace hrad
