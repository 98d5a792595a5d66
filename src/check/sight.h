// Lines of sight among the faces of a model, for the checks that ask what a face's side sees
// (hrad check's single-sided sheets). Private to the check module; no Embree (a layer above).
//
// The triangles are indexed by a BoxTree over their boxes; a segment is looked up in pieces of
// at most 1/32 of the model's extent, so that a long segment does not gather every triangle of
// the model. Exact enough for a finding, not for a solve: the segment-triangle test is
// Moeller-Trumbore in doubles with the segment's ends excluded.
#pragma once

#include "core/box_tree.h"
#include "mesh/intersect3d.h"

#include <vector>

namespace hrad::check_detail {

class SightLines {
 public:
  SightLines(std::vector<mesh::FaceTriangle> triangles, double extent);

  // True if no triangle of a face other than skipA and skipB crosses the segment a-b (its end
  // points excluded).
  bool clear(const Vec3 &a, const Vec3 &b, uint32_t skipA, uint32_t skipB) const;

 private:
  std::vector<mesh::FaceTriangle> tris_;
  BoxTree tree_;
  double piece_;
};

}  // namespace hrad::check_detail
