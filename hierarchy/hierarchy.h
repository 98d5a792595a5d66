// The element hierarchy: one quadtree per root patch, over the patch's 2D frame.
//
// An element is a quadtree cell of its patch's frame clipped against the patch polygon (by
// hrad_mesh, exactly). Elements live in one flat arena addressed by 32-bit ids; the children of an
// element are contiguous (firstChild .. firstChild + childCount - 1). Cells that do not overlap
// the polygon are not created, so an element has 1 to 4 children. A cell is split into four
// quadrants, or into two halves across its long side when it is more than twice as long as wide,
// so slivers are refined without creating ever thinner cells.
//
// Invariants: element ids 0 .. patchCount-1 are the roots, root(p) == p; the children of an
// element partition its region, so their areas sum to its area.
#pragma once

#include "core/math.h"
#include "mesh/polygon2d.h"
#include "scene/scene.h"

#include <cstdint>
#include <vector>

namespace hrad {

// Why an element was subdivided (interior elements), or why refinement stopped (leaves).
enum class RefineReason : uint8_t {
  None = 0,   // leaf that never needed more
  NearLight,  // the kernel from an emitter varies across it (near-field falloff)
  Shadow,     // partial visibility of a source: a shadow boundary crosses it
  Gradient,   // the kernel or the source radiosity varies (indirect light)
  MinArea,    // leaf that wanted refinement but reached the minimum element area
};
const char *refineReasonName(RefineReason r);

struct Element {
  Bounds2 cell;        // quadtree cell in the patch frame
  Vec3 centroid{0.0};  // of the clipped region, 3D
  double area = 0.0;   // of the clipped region
  uint32_t patch = 0;
  uint32_t parent = kInvalidId;
  uint32_t firstChild = kInvalidId;
  uint32_t region = kInvalidId;  // index into the clipped regions; kInvalidId: the whole cell
  uint8_t childCount = 0;
  uint8_t depth = 0;
  RefineReason reason = RefineReason::None;

  bool isLeaf() const { return childCount == 0; }
};

class Hierarchy {
 public:
  explicit Hierarchy(const Scene &scene);

  const Scene &scene() const { return *scene_; }
  size_t size() const { return elements_.size(); }
  size_t patchCount() const { return scene_->patches.size(); }
  const Element &operator[](uint32_t id) const { return elements_[id]; }
  const Patch &patchOf(uint32_t id) const { return scene_->patches[elements_[id].patch]; }

  // Creates the children of leaf `id` (no-op if it has children already). Returns the number of
  // children (0 if the element cannot be split: it is at the depth limit).
  int subdivide(uint32_t id);
  // subdivide() in two steps: the children's geometry, computed without changing the hierarchy
  // (so several can be planned in parallel), then appended. Applying plans in a given order gives
  // the same ids as subdividing in that order.
  struct Subdivision {
    Element children[4];
    mesh::Region regions[4];
    int count = 0;
  };
  Subdivision planSubdivision(uint32_t id) const;
  int applySubdivision(uint32_t id, Subdivision &&plan);
  void setReason(uint32_t id, RefineReason r) { elements_[id].reason = r; }

  // The arena as it is, and a saved one put back (a solution file's; the caller has checked its
  // structure against the scene): elements in id order, and the regions they index.
  const std::vector<Element> &elements() const { return elements_; }
  const std::vector<mesh::Region> &regions() const { return regions_; }
  void restore(std::vector<Element> elements, std::vector<mesh::Region> regions);

  // The element's region (rings and triangles) in its patch frame.
  const mesh::Region &region(uint32_t id, mesh::Region &scratch) const;
  // The element's outline as 3D polygons (CCW from the front): replaces the contents of `out`.
  void polygons3D(uint32_t id, std::vector<std::vector<Vec3>> &out) const;

  // Deterministic sample points on the element. quadrature(): `n` points (1, 4 or 9) with equal
  // weights area/n (Gauss-Legendre on the cell; on a region of one triangle a symmetric rule
  // exact for quadratics, or 9 sub-triangle centroids; else area-proportional points on the
  // triangles of a clipped region). stratified(): the k-th of n stratified random points, seeded by
  // the id.
  void quadrature(uint32_t id, int n, std::vector<Vec3> &points) const;
  void stratified(uint32_t id, int n, uint64_t seed, std::vector<Vec3> &points) const {
    stratified(id, 0, n, seed, points);
  }
  // Points first .. first + n - 1 of the same sequence (a point depends on its index and the
  // seed only, so a set can be drawn in rounds).
  void stratified(uint32_t id, int first, int n, uint64_t seed, std::vector<Vec3> &points) const;
  // The same points by coordinate: x[j], y[j], z[j] for j < n.
  void stratified(uint32_t id, int first, int n, uint64_t seed, double *x, double *y,
                  double *z) const;

  // Asks for what stratified() reads of root element `patch` (its element and its patch's
  // frame) to be fetched into the cache, for callers that sample many patches at random
  void prefetch(uint32_t patch) const {
    __builtin_prefetch(&elements_[patch]);
    const Patch &P = scene_->patches[patch];
    __builtin_prefetch(&P.normal);
    __builtin_prefetch(&P.bitangent);
  }

  // Centroid of `to` minus centroid of `from` (elements of one patch), in the patch frame, in
  // units of the scene's extent (so that slopes per unit of it are the same at every scale).
  Vec2 centroidOffset(uint32_t from, uint32_t to) const {
    const Patch &P = patchOf(from);
    const Vec3 d = (elements_[to].centroid - elements_[from].centroid) * inverseExtent_;
    return {glm::dot(d, P.tangent), glm::dot(d, P.bitangent)};
  }
  // 1 / the scene's extent (the unit of centroidOffset())
  double inverseExtent() const { return inverseExtent_; }

  // Leaf element containing patch-frame point q, descending from the root of `patch`.
  uint32_t findLeaf(uint32_t patch, const Vec2 &q) const;
  void leavesOf(uint32_t id, std::vector<uint32_t> &out) const;
  // Every leaf, patch by patch, each patch's leaves in depth-first order.
  std::vector<uint32_t> leaves() const;
  int maxDepth() const;
  size_t leafCount() const;
  size_t memoryBytes() const;

  static constexpr int kMaxDepth = 40;

 private:
  uint32_t addElement(uint32_t patch, uint32_t parent, const Bounds2 &cell, uint8_t depth);
  // The element of `cell` (false when the cell does not overlap the polygon) and, for a cell cut
  // by the patch boundary, its clipped region.
  bool makeElement(uint32_t patch, uint32_t parent, const Bounds2 &cell, uint8_t depth, Element &e,
                   mesh::Region &region) const;
  void pushElement(Element e, mesh::Region &&region);
  // stratified(): store(j, point) for each of the n points
  template <class Store>
  void stratifiedTo(uint32_t id, int first, int n, uint64_t seed, Store store) const;

  const Scene *scene_;
  std::vector<Element> elements_;
  std::vector<mesh::Region> regions_;  // elements whose cell is cut by the patch boundary
  std::vector<bool> convex_;           // per patch
  double inverseExtent_ = 1.0;
};

}  // namespace hrad
