// The stills renderer: images of a solved scene through a pinhole camera.
//
// A pixel is the average radiance L = B / pi (W sr^-1 m^-2) over its square footprint, estimated
// with `spp` samples from a scrambled (0,2)-sequence (stratified: for spp = 4^k exactly one
// sample in each cell of a 2^k x 2^k grid). A ray that hits nothing is black; a ray that hits the
// back of a one-sided patch is black (back faces absorb and emit nothing).
//
// Modes, by what a primary hit x on a patch shows:
//   Flat:   the radiosity of the leaf element containing x.
//   Smooth: the leaves' radiosities interpolated over a conforming triangulation (smooth.h).
//   Gather: a final gather at x:  H = direct + indirect, L = (E + rho H) / pi, where
//           direct   = sum over emitting patches of E * F(x -> patch) * (visible fraction), F the
//                      closed-form point-to-polygon kernel and the fraction from shadow rays to
//                      stratified points on the emitter (crisp soft shadows, independent of the
//                      mesh; exact where the emitter is fully visible), with more rays where the
//                      first ones find a penumbra (penumbraRays),
//                      plus the luminaires' I cos / d^2 and the sun's disc, with shadow rays
//                      (radiosity/direct.h),
//           indirect = pi * mean radiance of cosine-weighted gather rays, each seeing the smooth
//                      radiosity minus emission (B - E) / pi at its hit (black on back faces),
//                      or the sky and the ground where it leaves the model, and through thin
//                      glass its transmittance of what lies beyond.
//           An emitter seen directly thus shows its full B = E + rho H.
// A textured surface (scene/texturing.h) shows its texel at x in every mode: E + rho(x) H(x)
// replaces the element's B, with H the mode's irradiance at x (the leaf's, the smooth field's,
// or the gather's); cut-out holes let every ray through.
// The indirect term is the noisy one: by default it is averaged over a small window of pixels on
// the same patch (filterRadius), which removes most of the grain without touching shadows. A
// pixel on a crease or a silhouette keeps the light of each of its two patches apart, and each
// part is averaged with that patch's neighbours.
// Gather and shadow rays are counted per pixel and spread over the pixel's samples, with their
// own stratified sequences, so a pixel's 16 gather rays cover the hemisphere evenly.
//
// Determinism: every random number derives from the pixel index and sample index, so renders are
// bit-identical across runs and thread counts. Work is split into 16 x 16 tiles (TBB).
#pragma once

#include "image/image.h"
#include "radiosity/solver.h"
#include "render/camera.h"
#include "render/smooth.h"

#include <array>
#include <cstdint>
#include <memory>
#include <string>

namespace hrad {

enum class RenderMode { Flat, Smooth, Gather };
const char *renderModeName(RenderMode mode);
// "flat", "smooth" or "gather"; throws hrad::Error at loc otherwise.
RenderMode parseRenderMode(const std::string &name, const FileLoc &loc = {});

struct RenderOptions {
  RenderMode mode = RenderMode::Gather;
  // Samples per pixel, >= 1; 0 picks the mode's default (8 for gather, 4 for flat and smooth).
  // Higher: smoother edges and, in gather mode, less noise; time grows linearly.
  int spp = 0;
  // Gather mode: hemisphere rays per pixel, >= 1; typical 16..64. Higher: less noise in the
  // indirect light, slower.
  int gatherRays = 16;
  // Gather mode: shadow rays per pixel to each emitter, >= 1; typical 16..64. Higher: smoother
  // penumbrae, slower; fully lit and fully shadowed pixels are exact with any count.
  int shadowRays = 16;
  // Gather mode: where the first shadowRays rays of a pixel to an emitter are both clear and
  // blocked (a penumbra), the pixel casts rays up to this many in all, continuing the same
  // stratified sequence; 0 (or no more than shadowRays) casts none extra. Penumbrae are where
  // the visible fraction is noisy; lit and shadowed pixels keep their shadowRays.
  int penumbraRays = 64;
  // Gather mode: the indirect irradiance of a pixel is averaged over the (2r+1)^2 window of
  // pixels that see the same patch (a pixel on two patches, each part with its own patch's;
  // pixels on three or more keep their own). Range 0..16; default 2;
  // 0 disables. Higher: less noise, indirect detail below r pixels is blurred (direct light and
  // shadows stay crisp: they are not filtered).
  int filterRadius = 2;
  // Extra EXR layers: irradiance (RGB, W/m^2, mean over the samples), element (leaf id at the
  // pixel centre, -1 for no hit), depth (distance along the centre ray, 0 for no hit), normal
  // (front normal of the patch hit by the centre ray, 0 for no hit).
  bool irradianceLayer = false, elementLayer = false, depthLayer = false, normalLayer = false;
  bool progress = true;  // progress bar on stderr (core/log.h rules apply)
};

int defaultSpp(RenderMode mode);

struct RenderStats {
  double secondsSetup = 0.0;   // smooth field and emitter tables
  double secondsRender = 0.0;  // the pixels
  uint64_t rays = 0;           // all rays cast while rendering the pixels
  int spp = 0;
};

class Renderer {
 public:
  // Builds what the mode needs (the smooth field for smooth and gather). The solver must have
  // been solved and must outlive the renderer. Throws hrad::Error for invalid counts.
  Renderer(const Solver &solver, const RenderOptions &options);
  ~Renderer();

  Image render(const PinholeCamera &camera, RenderStats *stats = nullptr) const;

  // One sample's view along a ray: radiance and irradiance at the closest hit (for tests and
  // tools). `seed` and `sample` select the gather and shadow rays as in a pixel.
  struct Sample {
    RGB radiance{0.0}, irradiance{0.0};
    uint32_t leaf = kInvalidId;
    bool hit = false;
  };
  Sample trace(const Ray &ray, uint64_t seed = 0) const;

  const SmoothRadiosity *smooth() const { return smooth_.get(); }
  const RenderOptions &options() const { return options_; }

 private:
  struct Emitter;
  struct Hit;
  struct ShadeScratch;
  // The indirect light of the gather rays that left one patch of a pixel, for the filter.
  struct IndirectPart {
    uint32_t patch = kInvalidId;
    float share = 0.0f;          // the part of the pixel's gather rays that left that patch
    std::array<float, 3> H{};    // their mean indirect irradiance, W/m^2
    bool textured = false;       // the patch is textured: it reflects with `rho`
    std::array<float, 3> rho{};  // the mean texel reflectance of the hits the rays left
  };
  using IndirectParts = std::array<IndirectPart, 2>;  // a crease or a silhouette has two
  // A textured patch's reflectance at point p (its texel's), stored in `out`; null for an
  // untextured patch (which reflects with the solver's reflectance)
  const RGB *texturedReflectance(uint32_t patch, const Vec3 &p, RGB &out) const;
  // Mean radiance and irradiance over the primary hits of one pixel (or one traced ray), with the
  // pixel's gather and shadow rays spread over the hits. With `parts`, when the hits lie on at
  // most two patches, the indirect light is returned there by patch and left out of `radiance`
  // (`irradiance` has it all the same); else the parts are empty.
  void shade(const Hit *hits, int count, uint64_t seed, ShadeScratch &scratch, RGB &radiance,
             RGB &irradiance, IndirectParts *parts = nullptr) const;
  // Gather mode, the parts of shade(): the direct light of emitter e added to the hits' mean
  // radiance and irradiance, and the indirect light of the gather rays (or its parts)
  void directLight(const Hit *hits, int count, uint64_t seed, size_t e, ShadeScratch &scratch,
                   RGB &radiance, RGB &irradiance) const;
  void indirectLight(const Hit *hits, int count, uint64_t seed, ShadeScratch &scratch,
                     RGB &radiance, RGB &irradiance, IndirectParts *parts) const;
  // Gather mode: the direct light of the luminaires and the sun at each hit, with shadow rays
  void pointAndSunLight(const Hit *hits, int count, uint64_t seed, ShadeScratch &scratch,
                        RGB &radiance, RGB &irradiance) const;
  // Adds share * rho * (window average of the part's patch's indirect irradiance) / pi for each
  // part of each pixel (the average over the window's parts on that patch, by share).
  void filterIndirect(Image &img, const std::vector<IndirectParts> &parts) const;
  // What the pixels of one render write: the image, its optional layers (null when not asked
  // for) and, when the gather is filtered, each pixel's indirect parts (else null)
  struct PixelTargets {
    Image *img;
    Layer *irradiance, *element, *depth, *normal;
    std::vector<IndirectParts> *parts;
  };
  // One pixel: its primary samples shaded, then the id, depth and normal at its centre.
  // hits (spp of them) and scratch are the calling worker's.
  void renderPixel(const PinholeCamera &camera, int x, int y, const PixelTargets &out,
                   std::vector<Hit> &hits, ShadeScratch &scratch) const;
  // Radiosity (and irradiance) of the surface at point p of a patch, by the mode's field.
  RGB surfaceRadiosity(uint32_t patch, const Vec3 &p, RGB *irradiance, uint32_t *leaf) const;
  // Radiance (B - E) / pi seen by a gather ray leaving a surface; 0 on a back face; the sky's
  // and the ground's radiance on a miss (0 without daylight); through thin glass, its
  // transmittance times what lies beyond (`depth`: the panes crossed so far). `camera`: the ray
  // is the camera's own (through glass), so luminous openings show their face (openingFace); a
  // gather ray does not see them, since the luminaires' light comes by shadow rays.
  RGB reflectedRadiance(const Vec3 &origin, const Vec3 &dir, int depth = 0,
                        bool camera = false) const;
  // The radiance of a luminous opening that the ray origin + t dir meets before `hit` (or
  // within the ray epsilon behind it: an opening flush with a ceiling), else 0.
  RGB openingFace(const Vec3 &origin, const Vec3 &dir, const RayHit &hit) const;

  const Solver *solver_;
  RenderOptions options_;
  std::unique_ptr<SmoothRadiosity> smooth_;
  std::vector<Emitter> emitters_;
  double secondsSetup_ = 0.0;
};

}  // namespace hrad
