// The direct light of luminaires, sun and sky in the solve: the elements it is computed on,
// refined where it varies over them, before the first linking (Solver::refineDirect), and
// computed on the leaves later passes make (Solver::updateDirect).
#include "core/error.h"
#include "core/stats.h"
#include "radiosity/solver.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <numeric>

namespace hrad {

int Solver::directPoints(uint32_t id, double threshold) const {
  // A lit spot (the sun through a window) or a shadow on an element is found when one of its
  // points falls in it. Before the threshold is known (the root patches' first estimate): a
  // share of 16384 points by area, 16 to 256 per element. Then 4 m points, m = rho A U /
  // threshold with U the unoccluded direct light (the luminaires at their largest intensity,
  // so that a beam that misses the centroid counts): a spot worth the threshold (a share 1/m
  // of the element) is missed with probability (1 - 1/m)^(4m) < 2%; 8 to 256, and no more
  // than the share by area
  const Element &e = hierarchy_[id];
  const double byArea = std::max(16.0, std::ceil(16384.0 * e.area / totalArea_));
  if (!(threshold > 0.0)) return int(std::min(256.0, byArea));
  const double U = direct_->unoccludedBound(e.centroid, hierarchy_.patchOf(id).normal, e.patch);
  const double m = errorReflectance(id) * e.area * U / threshold;
  return int(std::clamp(std::ceil(4.0 * m), 8.0, std::min(256.0, byArea)));
}

namespace {
// The estimates refinement decides on, and the leaves' final ones (DirectLight::element's salt,
// and SolverState::directDone)
constexpr uint64_t kDecide = 1, kFinal = 2;

void estimateDirect(const DirectLight &direct, const Hierarchy &h, const std::vector<uint32_t> &ids,
                    const DirectSampling &sampling, const std::function<int(uint32_t)> &points,
                    uint64_t salt, SolverState &state, std::vector<ElementDirect> &out) {
  out.assign(ids.size(), ElementDirect{});
  tbb::parallel_for(tbb::blocked_range<size_t>(0, ids.size(), 4), [&](const auto &range) {
    for (size_t i = range.begin(); i != range.end(); ++i) {
      const uint32_t id = ids[i];
      const int n = points(id);
      out[i] = direct.element(h, id, n, sampling, salt);
      state.Hdirect[id] = out[i].H, state.HdirectDaylight[id] = out[i].daylight;
      state.directDone[id] = uint8_t(salt);
      state.directPointCount[id] = uint16_t(n);
    }
  });
}
}  // namespace

void Solver::refineDirect() {
  Timer timer;
  double threshold = 0.0;  // (not known before the roots' first estimate)
  const std::function<int(uint32_t)> points = [&](uint32_t id) {
    return directPoints(id, threshold);
  };
  std::vector<uint32_t> level(hierarchy_.patchCount());
  std::iota(level.begin(), level.end(), 0u);
  std::vector<ElementDirect> est;
  estimateDirect(*direct_, hierarchy_, level, options_.direct, points, kDecide, state_, est);
  // The threshold: the luminaires' power and the daylight arriving on the root patches
  double daylight = 0.0;
  for (size_t i = 0; i < level.size(); ++i)
    daylight += hierarchy_[level[i]].area * luminance(est[i].daylight);
  state_.directLuminance = luminance(direct_->luminairePower()) + daylight;
  state_.emittedLuminance = luminance(scene_->emittedPower()) + state_.directLuminance;
  threshold = linkThreshold();
  estimateDirect(*direct_, hierarchy_, level, options_.direct, points, kDecide, state_, est);
  // Split, in order, every element whose direct light varies by more than the threshold over
  // it (rho A spread, as a link's kernel error), and estimate the children
  while (!level.empty()) {
    std::vector<uint32_t> next;
    for (size_t i = 0; i < level.size(); ++i) {
      const uint32_t id = level[i];
      const Element &e = hierarchy_[id];
      if (errorReflectance(id) * e.area * est[i].spread <= threshold) continue;
      const bool can = e.area > state_.minArea * (1.0 + kTie) && e.depth < Hierarchy::kMaxDepth;
      if (e.isLeaf() && e.reason == RefineReason::None)
        hierarchy_.setReason(id, !can            ? RefineReason::MinArea
                                 : est[i].shadow ? RefineReason::Shadow
                                                 : RefineReason::NearLight);
      if (!can) continue;
      const int n = hierarchy_.subdivide(id);
      const uint32_t first = hierarchy_[id].firstChild;
      for (int c = 0; c < n; ++c) next.push_back(first + uint32_t(c));
    }
    growElementArrays(hierarchy_, state_, enclosure_, textures());
    level.swap(next);
    estimateDirect(*direct_, hierarchy_, level, options_.direct, points, kDecide, state_, est);
  }
  // The leaves' light from points and directions of their own: the estimates the decisions
  // were taken on are biased by them (an element none of whose rays found a small opening is
  // kept at 0, one whose rays did is split and estimated again)
  updateDirect();
  // The first radiosities: emission and the reflected direct light
  for (uint32_t id = 0; id < hierarchy_.size(); ++id) {
    if (!hierarchy_[id].isLeaf()) continue;
    state_.Hleaf[id] = state_.Hdirect[id];
    state_.B[id] = emission(id) + reflectance(id) * state_.Hdirect[id];
  }
  for (uint32_t p = 0; p < hierarchy_.patchCount(); ++p) pullUp(p);
  state_.stats.secondsLinking += timer.seconds();
}

void Solver::updateDirect() {
  std::vector<uint32_t> ids;
  for (uint32_t id = 0; id < hierarchy_.size(); ++id)
    if (hierarchy_[id].isLeaf() && state_.directDone[id] != kFinal) ids.push_back(id);
  const double threshold = linkThreshold();
  const std::function<int(uint32_t)> points = [&](uint32_t id) {
    return directPoints(id, threshold);
  };
  std::vector<ElementDirect> est;
  estimateDirect(*direct_, hierarchy_, ids, options_.direct, points, kFinal, state_, est);
}

void Solver::recomputeDirect() {
  std::vector<uint32_t> ids;
  for (uint32_t id = 0; id < hierarchy_.size(); ++id) {
    if (!hierarchy_[id].isLeaf()) continue;
    if (state_.directDone[id] != kFinal || state_.directPointCount[id] == 0)
      throw Error("element " + std::to_string(id) +
                  " has no direct light estimate to draw its light groups' from (a solution "
                  "saved by an older hrad, or not solved): solve the scene again");
    ids.push_back(id);
  }
  const std::function<int(uint32_t)> points = [&](uint32_t id) {
    return int(state_.directPointCount[id]);
  };
  std::vector<ElementDirect> est;
  estimateDirect(*direct_, hierarchy_, ids, options_.direct, points, kFinal, state_, est);
  // Interior elements: the area averages of their leaves (children follow their parents)
  for (uint32_t id = uint32_t(hierarchy_.size()); id-- > 0;) {
    const Element &e = hierarchy_[id];
    if (e.isLeaf()) continue;
    RGB H(0.0), daylight(0.0);
    for (uint32_t c = e.firstChild; c < e.firstChild + e.childCount; ++c)
      H += hierarchy_[c].area * state_.Hdirect[c],
          daylight += hierarchy_[c].area * state_.HdirectDaylight[c];
    state_.Hdirect[id] = H / e.area, state_.HdirectDaylight[id] = daylight / e.area;
  }
}

}  // namespace hrad
