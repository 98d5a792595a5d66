// Textured reflectance and cut-outs as the solver, the renderer and the bake read them.
//
// A material's surface texture is a grid of texels, each holding the texture's reflectance
// (diffuseMap's colour times Material::reflectance, clamped to [0, kMaxTexturedReflectance]) and
// its coverage (1 where the surface is, 0 in a hole: alphaMap's value, or diffuseMap's alpha,
// below alphaCutoff). Texels are constant over their square (nearest-texel lookup, so a pixel-art
// texture stays sharp and the mean over a footprint is an exact integral); texture coordinates
// wrap (repeat). A patch reads its surface through its affine uv map (Patch::uvAt); a patch of a
// textured material without texture coordinates reads the whole texture's mean.
//
// Footprint means integrate the texels over a polygon in the patch frame exactly: the polygon is
// mapped to texel space and clipped against every texel it covers. Where the footprint spans
// more than kFootprintTexels texels, a coarser level of a box-filtered mip pyramid is integrated
// instead (its texels are the means of 2^L x 2^L texels, so the result is exact wherever the
// footprint's edges follow that level's texel edges, and within its texels' variation otherwise).
#pragma once

#include "scene/scene.h"

#include <cstdint>
#include <memory>
#include <vector>

namespace hrad {

// A texel of a surface texture, or a mean of texels: reflectance times coverage (so that a hole
// reflects nothing) and coverage.
struct TexelMean {
  RGB reflectance{0.0};   // mean of rho * coverage
  double coverage = 1.0;  // opaque fraction
};

class SurfaceTextures {
 public:
  explicit SurfaceTextures(const Scene &scene);
  ~SurfaceTextures();
  SurfaceTextures(const SurfaceTextures &) = delete;
  SurfaceTextures &operator=(const SurfaceTextures &) = delete;

  // No material of the scene reads a texture that could be loaded
  bool empty() const { return surfaces_.empty(); }
  // The patch's reflectance or coverage varies with a texture
  bool textured(const Patch &patch) const { return surfaceOf_[patch.material] >= 0; }
  // Some texel of the patch's material is a hole
  bool hasHoles(const Patch &patch) const;
  // At a point of the patch (its frame)
  TexelMean at(const Patch &patch, const Vec2 &q) const;
  bool opaqueAt(const Patch &patch, const Vec2 &q) const { return at(patch, q).coverage >= 0.5; }
  // The mean over polygons in the patch frame (CCW rings with disjoint interiors)
  TexelMean mean(const Patch &patch, const std::vector<std::vector<Vec2>> &rings) const;
  // The whole texture's mean (what a patch without texture coordinates reflects)
  TexelMean textureMean(const Patch &patch) const;

  size_t memoryBytes() const;

  static constexpr double kMaxTexturedReflectance = 0.999;
  static constexpr double kFootprintTexels = 8.0;

 private:
  struct Surface;
  const Scene *scene_;
  std::vector<std::unique_ptr<Surface>> surfaces_;
  std::vector<int32_t> surfaceOf_;  // per material; -1: not textured
};

}  // namespace hrad
