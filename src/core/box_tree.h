// A static bounding-volume hierarchy over axis-aligned boxes: which of n boxes overlap a query
// box, in O(log n + answers) for boxes of similar size, with O(n) memory (no list of pairs).
//
// Boxes are closed: touching counts as overlapping. Empty boxes (and boxes with non-finite
// corners) are never reported. Built once by median splits along the longest axis of the box
// centres; a leaf holds up to 4 boxes.
#pragma once

#include "core/math.h"

#include <cstdint>
#include <vector>

namespace hrad {

class BoxTree {
 public:
  BoxTree() = default;
  explicit BoxTree(const std::vector<Bounds3> &boxes);

  // Calls f(i) for each box i overlapping q, in no particular order.
  template <typename F>
  void query(const Bounds3 &q, F &&f) const {
    query(
        q, [](const Bounds3 &) { return false; }, f);
  }

  // Whether test(i) holds for some box i, visiting only the nodes (and boxes) for which
  // enter(box) holds; stops at the first i found.
  template <typename Enter, typename Test>
  bool any(Enter &&enter, Test &&test) const {
    if (nodes_.empty()) return false;
    uint32_t stack[64];
    int top = 0;
    stack[top++] = 0;
    while (top > 0) {
      const Node &node = nodes_[stack[--top]];
      if (!enter(node.box)) continue;
      if (node.count > 0) {
        for (uint32_t k = node.first; k < node.first + node.count; ++k)
          if (enter(items_[k].box) && test(items_[k].id)) return true;
        continue;
      }
      stack[top++] = node.first;  // right child
      stack[top++] = uint32_t(&node - nodes_.data()) + 1;
    }
    return false;
  }

  // Like query, but also passing over every node whose bounding box `prune` is true for: a test
  // that holds only for boxes none of whose contents the caller wants.
  template <typename Prune, typename F>
  void query(const Bounds3 &q, Prune &&prune, F &&f) const {
    if (nodes_.empty() || q.empty()) return;
    uint32_t stack[64];
    int top = 0;
    stack[top++] = 0;
    while (top > 0) {
      const Node &node = nodes_[stack[--top]];
      if (!overlaps(node.box, q) || prune(node.box)) continue;
      if (node.count > 0) {
        for (uint32_t k = node.first; k < node.first + node.count; ++k)
          if (overlaps(items_[k].box, q)) f(items_[k].id);
        continue;
      }
      stack[top++] = node.first;  // right child
      stack[top++] = uint32_t(&node - nodes_.data()) + 1;
    }
  }

  size_t size() const { return items_.size(); }

 private:
  struct Node {
    Bounds3 box;
    uint32_t first = 0;  // leaf: first box; inner node: right child (left child follows)
    uint32_t count = 0;  // boxes in a leaf, 0 for inner nodes
  };

  static bool overlaps(const Bounds3 &a, const Bounds3 &b) {
    return a.lo.x <= b.hi.x && b.lo.x <= a.hi.x && a.lo.y <= b.hi.y && b.lo.y <= a.hi.y &&
           a.lo.z <= b.hi.z && b.lo.z <= a.hi.z;
  }
  void build(uint32_t begin, uint32_t end, int depth, uint32_t index);

  struct Item {
    Bounds3 box;
    uint32_t id;  // its index in the input
  };
  std::vector<Node> nodes_;
  std::vector<Item> items_;  // in tree order
};

}  // namespace hrad
