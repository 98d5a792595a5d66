#include "core/box_tree.h"

#include <tbb/parallel_invoke.h>

#include <algorithm>
#include <utility>

namespace hrad {

namespace {
constexpr uint32_t kLeafSize = 4;
constexpr int kMaxDepth = 48;
constexpr uint32_t kParallelItems = 1u << 14;  // subtrees this large build in parallel

// The numbers of nodes of the subtrees over m and over m + 1 items at this depth (the split
// below), in O(log m): the halves of m and m + 1 are floor(m / 2) and floor(m / 2) + 1 items
std::pair<uint64_t, uint64_t> nodeCounts(uint64_t m, int depth) {
  auto leaf = [depth](uint64_t x) { return x <= kLeafSize || depth >= kMaxDepth; };
  if (leaf(m + 1)) return {1, 1};  // (then m is a leaf too)
  const uint64_t k = m / 2;
  const std::pair<uint64_t, uint64_t> half = nodeCounts(k, depth + 1);
  const uint64_t a = half.first, b = half.second;
  auto count = [&](uint64_t x) { return x == k ? a : b; };
  const uint64_t cm = leaf(m) ? 1 : 1 + count(m / 2) + count(m - m / 2);
  return {cm, 1 + count((m + 1) / 2) + count(m + 1 - (m + 1) / 2)};
}

uint32_t nodeCount(uint32_t n, int depth) {
  return uint32_t(nodeCounts(n, depth).first);
}
}  // namespace

BoxTree::BoxTree(const std::vector<Bounds3> &boxes) {
  items_.reserve(boxes.size());
  for (uint32_t i = 0; i < boxes.size(); ++i) {
    const Bounds3 &b = boxes[i];
    if (b.empty() || !isFinite(b.lo) || !isFinite(b.hi)) continue;
    items_.push_back({b, i});
  }
  if (items_.empty()) return;
  nodes_.resize(nodeCount(uint32_t(items_.size()), 0));
  build(0, uint32_t(items_.size()), 0, 0);
}

// Builds the subtree over items_[begin, end) at node `index`, its nodes numbered depth first
// from there (left child first). Large subtrees are built in parallel: each knows where its
// nodes go, so the tree is the same for any number of threads.
void BoxTree::build(uint32_t begin, uint32_t end, int depth, uint32_t index) {
  Bounds3 box, centres;
  for (uint32_t k = begin; k < end; ++k) {
    box.extend(items_[k].box);
    centres.extend(items_[k].box.center());
  }
  nodes_[index].box = box;
  // Median splits keep the depth near log2(n / kLeafSize), far below the query stack's 64
  if (end - begin <= kLeafSize || depth >= kMaxDepth) {
    nodes_[index].first = begin;
    nodes_[index].count = end - begin;
    return;
  }
  const Vec3 d = centres.diagonal();
  const int axis = d.x >= d.y && d.x >= d.z ? 0 : (d.y >= d.z ? 1 : 2);
  const uint32_t mid = begin + (end - begin) / 2;
  std::nth_element(items_.begin() + begin, items_.begin() + mid, items_.begin() + end,
                   [axis](const Item &a, const Item &b) {
                     double ca = a.box.lo[axis] + a.box.hi[axis];
                     double cb = b.box.lo[axis] + b.box.hi[axis];
                     return ca < cb || (ca == cb && a.id < b.id);
                   });
  const uint32_t right = index + 1 + nodeCount(mid - begin, depth + 1);  // the left is index + 1
  nodes_[index].first = right;
  nodes_[index].count = 0;
  if (end - begin >= kParallelItems)
    tbb::parallel_invoke([&] { build(begin, mid, depth + 1, index + 1); },
                         [&] { build(mid, end, depth + 1, right); });
  else {
    build(begin, mid, depth + 1, index + 1);
    build(mid, end, depth + 1, right);
  }
}

}  // namespace hrad
