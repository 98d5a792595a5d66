// Ray queries against all patches of a scene (implemented with Embree 3; no Embree type appears
// here).
//
// The scene is handed to Embree in normalised coordinates (centred, scaled to unit extent), so
// ray-epsilon handling is the same for a scene in millimetres or kilometres. Both sides of every
// patch block light. Segment queries are shrunk at both ends by a small distance relative to the
// scene extent, so a segment between two points lying on surfaces does not hit those surfaces.
//
// Cut-outs (materials whose coverage map has holes, scene/texturing.h) let every query pass
// where the point hit is a hole: such patches are a geometry of their own whose Embree filter
// functions reject those hits, and visible() with listed occluders leaves segments that may
// cross them to Embree.
//
// All queries are const and thread-safe.
#pragma once

#include "core/math.h"
#include "scene/scene.h"
#include "scene/texturing.h"
#include "visibility/shaft.h"

#include <atomic>
#include <cstdint>
#include <memory>
#include <span>

namespace hrad {

struct RayHit {
  bool hit = false;
  uint32_t patch = kInvalidId;
  double t = 0.0;          // distance along the (unit) direction, in scene units
  Vec3 point{0.0};         // hit point, scene units
  bool frontFace = false;  // the ray arrived on the patch's front side
};

class Visibility {
 public:
  explicit Visibility(const Scene &scene);
  ~Visibility();
  Visibility(const Visibility &) = delete;
  Visibility &operator=(const Visibility &) = delete;

  // 1 if nothing blocks the segment (shrunk at both ends), else 0, for each segment.
  // Uses Embree's stream interface (rtcOccluded1M) in chunks.
  void visible(std::span<const Segment> segments, std::span<uint8_t> out) const;
  bool visible(const Vec3 &from, const Vec3 &to) const;
  // The same for segments between two elements whose occluders are known (occluders() below):
  // only those are tested, exactly and without Embree (ShaftCuller::segmentsVisible), when they
  // have at most kListedPieces convex pieces; else as above.
  void visible(std::span<const Segment> segments, std::span<uint8_t> out,
               std::span<const uint32_t> occluders) const;
  static constexpr size_t kListedPieces = 12;
  // Whether visible() tests segments with these occluders itself (at most kListedPieces pieces).
  bool testsListed(std::span<const uint32_t> occluders) const {
    return shafts_.pieceCount(occluders) <= kListedPieces && !anyHoles(occluders);
  }
  // The scene's textured reflectance and cut-outs (shared with the solver and the renderer)
  const SurfaceTextures &textures() const { return *textures_; }
  std::shared_ptr<const SurfaceTextures> sharedTextures() const { return textures_; }
  // Whether some patch has holes that rays pass through
  bool hasCutOuts() const { return !holed_.empty(); }
  bool holed(uint32_t patch) const { return !holed_.empty() && holed_[patch]; }
  // visible() with such occluders over one block of segments: open[s] 1 or 0 (as a double);
  // `rays` of them count as rays cast.
  void openSegments(std::span<const uint32_t> occluders, SegmentBlock &block, double *open,
                    size_t rays) const {
    shafts_.openSegments(occluders, block, epsilon_, open);
    rays_.fetch_add(rays, std::memory_order_relaxed);
  }

  // The light passing along a segment (shrunk at both ends, as visible()) or along a ray from
  // `origin` to infinity in direction `dir` (need not be unit; the ray starts epsilon() out):
  // 0 where an opaque patch is crossed, else the product of the transmittances of the thin-glass
  // patches crossed (Material::transmittance, each patch counted once), 1 where none is. Only
  // these queries and passedFractions() see through glass: visible() and intersect() take
  // every patch as opaque.
  RGB transmittance(const Vec3 &from, const Vec3 &to) const;
  RGB transmittanceToInfinity(const Vec3 &origin, const Vec3 &dir) const;
  // Whether any patch transmits light (transmittance() can return other than 0 or 1).
  bool hasGlass() const;

  // What the element and cluster links carry through thin glass: one number per patch, the
  // luminance of its transmittance, but no more than 1 - its largest reflectance so that the
  // pane passes, reflects and absorbs no more than it receives in any channel (0 on opaque
  // patches). The links' light passes every channel alike (docs/lighting.md, thin glass).
  double passThrough(uint32_t patch) const;
  // Whether any of these occluders (ids of occluders(), ShaftCuller::patchOf) transmits light
  bool anyGlass(std::span<const uint32_t> occluders) const;
  // For each segment (shrunk at both ends, as visible()): 0 where an opaque patch is crossed,
  // else the product of passThrough() over the glass patches crossed (each counted once), 1
  // where none is. In a scene without glass, visible()'s answers as 0 or 1.
  void passedFractions(std::span<const Segment> segments, std::span<double> out) const;

  // The closest surface along the ray from origin in direction dir (need not be unit), with the
  // distance t in (tmin, tmax) measured in scene units. A hit on the back of a two-sided face
  // reports its reversed copy, seen from the front.
  RayHit intersect(const Vec3 &origin, const Vec3 &dir, double tmin = 0.0,
                   double tmax = std::numeric_limits<double>::infinity()) const;

  // The patches that may block a segment between interior points of two polygons (outlines of
  // an element each, with their unit normals), found without rays: ShaftCuller::occluders.
  bool occluders(std::span<const std::vector<Vec3>> a, const Vec3 &na,
                 std::span<const std::vector<Vec3>> b, const Vec3 &nb,
                 const std::span<const uint32_t> *among, std::vector<uint32_t> &out) const {
    return shafts_.occluders(a, na, b, nb, among, out);
  }
  const ShaftCuller &shafts() const { return shafts_; }

  // The segment-end shrink distance in scene units.
  double epsilon() const { return epsilon_; }
  uint64_t raysCast() const { return rays_.load(std::memory_order_relaxed); }

 private:
  struct Impl;
  // One occlusion ray from a along d over [tnear, tfar] (Embree's frame), through the glass
  // filter where the scene has glass: false where an opaque patch stops it, else true with the
  // products of the panes' transmittances in T and of their pass-through in `pass`
  bool glassRay(const Vec3 &a, const Vec3 &d, double tnear, double tfar, RGB &T,
                double &pass) const;
  bool anyHoles(std::span<const uint32_t> occluders) const {
    if (holed_.empty()) return false;
    for (uint32_t o : occluders)  // occluder ids, not patch ids (ShaftCuller::patchOf)
      if (holed_[shafts_.patchOf(o)]) return true;
    return false;
  }

  std::unique_ptr<Impl> impl_;
  ShaftCuller shafts_;
  std::shared_ptr<const SurfaceTextures> textures_;
  std::vector<uint8_t> holed_;  // per patch, empty when no patch has holes
  Vec3 center_{0.0};
  double scale_ = 1.0;  // normalised = (p - center) * scale
  double epsilon_ = 0.0;
  mutable std::atomic<uint64_t> rays_{0};
};

}  // namespace hrad
